"""The documentation tables in the env modules agree with the live objects (hand-written tables drift)."""

from __future__ import annotations

import ast
import dataclasses
import importlib
import re

import numpy as np
import pytest

from swarm_marl import aes_flock_v0, aes_flock_v1
from swarm_marl.config import AESFlockConfig
from swarm_marl.envs import aes_flock, centralised
from swarm_marl.envs.aes_flock import AESFlockEnv
from swarm_marl.rollout import make_env
from swarm_marl.tasks import TASKS


def header_table(doc: str) -> dict[str, str]:
    """The first markdown table of a module docstring, as {row name: value} (repeated names joined)."""
    rows: dict[str, str] = {}
    for line in doc.splitlines():
        match = re.match(r"^\|\s*([A-Za-z ]+?)\s*\|\s*(.+?)\s*\|$", line)
        if match and not set(match.group(1)) <= {"-"}:
            name, value = match.groups()
            rows[name] = rows[name] + " ; " + value if name in rows else value
        elif rows and not line.startswith("|"):
            break
    return rows


def test_parallel_env_header_matches_live_spaces():
    table = header_table(aes_flock.__doc__)
    env = aes_flock_v0.parallel_env()
    env.reset(seed=0)
    assert f"{len(env.possible_agents)}" in table["Agents"].split(" ; ")
    assert "'robot_0', 'robot_1', ..., 'robot_99'" in table["Agents"]
    assert table["Action Shape"] == str(env.action_space("robot_0").shape)
    assert table["Action Values"] == "[0, 1]"
    assert float(env.action_space("robot_0").low.min()) == 0.0 and float(env.action_space("robot_0").high.max()) == 1.0
    assert table["Observation Shape"] == str(env.observation_space("robot_0").shape)
    assert table["State Shape"] == str(env.state_space.shape)
    low, high = ast.literal_eval(table["State Values"])
    assert (low, high) == (float(env.state_space.low.min()), float(env.state_space.high.max()))
    hex_env = aes_flock_v0.parallel_env(lattice="hex")
    assert "(38,)" in aes_flock.__doc__ and hex_env.observation_space("robot_0").shape == (38,)


def test_state_format_table_matches_the_live_state_and_space():
    rows = re.findall(r'^\| "(\w+)"\s*\| (\([^)]*\))\s*\|', aes_flock.__doc__, re.MULTILINE)
    assert sorted(name for name, _ in rows) == ["flat", "hwc", "image"]
    for options in ({"n_robots": 12}, {"n_robots": 20, "image_channels": 4, "lattice": "hex"}):
        image = aes_flock_v0.parallel_env(**options)
        image.reset(seed=3)
        side, channels = image.config.side, image.config.image_channels
        for name, shape_expression in rows:
            env = aes_flock_v0.parallel_env(state_format=name, **options)
            env.reset(seed=3)
            shape = eval(shape_expression.replace("C", str(channels)).replace("side", str(side)))
            assert env.state_space.shape == env.state().shape == shape, name
            assert env.state().dtype == env.state_space.dtype == np.float32
            assert env.state_space.contains(env.state())
            np.testing.assert_array_equal(env.state_space.high.max(), image.state_space.high.max())
            state = env.state()
            if name == "hwc":
                state = state.transpose(2, 0, 1)
            elif name == "flat":
                state = state.reshape(channels, side, side)
            np.testing.assert_array_equal(state, image.state())


def test_parallel_env_observation_table_matches_the_bounds():
    env = aes_flock_v0.parallel_env()
    space = env.observation_space("robot_0")
    degree = env.lattice.max_degree
    rows = re.findall(r"^\| (6s(?: \+ \d)?|6D(?: \+ 1)?)\s*\|.*?\|\s*(\S+)\s*\|\s*(\S+)\s*\|$", aes_flock.__doc__, re.MULTILINE)
    assert len(rows) == 8
    for index_expression, low, high in rows:
        indices = (
            [eval(index_expression.replace("6s", "6 * s"), {"s": s}) for s in range(degree)]
            if "s" in index_expression
            else [eval(index_expression.replace("6D", str(6 * degree)))]
        )
        np.testing.assert_array_equal(space.low[indices], float(low))
        np.testing.assert_array_equal(space.high[indices], float(high))
    assert len(space.low) == 6 * degree + 2


def documented_arguments(doc: str) -> dict[str, str]:
    section = doc.split("### Arguments")[1].split("###")[0]
    return dict(re.findall(r"^\| (\w+)\s*\| ([^|]+?)\s*\|", section, re.MULTILINE)[1:])


def test_arguments_table_lists_every_config_field_with_its_default():
    documented = documented_arguments(aes_flock.__doc__)
    fields = {f.name: f.default for f in dataclasses.fields(AESFlockConfig)}
    assert set(documented) == set(fields)
    for name, default in fields.items():
        assert ast.literal_eval(documented[name]) == default, name


def test_centralised_env_header_matches_live_spaces():
    table = header_table(centralised.__doc__)
    env = centralised.AESFlockCentralisedEnv()
    assert table["Observation Shape"] == str(env.observation_space.shape)
    low, high = ast.literal_eval(table["Observation Values"])
    assert (low, high) == (float(env.observation_space.low.min()), float(env.observation_space.high.max()))
    assert table["Action Shape"] == str(env.action_space.shape)
    assert table["Action Values"] == "[0, 1]"
    assert table["Agents"].startswith("1")


def test_action_table_matches_the_presets():
    rows = re.findall(r"^\| (\d)\s*\| (\w+)\s*\| (\[[^]]+\])\s*\| (\[[^]]+\])\s*\| (\[[^]]+\])\s*\|$", aes_flock.__doc__,
                      re.MULTILINE)
    assert [name for _, name, *_ in rows] == ["k", "beta", "alpha"]
    for column, (task, preset) in enumerate((("v0", "ddpg"), ("v0", "trpo"), ("v1", "v1"))):
        env = AESFlockEnv(task=task, preset=preset)
        highs = [ast.literal_eval(row[2 + column])[1] for row in rows]
        np.testing.assert_array_equal(env.config.action_bounds, highs)
    assert set(TASKS["v0"].presets) == {"ddpg", "trpo"} and set(TASKS["v1"].presets) == {"v1"}


def test_versioned_name():
    assert aes_flock_v0.parallel_env().metadata["name"] == "aes_flock_v0"
    assert aes_flock_v1.parallel_env().metadata["name"] == "aes_flock_v1"
    for doc in (aes_flock.__doc__, centralised.__doc__):
        assert "* v0:" in doc and "* v1 (" in doc and "docs/tasks.md" in doc


#: The env manual's row that stands for the task's reward keys (the Info table of the task's module).
TASK_ROW = "reward_..."


def _info_rows(doc: str) -> dict[str, tuple[str, str]]:
    """The rows of a docstring's Info table: {key: (type, value at reset)} in table order."""
    section = doc.split("### Info")[1].split("###")[0]
    rows = re.findall(r"^\| ([\w.]+)\s*\| (\w+)\s*\|.*\| (\w+)\s*\|$", section, re.MULTILINE)
    return {key: (dtype, at_reset) for key, dtype, at_reset in rows if key != "Key"}


def info_table(task: str) -> dict[str, tuple[str, str]]:
    """The env manual's Info table on ``task``: its rows with the task module's own Info table in
    place of the row ``reward_...``."""
    env_rows = _info_rows(aes_flock.__doc__)
    task_rows = _info_rows(importlib.import_module(type(TASKS[task]).__module__).__doc__)
    keys = list(env_rows)
    at = keys.index(TASK_ROW)
    assert env_rows[TASK_ROW] == ("float64", "0") and not set(task_rows) & set(env_rows)
    return {key: env_rows.get(key) or task_rows[key] for key in [*keys[:at], *task_rows, *keys[at + 1:]]}


@pytest.mark.parametrize("task", list(TASKS))
def test_a_task_modules_info_table_lists_exactly_its_reward_keys(task: str) -> None:
    task_rows = _info_rows(importlib.import_module(type(TASKS[task]).__module__).__doc__)
    assert list(task_rows) == list(TASKS[task].reward_fields())


INFO_TYPES = {"float64": np.float64, "int64": np.int64, "bool": np.bool_}


@pytest.mark.parametrize("task", list(TASKS))
@pytest.mark.parametrize("setting", ["decentralised", "centralised"])
def test_info_table_lists_every_live_info_key_with_its_type_and_reset_value(setting: str, task: str) -> None:
    table = info_table(task)
    assert table and all(row[0] in INFO_TYPES for row in table.values())
    if setting == "centralised":
        del table["active"]  # per agent: the per-robot env only
    env = make_env(setting, {"n_robots": 16, "task": task})
    if setting == "centralised":
        assert "aes_flock_v0" in centralised.__doc__.split("### Info")[1].split("###")[0]
        _, reset_info = env.reset(seed=0)
        step_info = env.step(np.array([1.5, 0.5, 0.5]))[4]
    else:
        _, reset_infos = env.reset(seed=0)
        actions = {agent: np.array([1.5, 0.5, 0.5]) for agent in env.agents}
        step_infos = env.step(actions)[4]
        for infos in (reset_infos, step_infos):
            assert set(infos) == set(env.possible_agents)
            first = infos["robot_0"]
            assert all(info == first and info is not first for agent, info in infos.items() if agent != "robot_0")
        reset_info, step_info = reset_infos["robot_0"], step_infos["robot_0"]
    for info in (reset_info, step_info):
        assert list(info) == list(table)  # the same keys, in the table's order, at reset and at every step
        for key, (dtype, _) in table.items():
            assert type(info[key]) is INFO_TYPES[dtype], (key, type(info[key]))
    for key, (_, at_reset) in table.items():
        if at_reset == "measured":
            assert np.isfinite(reset_info[key]) and reset_info[key] != 0, key
        else:
            assert reset_info[key] == ast.literal_eval(at_reset), key
    assert step_info["step"] == 1 and step_info["n_clipped_actions"] == (1 if setting == "centralised" else 16)
    assert step_info["mean_action_k"] == 1.0 and step_info["mean_gain_beta"] == 0.5 * env.config.action_bounds[1]


def test_the_task_specification_names_every_task_and_preset_bounds() -> None:
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "docs" / "tasks.md").read_text()
    for task in TASKS.values():
        assert f"`swarm_marl/tasks/{task.name}.py`" in text
        for preset in task.presets.values():
            bounds = "(" + ", ".join(f"{b:g}" for b in preset.action_bounds) + ")"
            assert f'"{preset.name}"' in text and bounds in text, (task.name, preset.name, bounds)


def test_the_id_table_of_docs_tasks_is_the_registrys() -> None:
    """Each package task's row in docs/tasks.md gives the names the registry publishes it under."""
    from pathlib import Path

    from swarm_marl.tasks.registry import package_task_modules

    text = (Path(__file__).resolve().parents[1] / "docs" / "tasks.md").read_text()
    rows = {cells[0]: cells[1:] for line in text.splitlines() if line.startswith("| v")
            for cells in [[cell.strip().strip("`") for cell in line.strip("|").split("|")]]}
    package_tasks = [module.rpartition(".")[2] for module in package_task_modules()]
    assert list(rows) == package_tasks
    for name in package_tasks:
        ids = TASKS[name].ids
        assert rows[name] == [ids.module, ids.pettingzoo, ids.gymnasium, ids.benchmarl, ids.marl_eval,
                              f"swarm_marl/tasks/{name}.py"], name

"""The documentation tables in the env modules agree with the live objects (hand-written tables drift)."""

from __future__ import annotations

import ast
import dataclasses
import re

import numpy as np

from swarm_marl import aes_flock_v0
from swarm_marl.config import AESFlockConfig
from swarm_marl.envs import aes_flock, centralised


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
    rows = re.findall(r"^\| (6s(?: \+ \d)?|6D(?: \+ 1)?)\s*\|.*?\|\s*(\S+)\s*\|\s*(\S+)\s*\|$", aes_flock.__doc__, re.M)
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
    return dict(re.findall(r"^\| (\w+)\s*\| ([^|]+?)\s*\|", section, re.M)[1:])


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
    for preset_name, column in (("ddpg", 3), ("trpo", 4)):
        env = aes_flock_v0.parallel_env(preset=preset_name)
        rows = re.findall(r"^\| (\d)\s*\| (\w+)\s*\| (\[[^]]+\])\s*\| (\[[^]]+\])\s*\|$", aes_flock.__doc__, re.M)
        assert [name for _, name, *_ in rows] == ["k", "beta", "alpha"]
        highs = [ast.literal_eval(row[column - 1])[1] for row in rows]
        np.testing.assert_array_equal(env.config.action_bounds, highs)


def test_versioned_name():
    assert aes_flock_v0.parallel_env().metadata["name"] == "aes_flock_v0"
    assert "* v0:" in aes_flock.__doc__ and "* v0:" in centralised.__doc__

"""The task registry is the one source of every published name: a task is one module (or one
third-party distribution), and everything else, the modules, the Gymnasium and PettingZoo ids, the
BenchMARL members, the marl-eval names, the captions and the suites' task check, follows from it."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import gymnasium as gym
import pandas as pd
import pettingzoo
import pytest

import swarm_marl
from swarm_marl.tasks import TASKS, TaskIds, get_task, register_task
from swarm_marl.tasks.registry import package_task_modules

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "third_party_task"


def run_python(code: str, pythonpath: Path | None = None, *options: str, cwd: Path = ROOT) -> subprocess.CompletedProcess[str]:
    """``code`` in a fresh interpreter (a registry of its own), with ``pythonpath`` before the rest."""
    env = {**os.environ, "SDL_VIDEODRIVER": "dummy"}
    if pythonpath is not None:
        env["PYTHONPATH"] = os.pathsep.join([str(pythonpath), *filter(None, [env.get("PYTHONPATH")])])
    return subprocess.run([sys.executable, *options, "-c", textwrap.dedent(code)], env=env, capture_output=True,
                          text=True, check=False, cwd=cwd)


def test_ids_derive_from_the_task_name() -> None:
    assert TaskIds.of("v1") == TaskIds(module="aes_flock_v1", gymnasium="swarm_marl/AESFlock-v1",
                                       pettingzoo="swarm_marl/AESFlockRobots-v1", benchmarl="AES_FLOCK_V1",
                                       marl_eval="aes_flock_v1", caption="swarm_marl aes_flock_v1")
    assert TaskIds.of("my_task_v12") == TaskIds(module="my_task_v12", gymnasium="swarm_marl/MyTask-v12",
                                                pettingzoo="swarm_marl/MyTaskRobots-v12", benchmarl="MY_TASK_V12",
                                                marl_eval="my_task_v12", caption="swarm_marl my_task_v12")
    for name in ("V1", "v01", "v", "task", "_v1", "Example_v0", "ex-ample_v0", "v1_", 1):
        with pytest.raises(ValueError, match="expected 'vN' or '<family>_vN'"):
            TaskIds.of(name)  # type: ignore[arg-type]
    assert all(task.ids == TaskIds.of(name) for name, task in TASKS.items())


def test_the_package_tasks_are_its_vN_modules_in_version_order() -> None:
    files = sorted((ROOT / "swarm_marl" / "tasks").glob("v*.py"), key=lambda file: int(file.stem[1:]))
    assert [file.stem for file in files] == ["v0", "v1"]  # (a new version adds itself here)
    assert package_task_modules() == [f"swarm_marl.tasks.{file.stem}" for file in files]
    assert list(TASKS)[: len(files)] == [file.stem for file in files]
    for file in files:
        assert TASKS[file.stem] is sys.modules[f"swarm_marl.tasks.{file.stem}"].TASK is get_task(file.stem)


def test_the_registry_is_read_only_and_refuses_clashing_tasks() -> None:
    before = dict(TASKS)
    with pytest.raises(TypeError):
        TASKS["v9"] = TASKS["v1"]  # type: ignore[index]
    assert register_task(TASKS["v1"]) is TASKS["v1"]  # the same instance again: nothing happens
    v1_class = type(TASKS["v1"])
    with pytest.raises(ValueError, match="task name 'v1' is taken by <task v1>"):
        register_task(v1_class())
    with pytest.raises(ValueError, match="task 'aes_flock_v1' would be published as 'aes_flock_v1', as task 'v1' is"):
        register_task(type("Clash", (v1_class,), {"name": "aes_flock_v1"})())
    with pytest.raises(ValueError, match="task name 'V2' is invalid"):
        register_task(type("Bad", (v1_class,), {"name": "V2"})())
    with pytest.raises(TypeError, match="expects a swarm_marl.tasks.Task instance"):
        register_task("v2")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"task='v7' is invalid: expected one of \('v0', 'v1'"):
        get_task("v7")
    assert dict(TASKS) == before


def test_every_published_name_comes_from_the_registry() -> None:
    from swarm_marl.benchmark.marl_eval import marl_eval_environment
    from swarm_marl.integrations.benchmarl import AESFlockTask

    assert [member.name for member in AESFlockTask] == [task.ids.benchmarl for task in TASKS.values()]
    assert dict(swarm_marl.CENTRALISED_ENV_IDS) == {name: task.ids.gymnasium for name, task in TASKS.items()}
    assert dict(swarm_marl.ROBOTS_ENV_IDS) == {name: task.ids.pettingzoo for name, task in TASKS.items()}
    for name, task in TASKS.items():
        ids = task.ids
        module = sys.modules[f"swarm_marl.{ids.module}"]
        assert getattr(swarm_marl, ids.module) is module and ids.module in swarm_marl.__all__
        assert module.TASK is task and module.__doc__ == swarm_marl.envs.aes_flock.__doc__
        env = module.parallel_env(n_robots=9)
        assert env.config.task == name and env.metadata["name"] == ids.module
        spec = gym.spec(ids.gymnasium)
        assert (spec.entry_point, spec.vector_entry_point) == (f"{module.__name__}:centralised_env",
                                                               f"{module.__name__}:vector_env")
        assert gym.make(ids.gymnasium, n_robots=9).unwrapped.config.task == name
        assert gym.make_vec(ids.gymnasium, 2, vectorization_mode="vector_entry_point", n_robots=9).config.task == name
        assert gym.envs.registration.EnvSpec.from_json(spec.to_json()) == spec
        assert pettingzoo.make("parallel", ids.pettingzoo, n_robots=9).config.task == name
        assert pettingzoo.make("aec", ids.pettingzoo, n_robots=9).unwrapped.config.task == name
        assert marl_eval_environment(name) == ids.marl_eval


NEW_TASK = """
    import pickle, warnings
    from types import MappingProxyType

    import gymnasium as gym
    import numpy as np
    import pettingzoo

    from swarm_marl.tasks import TASKS, register_task
    from swarm_marl.tasks.v1 import TaskV1, V1Preset


    class Throwaway(TaskV1):
        name = "v9"
        presets = MappingProxyType({"v9": V1Preset("v9", (1.0, 100.0, 2.0), w_force=1.0, w_polarisation=9.0)})
        default_preset = "v9"


    TASK = register_task(Throwaway())

    import swarm_marl
    import swarm_marl.aes_flock_v9
    from swarm_marl import aes_flock_v9

    assert swarm_marl.aes_flock_v9 is aes_flock_v9 and aes_flock_v9.TASK is TASK and list(TASKS)[-1] == "v9"
    env = aes_flock_v9.parallel_env(n_robots=9)
    assert env.config.task == "v9" and env.config.preset == "v9" and env.metadata["name"] == "aes_flock_v9"
    assert aes_flock_v9.env(n_robots=9).unwrapped.config.task == "v9"
    assert swarm_marl.CENTRALISED_ENV_IDS["v9"] == "swarm_marl/AESFlock-v9"
    assert swarm_marl.ROBOTS_ENV_IDS["v9"] == "swarm_marl/AESFlockRobots-v9"
    assert gym.make("swarm_marl/AESFlock-v9", n_robots=9).unwrapped.config.task == "v9"
    vector = gym.make_vec("swarm_marl/AESFlock-v9", 2, vectorization_mode="vector_entry_point", n_robots=9)
    assert vector.num_envs == 2 and vector.config.task == "v9"
    for kind in ("parallel", "aec"):
        assert pettingzoo.make(kind, "swarm_marl/AESFlockRobots-v9", n_robots=9).unwrapped.config.task == "v9"

    # v1 is now out of date for Gymnasium (v9 is higher); the warning is silenced, as for every task.
    with warnings.catch_warnings(record=True) as caught:
        gym.make("swarm_marl/AESFlock-v1", n_robots=9)
    assert not [w for w in caught if "out of date" in str(w.message)], [str(w.message) for w in caught]

    # its reward weights are its own: the same step on v1 and v9 has the same state, other reward terms
    infos = {}
    for module in (swarm_marl.aes_flock_v1, aes_flock_v9):
        par = module.parallel_env(n_robots=9)
        par.reset(seed=3)
        infos[module.TASK.name] = par.step({agent: np.full(3, 0.5) for agent in par.agents})[4]["robot_0"]
    assert infos["v9"]["polarisation"] == infos["v1"]["polarisation"]
    assert np.isclose(infos["v1"]["reward_force"], 10 * infos["v9"]["reward_force"])
    assert np.isclose(3 * infos["v9"]["reward_polarisation"], 9 * infos["v1"]["reward_polarisation"])
    assert pickle.loads(pickle.dumps(env.config)).task_spec is TASK
    assert pickle.loads(pickle.dumps(aes_flock_v9.parallel_env)) is aes_flock_v9.parallel_env

    from swarm_marl.integrations.benchmarl import AESFlockTask
    benchmarl_task = AESFlockTask.AES_FLOCK_V9.get_task(config={"n_robots": 9, "max_cycles": 5})
    assert benchmarl_task.max_steps(None) == 5
    assert benchmarl_task.get_env_fun(1, True, 0, "cpu")()._env.config.task == "v9"

    from swarm_marl.benchmark.marl_eval import marl_eval_environment
    assert marl_eval_environment("v9") == "aes_flock_v9"

    from swarm_marl.benchmark.suites import suite_from_mapping
    suite = {"name": "s", "seeds": [0], "env": {"task": "v9", "n_robots": 9},
             "algorithms": [{"label": "f", "spec": "fixed_gains", "steps": 0,
                             "hyperparameters": {"setting": "decentralised"}}]}
    assert suite_from_mapping(suite).env["task"] == "v9"
    try:
        suite_from_mapping({**suite, "env": {"task": "v8"}})
    except ValueError as error:
        assert "task='v8' is invalid" in str(error) and "'v9'" in str(error), error
    else:
        raise AssertionError("a suite on an unregistered task was accepted")

    import pygame
    rendered = aes_flock_v9.parallel_env(n_robots=9, render_mode="human")
    rendered.reset(seed=0)
    rendered.render()
    assert pygame.display.get_caption()[0] == "swarm_marl aes_flock_v9", pygame.display.get_caption()
    rendered.close()
    print("published")
"""


def test_a_task_registered_in_one_call_is_published_everywhere() -> None:
    """Registering a task (here a v1 with other weights, as "v9") is all it takes; no other file."""
    done = run_python(NEW_TASK, None, "-W", "always::DeprecationWarning")
    assert done.returncode == 0 and done.stdout.strip().endswith("published"), done.stderr[-3000:]


@pytest.fixture(scope="module")
def installed_example(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The example package installed as a user would, into a folder of its own (the test's site)."""
    import shutil

    site, source = tmp_path_factory.mktemp("site"), tmp_path_factory.mktemp("source") / "third_party_task"
    # pip builds in the source folder: keep the checkout clean
    shutil.copytree(EXAMPLE, source, ignore=shutil.ignore_patterns("build", "*.egg-info", "__pycache__"))
    subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-build-isolation",
                    "--no-index", "--target", str(site), str(source)], check=True, capture_output=True)
    assert (site / "example_task.py").is_file()
    return site


def test_an_installed_third_party_task_is_found_by_its_entry_point(installed_example: Path) -> None:
    done = run_python("""
        import pickle
        import gymnasium as gym, pettingzoo
        import swarm_marl
        from swarm_marl import example_v0
        from swarm_marl.tasks import TASKS, get_task
        from swarm_marl.integrations.benchmarl import AESFlockTask

        task = get_task("example_v0")
        assert list(TASKS) == ["v0", "v1", "example_v0"] and type(task).__module__ == "example_task"
        assert pickle.loads(pickle.dumps(task)) is task
        env = example_v0.parallel_env(n_robots=9)
        assert env.config.preset == "example" and env.metadata["name"] == "example_v0"
        assert pickle.loads(pickle.dumps(env.config)) == env.config
        assert gym.make("swarm_marl/Example-v0", n_robots=9).unwrapped.config.task == "example_v0"
        assert pettingzoo.make("parallel", "swarm_marl/ExampleRobots-v0", n_robots=9).config.task == "example_v0"
        assert AESFlockTask.EXAMPLE_V0.name == "EXAMPLE_V0"
        print("found")
    """, installed_example)
    assert done.returncode == 0 and done.stdout.strip() == "found", done.stderr[-3000:]


TINY_SUITE = """
name = "example_tiny"
seeds = [0]
eval_episodes = 2

[env]
task = "example_v0"
n_robots = 9
max_cycles = 12

[[algorithms]]
label = "fixed_gains"
spec = "fixed_gains"
steps = 0
hyperparameters = { setting = "decentralised" }

[[algorithms]]
label = "fixed_gains_v1"
spec = "fixed_gains"
steps = 0
hyperparameters = { setting = "decentralised" }
env = { task = "v1", preset = "v1" }

[[scenarios]]
name = "nominal"
"""


def test_swarm_marl_bench_and_eval_run_on_an_installed_third_party_task(installed_example: Path,
                                                                        tmp_path: Path) -> None:
    suite_file = tmp_path / "tiny.toml"
    suite_file.write_text(TINY_SUITE, encoding="utf-8")
    results = tmp_path / "results"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(installed_example), *filter(None, [os.environ.get("PYTHONPATH")])])}

    def swarm_marl_cli(*arguments: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run([sys.executable, "-m", "swarm_marl", *arguments], env=env, capture_output=True, text=True,
                              check=False, cwd=tmp_path)

    bench = swarm_marl_cli("bench", str(suite_file), "--results", str(results), "--quiet")
    assert bench.returncode == 0, bench.stderr[-3000:]
    root = results / "example_tiny"
    raw = pd.read_csv(root / "raw.csv")
    assert set(raw["suite"]) == {"example_tiny"} and len(raw[raw.metric == "return"]) == 4
    # marl-eval: one environment per task (its marl-eval name), each complete with its own algorithms
    export = json.loads((root / "marl_eval.json").read_text())
    assert {environment: {task: list(by_label) for task, by_label in tasks.items()}
            for environment, tasks in export.items()} == {"aes_flock_v1": {"default-nominal": ["fixed_gains_v1"]},
                                                          "example_v0": {"default-nominal": ["fixed_gains"]}}
    assert "`marl_eval.json` holds 2 task(s)" in (root / "summary.md").read_text()
    policy = root / "runs" / "fixed_gains" / "default" / "seed_0" / "policy"
    recorded = json.loads((policy / "policy.json").read_text())["env_options"]
    assert recorded["task"] == "example_v0" and recorded["preset"] == "example"

    rows = {}
    for label, options in (("example_v0", []), ("v1", ["--env", "task=v1", "--env", "preset=v1"])):
        out = tmp_path / f"eval_{label}.csv"
        done = swarm_marl_cli("eval", str(policy), "--episodes", "2", "--out", str(out), *options)
        assert done.returncode == 0, done.stderr[-3000:]
        rows[label] = pd.read_csv(out).set_index(["eval_seed", "metric"])["value"]
    # eval replays the bench's episodes on the task it recorded ...
    bench_rows = raw[raw.algorithm == "fixed_gains"].set_index(["eval_seed", "metric"])["value"]
    assert rows["example_v0"].xs("return", level="metric").tolist() == bench_rows.xs("return", level="metric").tolist()
    # ... whose rewards are its own: on v1 (same dynamics and action box) the state is the same, the return not
    for metric in ("final_polarisation", "final_mean_force_unit", "length"):
        assert rows["v1"].xs(metric, level="metric").tolist() == rows["example_v0"].xs(metric, level="metric").tolist()
    assert (rows["v1"].xs("return", level="metric") != rows["example_v0"].xs("return", level="metric")).all()
    bench_v1 = raw[raw.algorithm == "fixed_gains_v1"].set_index(["eval_seed", "metric"])["value"]
    assert rows["v1"].xs("return", level="metric").tolist() == bench_v1.xs("return", level="metric").tolist()


def test_a_broken_task_entry_point_is_left_out_with_a_warning(tmp_path: Path) -> None:
    info = tmp_path / "broken_task-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: broken-task\nVersion: 0.1\n", encoding="utf-8")
    (info / "entry_points.txt").write_text("[swarm_marl.tasks]\nbroken_v0 = no_such_module:TASK\n"
                                           "misnamed_v0 = swarm_marl.tasks.v1:TASK\n", encoding="utf-8")
    done = run_python("""
        import warnings
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            from swarm_marl.tasks import TASKS, TaskPluginWarning
            assert list(TASKS) == ["v0", "v1"]
        messages = sorted(str(w.message) for w in caught if w.category is TaskPluginWarning)
        assert len(messages) == 2, messages
        assert "'broken_v0'" in messages[0] and "ModuleNotFoundError" in messages[0], messages
        assert "'misnamed_v0'" in messages[1] and "whose name is not 'misnamed_v0'" in messages[1], messages
        print("left out")
    """, tmp_path)
    assert done.returncode == 0 and done.stdout.strip() == "left out", done.stderr[-3000:]


def test_a_version_in_the_package_is_its_module_alone(tmp_path: Path) -> None:
    """A copy of the package with one more file, ``tasks/v9.py``, publishes task v9 with nothing else edited."""
    import shutil

    copy = tmp_path / "swarm_marl"
    shutil.copytree(ROOT / "swarm_marl", copy, ignore=shutil.ignore_patterns("__pycache__"))
    (copy / "tasks" / "v9.py").write_text(textwrap.dedent('''
        """Task v9: v1 with other reward weights (a test's throwaway version)."""

        from types import MappingProxyType

        from swarm_marl.tasks.v1 import TaskV1, V1Preset


        class TaskV9(TaskV1):
            name = "v9"
            presets = MappingProxyType({"v9": V1Preset("v9", (1.0, 100.0, 2.0), w_force=1.0, w_polarisation=9.0)})
            default_preset = "v9"


        TASK = TaskV9()
    '''), encoding="utf-8")
    done = run_python(f"COPY = {str(copy)!r}\n" + textwrap.dedent("""
        import gymnasium as gym, pettingzoo
        import swarm_marl
        from swarm_marl import AESFlockConfig, aes_flock_v9
        from swarm_marl.integrations.benchmarl import AESFlockTask
        from swarm_marl.tasks import TASKS

        assert swarm_marl.__file__.startswith(COPY), swarm_marl.__file__
        assert list(TASKS) == ["v0", "v1", "v9"] and aes_flock_v9.TASK is TASKS["v9"]
        assert gym.spec("swarm_marl/AESFlock-v9").entry_point == "swarm_marl.aes_flock_v9:centralised_env"
        assert "swarm_marl/AESFlockRobots-v9" in pettingzoo.parallel_registry
        assert AESFlockConfig(task="v9").preset == "v9" and AESFlockTask.AES_FLOCK_V9.name == "AES_FLOCK_V9"
        print("v9")
    """), tmp_path, cwd=tmp_path)
    assert done.returncode == 0 and done.stdout.strip() == "v9", done.stderr[-3000:]

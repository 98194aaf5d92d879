"""BenchMARL runs its IPPO, MAPPO, MASAC and MADDPG on the shipped task; the critics read the flat state."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from benchmarl.algorithms import MaddpgConfig, MappoConfig
from benchmarl.experiment import Experiment, ExperimentConfig
from benchmarl.models.mlp import MlpConfig
from readme_snippets import run_snippet

from swarm_marl.integrations.benchmarl import AESFlockTask

OPTIONS = {"n_robots": 9, "max_cycles": 25}


def logged(folder: Path, name: str) -> np.ndarray:
    (path,) = folder.glob(f"**/scalars/{name}.csv")
    return np.loadtxt(path, delimiter=",", ndmin=2)[:, 1]


def test_readme_snippet_trains_and_evaluates_ippo_mappo_masac_maddpg_on_v1(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # BenchMARL writes its experiment folders into the working directory
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        experiments = run_snippet("benchmarl")["experiments"]
    finally:
        torch.set_num_threads(threads)
    assert {e.task.name for e in experiments} == {"AES_FLOCK_V1"}
    assert [type(e.algorithm_config).__name__ for e in experiments] == [
        "IppoConfig", "MappoConfig", "MasacConfig", "MaddpgConfig"]
    for experiment in experiments:
        name = type(experiment.algorithm_config).__name__
        assert experiment.total_frames == 200 and experiment.n_iters_performed == 2, name
        folder = tmp_path / experiment.folder_name.name
        # The env's infos reach BenchMARL's logs; the evaluation ran on the env.
        polarisation = logged(folder, "collection_robot_info_polarisation")
        assert len(polarisation) == 2 and ((polarisation > 0) & (polarisation <= 1)).all(), name
        assert np.isfinite(logged(folder, "eval_reward_episode_reward_mean")).all(), name
        critic_keys = [getattr(experiment.losses["robot"], attribute).in_keys
                       for attribute in ("critic_network", "value_network")
                       if hasattr(experiment.losses["robot"], attribute)]
        # MAPPO's and MADDPG's centralised critics read the flat global state.
        assert any("state" in keys for keys in critic_keys) == isinstance(
            experiment.algorithm_config, (MappoConfig, MaddpgConfig)), name
    assert "torchvision" not in sys.modules  # BenchMARL's torchvision (unimportable beside the CPU torch) is unused


@pytest.mark.parametrize("version", ["v0", "v1"])
def test_the_task_builds_the_versioned_env_with_a_flat_state(version):
    member = AESFlockTask[f"AES_FLOCK_{version.upper()}"]
    task = member.get_task(config=OPTIONS)
    assert task.env_options() == {**OPTIONS, "state_format": "flat", "failed_agents": "mask"}
    assert task.supports_continuous_actions() and not task.supports_discrete_actions()
    assert task.max_steps(None) == 25
    assert member.get_task().env_options() == {"state_format": "flat", "failed_agents": "mask"}
    env = task.get_env_fun(num_envs=1, continuous_actions=True, seed=0, device="cpu")()
    assert env._env.metadata["name"] == f"aes_flock_{version}"  # the wrapped PettingZoo env
    assert env.observation_spec["state"].shape == (3 * 3 * 3,)
    assert env.group_map == {"robot": [f"robot_{i}" for i in range(9)]}
    with pytest.raises(ValueError, match="continuous actions only"):
        task.get_env_fun(num_envs=1, continuous_actions=False, seed=0, device="cpu")
    with pytest.raises(ValueError, match="n_robot"):
        member.get_task(config={"n_robot": 9}).get_env_fun(1, True, 0, "cpu")


def test_mappo_on_the_image_state_fails_as_the_docs_say(tmp_path):
    # Why the task defaults to state_format="flat": BenchMARL's MLP critic cannot take (C, H, W).
    config = ExperimentConfig.get_from_yaml()
    config.loggers, config.save_folder, config.on_policy_n_envs_per_worker = [], str(tmp_path), 1
    task = AESFlockTask.AES_FLOCK_V0.get_task(config={**OPTIONS, "state_format": "image"})
    with pytest.raises(ValueError, match="MLP input value state"):
        Experiment(task=task, algorithm_config=MappoConfig.get_from_yaml(), model_config=MlpConfig.get_from_yaml(),
                   critic_model_config=MlpConfig.get_from_yaml(), seed=0, config=config)


def test_failed_robots_stay_in_the_group_and_remove_is_refused_naming_mask():
    options = {**OPTIONS, "max_cycles": 8, "failure_fraction": 0.25, "failure_step": 3}
    # Under "remove" the first failure would end every episode (PettingZooWrapper reads the failed
    # robot's termination as the episode's end); the task refuses it before any collector starts.
    with pytest.raises(ValueError, match='failed_agents="mask"'):
        AESFlockTask.AES_FLOCK_V1.get_task(config={**options, "failed_agents": "remove"}).get_env_fun(1, True, 0, "cpu")
    # Without failures "remove" and "mask" are the same env, so nothing is refused.
    AESFlockTask.AES_FLOCK_V1.get_task(config={**OPTIONS, "failed_agents": "remove"}).get_env_fun(1, True, 0, "cpu")

    env = AESFlockTask.AES_FLOCK_V1.get_task(config=options).get_env_fun(1, True, 0, "cpu")()
    assert env._env.failed_agents == "mask"
    rollout = env.rollout(50, break_when_any_done=True)
    assert rollout.batch_size == (8,)  # the whole episode, through the failures at step 3
    active = rollout["next", "robot", "info", "active"]
    assert (active[:2] == 1).all() and (active[-1] == 0).sum() == 2  # round(0.25 x 9) robots failed, still in the group


def test_a_video_override_fails_at_the_first_frame_saying_why_torchvision_does_not_import():
    import subprocess

    # In a fresh process: a failed torchvision import leaves half-registered operators behind.
    code = (
        "from swarm_marl.integrations.benchmarl import AESFlockTaskClass, check_torchvision\n"
        "try:\n"
        "    import torchvision\n"
        "except Exception:\n"
        "    loads = False\n"
        "else:\n"
        "    loads = True\n"
        "try:\n"
        "    AESFlockTaskClass.render_callback(None, None, None)\n"
        "except ImportError as error:\n"
        "    assert not loads, 'refused a torchvision that imports'\n"
        "    message = str(error)\n"
        "    assert 'does not import beside torch' in message and '0.28.0+cpu' in message, message\n"
        "    print('refused')\n"
        "except AttributeError:\n"  # torchvision loads: the callback went on to env.render (env is None here)
        "    assert loads\n"
        "    print('loads')\n"
    )
    result = subprocess.run([sys.executable, "-c", code], check=False, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-3000:]
    assert result.stdout.split()[-1] in {"refused", "loads"}

"""BenchMARL runs its IPPO, MAPPO, MASAC and MADDPG on the shipped task; the critics read the flat state."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from benchmarl.algorithms import IppoConfig, MaddpgConfig, MappoConfig, MasacConfig
from benchmarl.experiment import Experiment, ExperimentConfig
from benchmarl.models.mlp import MlpConfig
from test_torchrl import NEEDS_FLAT_INFOS

from swarm_marl.integrations.benchmarl import AESFlockTask

OPTIONS = {"n_robots": 9, "max_cycles": 25}


def tiny_experiment(algorithm, folder: Path, task_options=OPTIONS) -> Experiment:
    """Two iterations of 100 frames (two envs), one evaluation episode at the end, CSV logs only."""
    config = ExperimentConfig.get_from_yaml()
    config.max_n_frames = 200
    config.on_policy_collected_frames_per_batch = config.off_policy_collected_frames_per_batch = 100
    config.on_policy_n_envs_per_worker = config.off_policy_n_envs_per_worker = 2
    config.on_policy_minibatch_size, config.on_policy_n_minibatch_iters = 50, 1
    config.off_policy_n_optimizer_steps, config.off_policy_train_batch_size = 2, 32
    config.off_policy_memory_size = 1000
    config.evaluation_interval, config.evaluation_episodes, config.render = 200, 1, False
    config.loggers, config.create_json, config.save_folder = ["csv"], False, str(folder)
    task = AESFlockTask.AES_FLOCK_V0.get_task(config=dict(task_options))
    return Experiment(task=task, algorithm_config=algorithm.get_from_yaml(), model_config=MlpConfig.get_from_yaml(),
                      critic_model_config=MlpConfig.get_from_yaml(), seed=0, config=config)


def logged(folder: Path, name: str) -> np.ndarray:
    (path,) = folder.glob(f"**/scalars/{name}.csv")
    return np.loadtxt(path, delimiter=",", ndmin=2)[:, 1]


@NEEDS_FLAT_INFOS
@pytest.mark.parametrize("algorithm", [IppoConfig, MappoConfig, MasacConfig, MaddpgConfig],
                         ids=["ippo", "mappo", "masac", "maddpg"])
def test_a_tiny_experiment_trains_and_evaluates(algorithm, tmp_path):
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        experiment = tiny_experiment(algorithm, tmp_path)
        critic_keys = {name: getattr(experiment.losses["robot"], name).in_keys
                       for name in ("critic_network", "value_network") if hasattr(experiment.losses["robot"], name)}
        experiment.run()
    finally:
        torch.set_num_threads(threads)
    assert experiment.total_frames == 200 and experiment.n_iters_performed == 2
    # The env's infos reach BenchMARL's logs; the evaluation ran on the env.
    polarisation = logged(tmp_path, "collection_robot_info_polarisation")
    assert len(polarisation) == 2 and ((polarisation > 0) & (polarisation <= 1)).all()
    assert np.isfinite(logged(tmp_path, "eval_reward_episode_reward_mean")).all()
    if algorithm in (MappoConfig, MaddpgConfig):
        # The centralised critic reads the flat global state, not the per-robot observations.
        assert any("state" in keys for keys in critic_keys.values())
    assert "torchvision" not in sys.modules  # BenchMARL's torchvision (unimportable beside the CPU torch) is never used


def test_the_task_builds_the_versioned_env_with_a_flat_state():
    task = AESFlockTask.AES_FLOCK_V0.get_task(config=OPTIONS)
    assert task.env_options() == {**OPTIONS, "state_format": "flat"}
    assert task.supports_continuous_actions() and not task.supports_discrete_actions()
    assert task.max_steps(None) == 25
    assert AESFlockTask.AES_FLOCK_V0.get_task().env_options() == {"state_format": "flat"}
    with pytest.raises(ValueError, match="continuous actions only"):
        task.get_env_fun(num_envs=1, continuous_actions=False, seed=0, device="cpu")
    with pytest.raises(ValueError, match="n_robot"):
        AESFlockTask.AES_FLOCK_V0.get_task(config={"n_robot": 9}).get_env_fun(1, True, 0, "cpu")


def test_mappo_on_the_image_state_fails_as_the_docs_say(tmp_path):
    # Why the task defaults to state_format="flat": BenchMARL's MLP critic cannot take (C, H, W).
    with pytest.raises(ValueError, match="MLP input value state"):
        tiny_experiment(MappoConfig, tmp_path, {**OPTIONS, "state_format": "image"})

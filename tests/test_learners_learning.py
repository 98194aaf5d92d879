"""Do the learners learn? On a small, easy configuration they must beat random actions clearly.

The configuration: N = 25 robots, episodes of 100 steps, the "trpo" preset (reward
-3 F + 0.1 psi + 0.2 mean(a)). Random actions score about -17 per episode there, the best constant
action about +15 (k = 0 removes the force term, high beta and alpha collect the action term), so a
learner that finds the reward's structure gains about 30. The assertion asks for 10 more than the
random policy's return, averaged over held-out initial states (evaluation seeds below 2**31 are
never training seeds), with :func:`swarm_marl.rollout.run_episode` measuring both.

Measured while writing this test (2 seeds each): TRPO 40 000 steps +10 and +1.5, TD3 (shared)
3 000 steps +16 and +16, DDPG 4 000 steps -7 and -6, PPO (shared) 20 000 steps +0.7 and -10.4.
The default run holds one centralised (TRPO) and one decentralised (TD3) learner, about a minute of
CPU; the other two are ``slow``, with a margin they cleared in both seeds.
"""

from __future__ import annotations

import numpy as np
import pytest

import swarm_marl
from swarm_marl import aes_flock_v0
from swarm_marl.algorithms import get_algorithm
from swarm_marl.rollout import run_episode

OPTIONS = {"n_robots": 25, "max_cycles": 100, "preset": "trpo"}
EVAL_SEEDS = (1000, 1001, 1002)


def _factory(setting: str):
    if setting == "centralised":
        return lambda: swarm_marl.AESFlockCentralisedEnv(**OPTIONS)
    return lambda: aes_flock_v0.parallel_env(**OPTIONS)


def _mean_return(policy) -> float:
    return float(np.mean([run_episode(policy, OPTIONS, seed).metrics["return"] for seed in EVAL_SEEDS]))


def _random_return(setting: str) -> float:
    random = get_algorithm("random", setting=setting, record_episodes=False).train(_factory(setting), 1, seed=0)
    return _mean_return(random)


def _check_learns(name: str, hyperparameters: dict, budget: int, margin: float) -> None:
    algorithm = get_algorithm(name, **hyperparameters)
    floor = _random_return(algorithm.setting)
    assert -25 < floor < -10  # the configuration is what the docstring describes
    policy = algorithm.train(_factory(algorithm.setting), budget, seed=0)
    learned = _mean_return(policy)
    assert learned > floor + margin, f"{name}: learned return {learned:.2f} vs random {floor:.2f} (margin {margin})"


def test_centralised_trpo_beats_random_actions() -> None:
    _check_learns("trpo", {"n_envs": 8}, 40_000, margin=10.0)


def test_decentralised_td3_beats_random_actions() -> None:
    _check_learns("td3_shared", {}, 3_000, margin=10.0)


@pytest.mark.slow
def test_centralised_ddpg_beats_random_actions() -> None:
    _check_learns("ddpg", {"learning_starts": 500}, 4_000, margin=5.0)


@pytest.mark.slow
def test_decentralised_ppo_beats_random_actions() -> None:
    _check_learns("ppo_shared", {}, 20_000, margin=4.0)

"""Task v1: its reward, its preset, and the regression tests of the springs-off exploit it removes.

Held-out episodes start from the benchmark's evaluation seeds (``seeding.evaluation_seeds(1_000_000,
10)``, as every built-in suite evaluates), at the paper's N = 100 and 1000 steps.
"""

from __future__ import annotations

import numpy as np
import pytest

from swarm_marl import AESFlockCentralisedEnv, aes_flock_v1
from swarm_marl.algorithms import policy_env_options
from swarm_marl.algorithms.references import FixedGains, StaticGainSearch, static_action_episodes
from swarm_marl.config import HAND_TUNED_GAINS, AESFlockConfig
from swarm_marl.core.rewards import bounded_reward, local_alignment
from swarm_marl.rollout import run_episode
from swarm_marl.seeding import evaluation_seeds

HELD_OUT = list(evaluation_seeds(1_000_000, 10))
V1 = AESFlockConfig(task="v1", n_robots=100, max_cycles=1000)


def test_v1_has_one_preset_and_the_v0_presets_belong_to_v0() -> None:
    assert V1.preset == "v1"
    np.testing.assert_array_equal(V1.action_bounds, [1.0, 100.0, 2.0])
    for preset in ("ddpg", "trpo"):
        with pytest.raises(ValueError, match=f"preset='{preset}' is invalid for task 'v1'.*belongs to task v0"):
            AESFlockConfig(task="v1", preset=preset)
    np.testing.assert_array_equal(AESFlockConfig(task="v1", action_bounds_override=(2, 3, 4)).action_bounds, [2, 3, 4])
    assert AESFlockConfig().replace(task="v1").preset == "v1"  # a task change takes the new task's default


def test_v1_team_reward_is_minus_10_unit_force_plus_3_polarisation_after_the_step() -> None:
    env = AESFlockCentralisedEnv(task="v1", n_robots=25, heading_noise=0.05)
    env.reset(seed=3)
    rng = np.random.default_rng(0)
    for _ in range(30):
        action = rng.uniform(-0.1, 1.1, 3)
        _, reward, _, _, info = env.step(action)
        expected = -10.0 * info["mean_force_unit"] + 3.0 * info["polarisation"]
        assert reward == bounded_reward(expected) == info["reward_total"]
        assert (info["reward_force"], info["reward_polarisation"]) == (-10.0 * info["mean_force_unit"],
                                                                         3.0 * info["polarisation"])
        assert "reward_force_change" not in info and "reward_action" not in info  # no such terms on v1
        # F_unit does not depend on the gains: the force at the k applied is k times smaller
        assert info["mean_force"] == pytest.approx(min(max(action[0], 0), 1) * info["mean_force_unit"], rel=1e-12)


def test_v1_local_reward_uses_each_robots_unit_force_and_local_alignment() -> None:
    env = aes_flock_v1.parallel_env(n_robots=16, reward_mode="local")
    env.reset(seed=1)
    rng = np.random.default_rng(2)
    for _ in range(5):
        actions = {agent: rng.random(3) for agent in env.agents}
        _, rewards, _, _, _ = env.step(actions)
        stiffness = np.array([min(max(a[0], 0.0), 1.0) for a in actions.values()])
        unit_force = np.linalg.norm(np.asarray(env.forces), axis=1) / np.where(stiffness > 0, stiffness, np.nan)
        alignment = local_alignment(np.asarray(env.headings)[None], env.lattice)[0]
        expected = -10.0 * unit_force + 3.0 * alignment
        np.testing.assert_allclose(list(rewards.values()), expected, rtol=1e-10)


def test_springs_off_is_the_worst_policy_on_v1_not_the_best() -> None:
    """On v0, k = 0 maximises the return; on v1 its mean held-out return is negative and below the box centre's."""
    springs_off, centre = (0.0, 0.5, 0.5), (0.5, 0.5, 0.5)
    episodes = static_action_episodes(V1, np.array([springs_off] * 10 + [centre] * 10), HELD_OUT * 2)
    off, mid = episodes.returns[:10].mean(), episodes.returns[10:].mean()
    assert off < 0.0 and off < mid
    # and on v0 springs off is the exploit it was: above the centre
    v0 = static_action_episodes(AESFlockConfig(n_robots=100), np.array([springs_off, centre] * 2), HELD_OUT[:4])
    assert v0.returns[0::2].mean() > v0.returns[1::2].mean()


def test_fixed_gains_1_50_1_2_order_in_at_least_9_of_10_held_out_episodes() -> None:
    """Through the fixed_gains reference on the centralised env (model level: action_bounds_override)."""
    algorithm = FixedGains(setting="centralised", gains=(1.0, 50.0, 1.2), record_episodes=False)
    policy = algorithm.train(lambda: AESFlockCentralisedEnv(task="v1"), 0, seed=0)
    options = policy_env_options(policy, {"task": "v1", "n_robots": 100, "max_cycles": 1000})
    assert options["action_bounds_override"] == (1.0, 50.0, 1.2)
    results = [run_episode(policy, options, seed).metrics for seed in HELD_OUT]
    ordered = [np.isfinite(r["time_to_order"]) and r["final_polarisation"] >= 0.95 for r in results]
    assert sum(ordered) >= 9, [r["time_to_order"] for r in results]


def test_hand_tuned_gains_act_inside_the_v1_box_without_an_override() -> None:
    algorithm = FixedGains(setting="decentralised", model_level=False, record_episodes=False)
    policy = algorithm.train(lambda: aes_flock_v1.parallel_env(n_robots=9), 0, seed=0)
    assert policy.env_overrides == {}
    gains = policy.act(np.zeros((9, 50), dtype=np.float32))[0] * V1.action_bounds
    np.testing.assert_allclose(gains, HAND_TUNED_GAINS, rtol=1e-7)
    with pytest.raises(ValueError, match="outside the env's action bounds"):  # v0's box does not hold alpha = 0.181
        FixedGains(setting="centralised", model_level=False).train(lambda: AESFlockCentralisedEnv(), 0, seed=0)


@pytest.mark.slow
def test_the_static_search_optimum_on_v1_orders_in_at_least_9_of_10_held_out_episodes() -> None:
    """paper_v1's static_search row (600 episodes, in the v1 box), trained on its own seeds, then held out."""
    search = StaticGainSearch(setting="centralised")
    policy = search.train(lambda: AESFlockCentralisedEnv(task="v1"), 600 * 1000, seed=0)
    action = np.asarray(policy.action, dtype=np.float64)
    episodes = static_action_episodes(V1, np.tile(action, (10, 1)), HELD_OUT)
    assert action[0] > 0.0 and (episodes.returns > 0).all()  # springs on
    assert np.isfinite(episodes.time_to_order).sum() >= 9, (action * V1.action_bounds, episodes.time_to_order)


def test_the_landscape_script_writes_each_cell_from_the_static_episodes(tmp_path) -> None:
    import csv
    import importlib.util
    from pathlib import Path

    script = Path(__file__).resolve().parents[1] / "benchmarks" / "v1_landscape.py"
    spec = importlib.util.spec_from_file_location("v1_landscape", script)
    assert spec is not None and spec.loader is not None
    landscape = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(landscape)
    landscape.main(["--points", "3", "--seeds", "2", "--n-robots", "9", "--out", str(tmp_path)])
    rows = list(csv.DictReader((tmp_path / "landscape.csv").open()))
    assert [(float(r["beta"]), float(r["alpha"])) for r in rows] == [(b, a) for b in (0, 50, 100) for a in (0, 1, 2)]
    config = AESFlockConfig(task="v1", n_robots=9)
    cell = static_action_episodes(config, np.array([[1.0, 0.5, 0.5]] * 2), [0, 1])  # beta 50, alpha 1
    assert float(rows[4]["mean_return"]) == cell.returns.mean()
    assert float(rows[4]["ordered_fraction"]) == np.isfinite(cell.time_to_order).mean()
    assert (tmp_path / "landscape.png").stat().st_size > 10_000

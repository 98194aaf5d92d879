"""The evaluation protocol: same initial states for every method, applicability by observation shape,
and rendering of one episode."""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from swarm_marl.algorithms import get_algorithm
from swarm_marl.benchmark.cli import main
from swarm_marl.benchmark.protocol import applicability, evaluate_policy, initial_states
from swarm_marl.rollout import EPISODE_METRICS, make_env

OPTIONS = {"n_robots": 9, "max_cycles": 20}
SEEDS = (1_000_000, 1_000_001, 1_000_002)


def _policy(spec: str, **hyperparameters: object):
    algorithm = get_algorithm(spec, **hyperparameters)
    return algorithm.train(lambda: make_env(algorithm.setting, OPTIONS), 0, 0)


def test_initial_states_are_what_either_env_resets_to() -> None:
    states = initial_states(OPTIONS, SEEDS)
    for setting in ("centralised", "decentralised"):
        env = make_env(setting, OPTIONS)
        for seed, state in zip(SEEDS, states, strict=True):
            env.reset(seed=seed)
            np.testing.assert_array_equal(env.positions, state["positions"])
            np.testing.assert_array_equal(env.headings, state["headings"])
    assert not np.array_equal(states[0]["positions"], states[1]["positions"])


def test_every_method_starts_its_episodes_from_the_same_states() -> None:
    policies = [
        _policy("constant"),
        _policy("random", setting="decentralised"),
        _policy("fixed_gains", setting="decentralised"),  # a model-level policy: its own action bounds
    ]
    starts = initial_states(OPTIONS, SEEDS[:1])[0]
    for policy in policies:
        evaluation = evaluate_policy(
            functools.partial(lambda p: p, policy), OPTIONS, SEEDS, snapshot_steps=(0, 10, 20, 99)
        )
        assert evaluation.snapshot_steps == (0, 10, 20)  # steps past the episode are dropped
        np.testing.assert_array_equal(evaluation.positions[0], starts["positions"].astype(np.float32))
        np.testing.assert_array_equal(evaluation.headings[0], starts["headings"].astype(np.float32))
        assert [set(m) for m in evaluation.metrics] == [set(EPISODE_METRICS)] * len(SEEDS)
        assert evaluation.traces["polarisation"].shape == (len(SEEDS), 21)


def test_episodes_depend_only_on_the_saved_policy_and_the_seed(tmp_path: Path) -> None:
    # A random-action policy carries a stream; reloading it for every episode makes an episode's
    # numbers a function of (saved policy, options, seed), whatever was evaluated before.
    from swarm_marl.algorithms import load_policy

    _policy("random", setting="decentralised").save(tmp_path / "random")
    reload = functools.partial(load_policy, tmp_path / "random")

    def table(seeds: tuple[int, ...]) -> pd.DataFrame:
        return pd.DataFrame(evaluate_policy(reload, OPTIONS, seeds).metrics)

    all_three = table(SEEDS)
    pd.testing.assert_frame_equal(table(SEEDS), all_three)
    pd.testing.assert_frame_equal(table(SEEDS[2:]), all_three.iloc[2:].reset_index(drop=True))
    assert all_three["return"].nunique() == 3


def test_applicability_follows_the_observation_shape() -> None:
    assert applicability("decentralised", OPTIONS, {**OPTIONS, "n_robots": 400}) is None
    assert applicability("centralised", OPTIONS, {**OPTIONS, "sensing_noise": 0.1}) is None
    assert (
        applicability("centralised", {**OPTIONS, "n_robots": 100}, {**OPTIONS, "n_robots": 99}) is None
    )  # same 10 x 10 image
    reason = applicability("centralised", OPTIONS, {**OPTIONS, "n_robots": 16})
    assert reason is not None and "(3, 4, 4)" in reason and "(3, 3, 3)" in reason
    assert applicability("decentralised", OPTIONS, {**OPTIONS, "lattice": "hex"}) is not None


def test_render_writes_a_gif_of_the_hand_tuned_gains(tmp_path: Path) -> None:
    pytest.importorskip("pygame", reason="rendering needs pygame (swarm_marl[render])")
    from PIL import Image

    out = tmp_path / "episode.gif"
    assert main(["render", "--env", "n_robots=9", "--env", "max_cycles=20", "--every", "5", "-o", str(out), "-q"]) == 0
    with Image.open(out) as image:
        assert image.n_frames == 5 and image.size == (600, 600)

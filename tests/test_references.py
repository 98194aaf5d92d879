"""The non-learning references (swarm_marl.algorithms.references), trained through the public API."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from swarm_marl.algorithms import EpisodeRecord, TrainingCallback, get_algorithm, policy_env_options, references
from swarm_marl.algorithms.references import RandomPolicy, static_action_episodes
from swarm_marl.config import HAND_TUNED_GAINS, AESFlockConfig
from swarm_marl.core import make_state, step, unit_spring_forces
from swarm_marl.rollout import make_env, run_episode
from swarm_marl.seeding import training_seeds

SMALL = {"n_robots": 9, "max_cycles": 15}
SETTINGS = ("centralised", "decentralised")
#: (entry-point name, hyperparameters small enough for SMALL budgets)
REFERENCES = [
    ("constant", {}),
    ("fixed_gains", {}),
    ("random", {}),
    ("static_search", {"n_seeds": 1, "grid_points": 2}),
]


class Recorder(TrainingCallback):
    """Keeps every callback event."""

    def __init__(self) -> None:
        self.starts: list[int] = []
        self.ends: list[int] = []
        self.progress: list[int] = []
        self.records: list[EpisodeRecord] = []

    def on_start(self, total_steps: int) -> None:
        self.starts.append(total_steps)

    def on_progress(self, env_steps: int, total_steps: int) -> None:
        self.progress.append(env_steps)

    def on_episode(self, record: EpisodeRecord) -> None:
        self.records.append(record)

    def on_end(self, env_steps: int) -> None:
        self.ends.append(env_steps)


def factory(setting: str, options: dict):
    return lambda: make_env(setting, options)


def observations_of(env, observation) -> np.ndarray:
    """What a policy acts on: the image with a batch axis, or the robots' observations stacked."""
    if isinstance(observation, dict):
        return np.stack([observation[agent] for agent in env.agents])
    return observation[None]


def assert_valid_actions(actions: np.ndarray, rows: int) -> None:
    assert actions.shape == (rows, 3) and actions.dtype == np.float32
    assert np.isfinite(actions).all() and (actions >= 0.0).all() and (actions <= 1.0).all()


# ---------------------------------------------------------------------- every reference, both settings
@pytest.mark.parametrize("setting", SETTINGS)
@pytest.mark.parametrize("spec, hyperparameters", REFERENCES, ids=[name for name, _ in REFERENCES])
def test_reference_trains_through_the_public_api_and_acts_validly(spec, hyperparameters, setting, tmp_path) -> None:
    algorithm = get_algorithm(spec, setting=setting, **hyperparameters)
    assert algorithm.setting == setting and algorithm.name == spec
    total = 2 * SMALL["max_cycles"] + 7
    recorder = Recorder()
    policy = algorithm.train(factory(setting, SMALL), total_steps=total, seed=4, callback=recorder)
    assert policy.setting == setting

    # Callback: one start and end, every finished episode reported in order, budget honoured.
    assert recorder.starts == [total] and len(recorder.ends) == 1
    records = recorder.records
    assert [r.episode for r in records] == list(range(len(records))) and len(records) >= 1
    assert all(r.length == SMALL["max_cycles"] and not r.diverged and np.isfinite(r.episode_return) for r in records)
    assert np.all(np.diff([r.env_steps for r in records]) >= 0)
    assert recorder.ends[0] == sum(r.length for r in records) == records[-1].env_steps <= total
    if spec != "static_search":
        assert len(records) == total // SMALL["max_cycles"]

    # Actions on real observations of the env the policy is evaluated in.
    env = make_env(setting, policy_env_options(policy, SMALL))
    observation, _ = env.reset(seed=0)
    assert_valid_actions(policy.act(observations_of(env, observation)), 1 if setting == "centralised" else SMALL["n_robots"])
    metrics = run_episode(policy, policy_env_options(policy, SMALL), seed=0).metrics
    assert metrics["length"] == SMALL["max_cycles"] and metrics["diverged"] == 0.0

    # Save and reload through the algorithm: same actions (a random policy restarts from its seed).
    policy.save(tmp_path)
    loaded = algorithm.load_policy(tmp_path)
    batch = observations_of(env, observation)
    if spec == "random":
        expected = np.random.default_rng(policy.seed).random((len(batch), 3), dtype=np.float32)
    else:
        expected = policy.act(batch)
    assert np.array_equal(loaded.act(batch), expected)
    assert loaded.env_overrides == policy.env_overrides


def test_load_refuses_a_policy_saved_by_another_reference(tmp_path) -> None:
    get_algorithm("random", record_episodes=False).train(factory("centralised", SMALL), 0, 0).save(tmp_path)
    with pytest.raises(ValueError, match="saved by 'random'"):
        get_algorithm("constant").load_policy(tmp_path)
    with pytest.raises(ValueError, match="is centralised"):
        get_algorithm("random", setting="decentralised").load_policy(tmp_path)


def test_training_seeds_are_reproducible_and_never_small_evaluation_seeds() -> None:
    seeds = training_seeds(7, 50)
    assert seeds == training_seeds(7, 50) and len(set(seeds)) == 50
    assert min(seeds) >= 2**31 and max(seeds) < 2**32
    assert not set(seeds) & set(training_seeds(8, 50))


@pytest.mark.parametrize(
    "spec, bad",
    [("constant", {"action": (0.5, 1.5, 0.5)}), ("constant", {"action": (0.5, 0.5)}), ("fixed_gains", {"gains": (1.0, -0.1, 0.1)}),
     ("random", {"setting": "both"}), ("static_search", {"n_seeds": 0}), ("static_search", {"grid_fraction": 0.0})],
)
def test_invalid_hyperparameters_raise(spec, bad) -> None:
    with pytest.raises(ValueError, match=next(iter(bad))):
        get_algorithm(spec, **bad)


# ------------------------------------------------------------------------ constant and random
def test_constant_action_is_mid_range_by_default_and_configurable() -> None:
    assert get_algorithm("constant").action == (0.5, 0.5, 0.5)
    policy = get_algorithm("constant", setting="decentralised", action=[0.1, 0.9, 0.3], record_episodes=False).train(
        factory("decentralised", SMALL), 0, 0)
    assert np.array_equal(policy.act(np.zeros((4, 50))), np.tile(np.float32([0.1, 0.9, 0.3]), (4, 1)))


def test_random_actions_are_uniform_fresh_per_call_and_per_robot_and_seeded() -> None:
    make = lambda seed: get_algorithm("random", setting="decentralised", record_episodes=False).train(
        factory("decentralised", SMALL), 0, seed)
    policy = make(3)
    draws = np.concatenate([policy.act(np.zeros((100, 50))) for _ in range(20)])
    assert_valid_actions(draws, 2000)
    assert len(np.unique(draws[:100], axis=0)) == 100  # one action per robot
    assert abs(draws.mean() - 0.5) < 0.02 and abs(draws.var() - 1 / 12) < 0.005  # uniform on [0, 1]
    again = make(3)
    assert np.array_equal(np.concatenate([again.act(np.zeros((100, 50))) for _ in range(20)]), draws)
    assert not np.array_equal(make(4).act(np.zeros((100, 50))), draws[:100])
    assert isinstance(policy, RandomPolicy) and policy.seed == 3


# ------------------------------------------------------------------------------- fixed gains
@pytest.mark.parametrize("preset", ["ddpg", "trpo"])
@pytest.mark.parametrize("setting", SETTINGS)
def test_fixed_gains_really_apply_the_hand_tuned_gains(setting: str, preset: str) -> None:
    options = {**SMALL, "preset": preset}
    policy = get_algorithm("fixed_gains", setting=setting, record_episodes=False).train(factory(setting, options), 0, 0)
    assert HAND_TUNED_GAINS == (1.0, 0.816, 0.181)
    assert policy.env_overrides == {"action_bounds_override": HAND_TUNED_GAINS}
    env = make_env(setting, policy_env_options(policy, options))
    observation, _ = env.reset(seed=2)
    start = make_state(np.array(env.positions)[None], np.array(env.headings)[None], env.lattice)
    actions = policy.act(observations_of(env, observation))
    if setting == "centralised":
        _, _, _, _, info = env.step(actions[0])
    else:
        _, _, _, _, infos = env.step(dict(zip(env.agents, actions)))
        info = infos["robot_0"]
    assert [info["mean_gain_k"], info["mean_gain_beta"], info["mean_gain_alpha"]] == [1.0, 0.816, 0.181]
    # The env moved exactly as the core does with these physical gains, and its forces are at k = 1.
    expected = step(start, np.array([[HAND_TUNED_GAINS]]), env.lattice, env.config, np.random.default_rng(0))
    assert np.array_equal(env.positions, expected.positions[0]) and np.array_equal(env.headings, expected.headings[0])
    assert np.array_equal(env.forces, 1.0 * unit_spring_forces(np.array(env.positions)[None], env.lattice)[0])


# ------------------------------------------------------------- batched episodes == env episodes
PARITY_CASES = [
    ("centralised", {"preset": "ddpg"}, True),
    ("centralised", {"preset": "trpo", "lattice": "hex"}, True),
    ("decentralised", {"preset": "ddpg"}, False),
    ("decentralised", {"preset": "trpo", "reward_mode": "local"}, False),
    ("centralised", {"preset": "trpo", "divergence_factor": 1.02, "max_cycles": 250}, True),  # k = 0 drifts apart
    ("centralised", {"sensing_noise": 0.05, "heading_noise": 0.02}, True),  # the env path
    ("decentralised", {"sensing_noise": 0.05, "heading_noise": 0.02, "substeps": 2}, True),
    ("centralised", {"task": "v1"}, True),
    ("decentralised", {"task": "v1", "reward_mode": "local"}, False),
]


@pytest.mark.parametrize("setting, extra, exact", PARITY_CASES)
def test_batched_static_episodes_equal_the_env_episode_returns(setting: str, extra: dict, exact: bool) -> None:
    options = {"n_robots": 16, "max_cycles": 120, **extra}
    config = AESFlockConfig(**options)
    actions = np.array([[0.5, 0.5, 0.5], [1.0, 0.25, 1.0], [0.0, 0.7, 0.2], [0.9, 0.3, 1.0]])
    seeds = [11, 11, 5, 2**31 + 3]
    batched = static_action_episodes(config, actions, seeds, setting, max_batch=3)  # two core batches
    for p, (action, seed) in enumerate(zip(actions, seeds)):
        policy = references.ConstantPolicy(action, setting, algorithm="constant", hyperparameters={}, env_options={})
        result = run_episode(policy, options, seed)
        got = (batched.returns[p], batched.final_polarisation[p])
        want = (result.metrics["return"], result.metrics["final_polarisation"])
        assert got == want if exact else got == pytest.approx(want, rel=1e-12, abs=1e-12)
        # (a running sum against numpy's pairwise mean: equal to rounding)
        assert batched.mean_force[p] == pytest.approx(np.mean(result.trace["mean_force"][1:]), rel=1e-12)
        assert batched.lengths[p] == result.metrics["length"]
        assert batched.diverged[p] == bool(result.metrics["diverged"])
        np.testing.assert_array_equal(batched.time_to_order[p], result.metrics["time_to_order"])
    if extra.get("task") == "v1":
        assert np.isfinite(batched.time_to_order).any() and np.isnan(batched.time_to_order).any()  # both branches
    if "divergence_factor" in extra:
        assert batched.diverged[2] and batched.lengths[2] < options["max_cycles"]  # the episode-end branch is covered


# ------------------------------------------------------------------------ static gain search
SEARCH = {"n_robots": 16, "max_cycles": 40, "preset": "trpo"}


def test_search_starts_episodes_only_from_training_seeds(monkeypatch: pytest.MonkeyPatch) -> None:
    seen: list[int] = []
    original = references.static_action_episodes

    def spy(config, actions, seeds, *args, **kwargs):
        seen.extend(seeds)
        return original(config, actions, seeds, *args, **kwargs)

    monkeypatch.setattr(references, "static_action_episodes", spy)
    resets: list[int | None] = []
    from gymnasium.utils import seeding  # the engine seeds each episode's start through it

    original_np_random = seeding.np_random

    def recording_np_random(seed=None):
        resets.append(seed)
        return original_np_random(seed)

    monkeypatch.setattr(seeding, "np_random", recording_np_random)
    policy = get_algorithm("static_search", n_seeds=3, grid_points=2).train(factory("centralised", SEARCH), 60 * 40 * 3, seed=9)
    search = policy.info["search"]
    assert set(seen) == set(search["training_seeds"]) == set(training_seeds(9, 3))
    assert len(seen) == search["episodes"] > 8 * 3  # the grid and at least one refinement poll
    seeded = [seed for seed in resets if seed is not None]  # (an env constructor may draw an unseeded generator)
    assert seeded and set(seeded) <= set(search["training_seeds"])  # every initial state the search built
    assert min(seen) >= 2**31  # so held-out evaluation seeds (0, 1, ...) are never trained on


@pytest.mark.parametrize("budget", [80, 80 * 7 - 1, 80 * 7, 12_345, 200_000])
def test_search_respects_its_budget_and_records_it(budget: int) -> None:
    recorder = Recorder()
    algorithm = get_algorithm("static_search", n_seeds=2, grid_points=4)
    policy = algorithm.train(factory("centralised", SEARCH), budget, seed=1, callback=recorder)
    search = policy.info["search"]
    assert search["env_steps"] <= budget and search["total_steps"] == budget
    assert search["episodes"] == len(recorder.records) and search["env_steps"] == sum(r.length for r in recorder.records)
    assert recorder.ends == [search["env_steps"]]
    cost = 2 * SEARCH["max_cycles"]
    grid = search["grid_points"]
    assert grid == 1 or grid**3 * cost <= algorithm.grid_fraction * budget
    assert search["episodes"] == 2 * len(search["evaluations"])  # every candidate once, on both seeds
    if budget < 7 * cost:  # no room for a poll of 6 candidates after the centre
        assert grid == 1 and search["episodes"] == 2
    if budget == 200_000:
        assert grid == 4 and search["final_step"] < algorithm.min_step  # converged inside the budget
    action, gains = np.array(search["action"]), np.array(search["gains"])
    assert ((action >= 0) & (action <= 1)).all() and np.allclose(gains, action * np.array([2.0, 5.0, 0.1]))
    assert np.array_equal(policy.act(np.zeros((1, 3, 4, 4)))[0], np.float32(search["action"]))
    assert search["score"] == max(score for _, score in search["evaluations"])


def test_search_refuses_a_budget_below_one_candidate() -> None:
    with pytest.raises(ValueError, match="too small"):
        get_algorithm("static_search", n_seeds=2).train(factory("centralised", SEARCH), 2 * 40 - 1, seed=0)


def test_search_is_deterministic_under_its_seed() -> None:
    run = lambda seed: get_algorithm("static_search", setting="decentralised", n_seeds=2, grid_points=3).train(
        factory("decentralised", SEARCH), 40_000, seed).info["search"]
    first, second, other = run(5), run(5), run(6)
    strip = lambda record: {k: v for k, v in record.items() if k != "wall_seconds"}
    assert strip(first) == strip(second)
    assert first["training_seeds"] != other["training_seeds"]


def test_search_beats_the_constant_and_random_actions_on_a_held_out_seed() -> None:
    options = {"n_robots": 25, "max_cycles": 300, "preset": "trpo"}
    searched = get_algorithm("static_search").train(factory("centralised", options), 30_000, seed=0)
    constant = get_algorithm("constant", record_episodes=False).train(factory("centralised", options), 0, 0)
    random = get_algorithm("random", record_episodes=False).train(factory("centralised", options), 0, 0)
    held_out = 0
    assert held_out not in searched.info["search"]["training_seeds"]
    returns = {name: run_episode(p, options, held_out).metrics["return"] for name, p in
               [("search", searched), ("constant", constant), ("random", random)]}
    # Measured: about +46 against about -36 and -34; the margin is the size of the baselines' returns.
    best_baseline = max(returns["constant"], returns["random"])
    assert returns["search"] - best_baseline > abs(best_baseline), returns
    assert dataclasses.asdict(get_algorithm("static_search")) == searched.hyperparameters


def test_search_stays_inside_its_box_and_holds_a_degenerate_axis_fixed() -> None:
    algorithm = get_algorithm("static_search", n_seeds=1, grid_points=3, low=(0.5, 0.0, 0.8), high=(1.0, 1.0, 0.8))
    search = algorithm.train(factory("centralised", SEARCH), 40_000, seed=2).info["search"]
    points = np.array([point for point, _ in search["evaluations"]])
    assert len(points) > 9  # the 3 x 3 grid of the two free axes, then polls
    assert (points[:, 0] >= np.float32(0.5)).all() and (points[:, 0] <= 1.0).all()
    assert (points[:, 2] == np.float32(0.8)).all()
    assert search["action"][0] >= np.float32(0.5) and search["action"][2] == np.float32(0.8)
    with pytest.raises(ValueError, match="low"):
        get_algorithm("static_search", low=(0.6, 0.0, 0.0), high=(0.5, 1.0, 1.0))

"""The seed-batched learners: one update equals SB3's, seeds of a group are independent runs.

* Same parameters, same batch: one (three) gradient steps of ``ddpg_batched`` / ``td3_shared_batched``
  with S = 1 give SB3's DDPG / TD3 parameters (actor, critic and targets) to 1e-6.
* S = 5: each seed's parameters after 200 updates equal that seed trained in a group of one to
  1e-5, and equal it in any other group composition.
* A seed is reproducible; policies save, reload in a fresh process and act like the trained one.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap

import numpy as np
import pytest
import torch as th
from stable_baselines3.common.type_aliases import ReplayBufferSamples
from stable_baselines3.common.vec_env import DummyVecEnv

import swarm_marl
from swarm_marl import aes_flock_v0
from swarm_marl.algorithms import TrainingCallback, load_policy, read_policy_metadata
from swarm_marl.algorithms.common.threads import torch_threads
from swarm_marl.algorithms.ddpg.batched import BatchedDDPG
from swarm_marl.algorithms.ddpg.sb3 import LeanDDPG, PaperDDPG

SMALL = {"n_robots": 16, "max_cycles": 30}

#: SB3 DDPG state-dict prefixes -> the batched learner's parameter names.
DDPG_NAMES = {
    "features_extractor.cnn.0": "conv1", "features_extractor.cnn.2": "conv2",
    "mu.0": "fc0", "mu.2": "fc1", "mu.4": "fc2", "qf0.0": "fc0", "qf0.2": "fc1", "qf0.4": "fc2",
}


def _sb3_params(state: dict[str, th.Tensor], network: str) -> dict[str, th.Tensor]:
    """One network of an SB3 policy's state dict under the batched names, with a seed axis of 1."""
    out = {}
    for key, tensor in state.items():
        if key.startswith(network + "."):
            module, _, kind = key[len(network) + 1:].rpartition(".")
            out[f"{DDPG_NAMES[module]}.{kind}"] = tensor.detach().clone()[None]
    return out


def _assert_equals_sb3(networks: dict[str, dict[str, th.Tensor]], sb3: dict[str, th.Tensor], sb3_params) -> None:
    """Each batched network's parameters equal the SB3 policy's network of that name, to 1e-6."""
    for name, params in networks.items():
        expected = sb3_params(sb3, name)
        assert expected.keys() == params.keys()
        for key in expected:
            np.testing.assert_allclose(params[key].detach().numpy(), expected[key].numpy(), rtol=0, atol=1e-6,
                                       err_msg=f"{name}.{key}")


def _random_batch(rng: np.random.Generator, obs_shape: tuple[int, ...], size: int = 32) -> ReplayBufferSamples:
    """A replay batch like SB3's: actions in [-1, 1], some terminal transitions."""
    def t(array):
        return th.as_tensor(np.asarray(array, dtype=np.float32))
    return ReplayBufferSamples(
        observations=t(rng.normal(size=(size, *obs_shape))),
        actions=t(rng.uniform(-1, 1, size=(size, 3))),
        next_observations=t(rng.normal(size=(size, *obs_shape))),
        dones=t(rng.uniform(size=(size, 1)) < 0.2),
        rewards=t(rng.normal(size=(size, 1))),
        discounts=None,
    )


def _as_batched(batch: ReplayBufferSamples) -> dict[str, th.Tensor]:
    flat = lambda x: x.reshape(1, x.shape[0], -1)
    return {"obs": flat(batch.observations), "next_obs": flat(batch.next_observations),
            "action": flat(batch.actions), "reward": flat(batch.rewards), "terminated": flat(batch.dones)}


def test_ddpg_batched_updates_equal_sb3s_on_the_same_batch() -> None:
    from stable_baselines3 import TD3

    env = swarm_marl.AESFlockCentralisedEnv(**SMALL)
    policy_class, policy_kwargs = PaperDDPG().policy_spec()
    model = LeanDDPG(policy_class, DummyVecEnv([lambda: env]), learning_starts=10_000, buffer_size=100,
                     batch_size=32, tau=0.001, learning_rate=1e-3, policy_kwargs=policy_kwargs, seed=3, device="cpu")
    model.learn(40)  # fills a few transitions; no update (learning_starts)
    with th.no_grad():  # a critic whose dQ/da is not tiny (the paper's +-3e-4 output layer barely moves the actor)
        for critic in (model.policy.critic, model.policy.critic_target):
            critic.qf0[4].weight.copy_(th.linspace(-0.2, 0.2, 200)[None])
    learner = BatchedDDPG()
    state = learner.init_state(learner.nets(env.observation_space.shape), [0])
    sb3 = model.policy.state_dict()
    for name, params in (("actor", state.actor), ("critic", state.critic), ("actor_target", state.actor_target),
                         ("critic_target", state.critic_target)):
        with th.no_grad():
            for key, tensor in _sb3_params(sb3, name).items():
                params[key].copy_(tensor)
    before = _sb3_params(sb3, "actor")
    rng = np.random.default_rng(0)
    with torch_threads(1):
        for _ in range(3):  # three steps, so that the momentum buffers are used too
            batch = _random_batch(rng, env.observation_space.shape)
            model.replay_buffer.sample = lambda *args, batch=batch, **kwargs: batch
            TD3.train(model, gradient_steps=1, batch_size=32)
            learner.update(state, _as_batched(batch))
    sb3 = model.policy.state_dict()
    _assert_equals_sb3({"actor": state.actor, "critic": state.critic, "actor_target": state.actor_target,
                        "critic_target": state.critic_target}, sb3, _sb3_params)
    moved = max(float((_sb3_params(sb3, "actor")[k] - before[k]).abs().max()) for k in before)
    assert moved > 1e-4  # the three steps did change the actor: the comparison is not trivially true


# ---------------------------------------------------------------------------- seed groups
DDPG_GROUP = {"learning_starts": 20, "hidden": (32, 32), "buffer_size": 300}
GROUP_STEPS = 220  # 200 updates after the warm-up


def _ddpg_group(seeds: list[int], steps: int = GROUP_STEPS, **changes) -> list[dict[str, np.ndarray]]:
    learner = BatchedDDPG(**{**DDPG_GROUP, **changes})
    policies = learner.train_seeds(lambda: swarm_marl.AESFlockCentralisedEnv(**SMALL), steps, seeds)
    return [{k: v.numpy().copy() for k, v in p.params.items()} for p in policies]


def _max_difference(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> float:
    assert a.keys() == b.keys()
    return max(float(np.abs(a[k] - b[k]).max()) for k in a)


@pytest.fixture(scope="module")
def ddpg_alone() -> dict[int, dict[str, np.ndarray]]:
    return {seed: _ddpg_group([seed])[0] for seed in range(5)}


def test_ddpg_group_of_five_equals_five_runs_alone(ddpg_alone) -> None:
    group = _ddpg_group(list(range(5)))
    for seed, params in enumerate(group):
        assert _max_difference(params, ddpg_alone[seed]) <= 1e-5, seed
    # and the seeds did learn different things (independent runs, not one run copied)
    assert _max_difference(group[0], group[1]) > 1e-3


def test_ddpg_group_composition_and_order_do_not_change_a_seed(ddpg_alone) -> None:
    group = _ddpg_group([4, 2, 9])
    assert _max_difference(group[0], ddpg_alone[4]) <= 1e-5
    assert _max_difference(group[1], ddpg_alone[2]) <= 1e-5


def test_ddpg_seed_is_reproducible_and_seeds_differ() -> None:
    first, second = _ddpg_group([7], steps=60), _ddpg_group([7], steps=60)
    assert _max_difference(first[0], second[0]) == 0.0
    assert _max_difference(first[0], _ddpg_group([8], steps=60)[0]) > 1e-3


class _Records(TrainingCallback):
    def __init__(self) -> None:
        self.records, self.progress, self.calls = [], [], []

    def on_start(self, total_steps: int) -> None:
        self.calls.append(("start", total_steps))

    def on_progress(self, env_steps: int, total_steps: int) -> None:
        self.progress.append(env_steps)

    def on_episode(self, record) -> None:
        self.records.append(record)

    def on_end(self, env_steps: int) -> None:
        self.calls.append(("end", env_steps))


def test_ddpg_group_records_each_seeds_episodes() -> None:
    callbacks = [_Records(), _Records()]
    BatchedDDPG(**DDPG_GROUP).train_seeds(lambda: swarm_marl.AESFlockCentralisedEnv(**SMALL), 75, [0, 1], callbacks)
    for callback in callbacks:
        assert callback.calls == [("start", 75), ("end", 75)]
        assert [r.episode for r in callback.records] == [0, 1]  # 30-step episodes: two end within 75 steps
        assert [r.env_steps for r in callback.records] == [30, 60]
        assert all(r.length == 30 and not r.diverged for r in callback.records)
        assert callback.progress[-1] == 75
    # the two seeds' swarms are different episodes
    assert callbacks[0].records[0].episode_return != callbacks[1].records[0].episode_return


def test_ddpg_batched_rejects_bad_seed_groups() -> None:
    learner = BatchedDDPG(**DDPG_GROUP)
    factory = lambda: swarm_marl.AESFlockCentralisedEnv(**SMALL)
    with pytest.raises(ValueError, match="repeat"):
        learner.train_seeds(factory, 10, [1, 1])
    with pytest.raises(ValueError, match="callbacks"):
        learner.train_seeds(factory, 10, [1, 2], [None])
    with pytest.raises(TypeError, match="centralised"):
        learner.train_seeds(lambda: aes_flock_v0.parallel_env(**SMALL), 10, [1])
    with pytest.raises(ValueError, match="4 x 4"):
        learner.train_seeds(lambda: swarm_marl.AESFlockCentralisedEnv(n_robots=9, max_cycles=5), 10, [1])


def test_ddpg_batched_policy_reloads_in_a_fresh_process(tmp_path) -> None:
    policy = BatchedDDPG(**DDPG_GROUP).train_seeds(lambda: swarm_marl.AESFlockCentralisedEnv(**SMALL), 40, [3, 4])[1]
    policy.save(tmp_path / "p")
    metadata = read_policy_metadata(tmp_path / "p")
    assert metadata.setting == "centralised" and metadata.hyperparameters["hidden"] == [32, 32]
    observations = np.random.default_rng(1).normal(size=(6, 3, 4, 4)).astype(np.float32)
    np.save(tmp_path / "obs.npy", observations)
    actions = policy.act(observations)
    assert actions.shape == (6, 3) and actions.dtype == np.float32 and ((actions >= 0) & (actions <= 1)).all()
    np.testing.assert_array_equal(load_policy(tmp_path / "p").act(observations), actions)
    script = textwrap.dedent(f"""
        import numpy as np
        from swarm_marl.algorithms import load_policy
        np.save({str(tmp_path / 'fresh.npy')!r}, load_policy({str(tmp_path / 'p')!r}).act(np.load({str(tmp_path / 'obs.npy')!r})))
    """)
    subprocess.run([sys.executable, "-c", script], check=True)
    np.testing.assert_array_equal(np.load(tmp_path / "fresh.npy"), actions)
    with pytest.raises(ValueError, match="hyperparameters build"):
        BatchedDDPG(hidden=(16, 16)).load_policy(tmp_path / "p")


# ------------------------------------------------------------------------------------ TD3
def _td3_sb3_params(state: dict[str, th.Tensor], network: str) -> dict[str, th.Tensor]:
    """SB3 TD3 actor (seed axis 1) or twin critics (rows 0, 1) under the batched names."""
    names = {"mu.0": "fc0", "mu.2": "fc1", "mu.4": "fc2", "0": "fc0", "2": "fc1", "4": "fc2"}
    if network.startswith("actor"):
        return {f"{names[k.rpartition('.')[0][len(network) + 1:]]}.{k.rpartition('.')[2]}": v.detach().clone()[None]
                for k, v in state.items() if k.startswith(network + ".")}
    out: dict[str, list[th.Tensor]] = {}
    for critic in ("qf0", "qf1"):
        prefix = f"{network}.{critic}."
        for key, tensor in state.items():
            if key.startswith(prefix):
                layer, _, kind = key[len(prefix):].rpartition(".")
                out.setdefault(f"{names[layer]}.{kind}", []).append(tensor.detach().clone())
    return {name: th.stack(tensors) for name, tensors in out.items()}


def test_td3_shared_batched_updates_equal_sb3s_on_the_same_batch() -> None:
    from stable_baselines3 import TD3

    from swarm_marl.algorithms.td3.batched import BatchedSharedTD3, TD3State
    from swarm_marl.algorithms.td3.sb3 import LeanTD3, SharedTD3
    from swarm_marl.vector.sb3 import AESFlockRobotVecEnv

    venv = AESFlockRobotVecEnv(1, **SMALL)
    policy_class, policy_kwargs = SharedTD3().policy_spec()
    model = LeanTD3(policy_class, venv, learning_starts=10_000, buffer_size=2000, batch_size=64, tau=0.005,
                    policy_kwargs=policy_kwargs, seed=3, device="cpu")
    model.learn(10 * venv.num_envs)
    with th.no_grad():  # a critic whose dQ/da is not tiny, so that the actor's steps are visible
        for critic in (model.policy.critic, model.policy.critic_target):
            for q in critic.q_networks:
                q[4].weight.copy_(th.linspace(-0.2, 0.2, 200)[None])
    # Adam divides each gradient element by its running RMS (+ eps), so an element whose float32
    # gradient is rounding noise (a batch sum that cancels, ~1e-8) moves by up to lr either way, in
    # each implementation differently. eps = 1e-3 on both sides (the same code path) keeps such
    # elements still, so the comparison is sharp; the learner's own Adam settings are checked below.
    for optimizer in (model.actor.optimizer, model.critic.optimizer):
        optimizer.param_groups[0]["eps"] = 1e-3
    learner = BatchedSharedTD3(batch_size=64)
    obs_dim = venv.observation_space.shape[0]
    sb3 = model.policy.state_dict()
    copies = {name: {k: v.requires_grad_(name in ("actor", "critic")) for k, v in _td3_sb3_params(sb3, name).items()}
              for name in ("actor", "critic", "actor_target", "critic_target")}
    state = TD3State(3, copies["actor"], copies["critic"], copies["actor_target"], copies["critic_target"],
                     th.optim.Adam(list(copies["actor"].values()), lr=1e-3, eps=1e-3, foreach=True),
                     th.optim.Adam(list(copies["critic"].values()), lr=1e-3, eps=1e-3, foreach=True))
    own = learner.init_state(obs_dim, [0])
    for mine, theirs in ((own.actor_optimizer, model.actor.optimizer), (own.critic_optimizer, model.critic.optimizer)):
        assert type(mine) is type(theirs)
        for key in ("lr", "betas", "eps", "weight_decay", "amsgrad", "foreach"):
            expected = 1e-8 if key == "eps" else theirs.defaults[key]
            assert mine.defaults[key] == expected, key
    before = _td3_sb3_params(sb3, "actor")
    rng = np.random.default_rng(0)
    with torch_threads(1):
        for k in range(4):  # policy delay 2: the actor and the targets move at steps 2 and 4
            batch = _random_batch(rng, (obs_dim,), size=64)
            model.replay_buffer.sample = lambda *args, batch=batch, **kwargs: batch
            th.manual_seed(100 + k)
            TD3.train(model, gradient_steps=1, batch_size=64)
            learner.update(state, _as_batched(batch), [th.Generator().manual_seed(100 + k)])
    sb3 = model.policy.state_dict()
    _assert_equals_sb3({"actor": state.actor, "critic": state.critics, "actor_target": state.actor_target,
                        "critic_target": state.critics_target}, sb3, _td3_sb3_params)
    assert max(float((_td3_sb3_params(sb3, "actor")[k] - before[k]).abs().max()) for k in before) > 1e-4


TD3_GROUP = {"learning_starts": 20, "hidden": (32, 32), "batch_size": 64, "buffer_size": 5000}


def _td3_group(seeds: list[int], steps: int = GROUP_STEPS) -> list[dict[str, np.ndarray]]:
    from swarm_marl.algorithms.td3.batched import BatchedSharedTD3

    policies = BatchedSharedTD3(**TD3_GROUP).train_seeds(lambda: aes_flock_v0.parallel_env(**SMALL), steps, seeds)
    return [{k: v.numpy().copy() for k, v in p.params.items()} for p in policies]


def test_td3_group_of_five_equals_five_runs_alone_in_any_composition() -> None:
    alone = {seed: _td3_group([seed])[0] for seed in (0, 1, 2, 3, 4)}
    group = _td3_group([0, 1, 2, 3, 4])
    for seed, params in enumerate(group):
        assert _max_difference(params, alone[seed]) <= 1e-5, seed
    other = _td3_group([3, 11])
    assert _max_difference(other[0], alone[3]) <= 1e-5
    assert _max_difference(group[0], group[1]) > 1e-3
    assert _max_difference(_td3_group([3], steps=GROUP_STEPS)[0], alone[3]) == 0.0  # reproducible


def test_td3_batched_policy_acts_per_robot_and_reloads(tmp_path) -> None:
    from swarm_marl.algorithms.td3.batched import BatchedSharedTD3

    policy = BatchedSharedTD3(**TD3_GROUP).train_seeds(lambda: aes_flock_v0.parallel_env(**SMALL), 40, [5])[0]
    policy.save(tmp_path / "p")
    assert read_policy_metadata(tmp_path / "p").setting == "decentralised"
    env = aes_flock_v0.parallel_env(n_robots=25, max_cycles=5)  # a shared policy applies to any N
    observations, _ = env.reset(seed=0)
    batch = np.stack([observations[a] for a in env.agents])
    actions = policy.act(batch)
    assert actions.shape == (25, 3) and ((actions >= 0) & (actions <= 1)).all()
    np.testing.assert_array_equal(load_policy(tmp_path / "p").act(batch), actions)


def test_the_batched_learners_satisfy_the_seed_group_protocol_and_the_sb3_ones_do_not() -> None:
    from swarm_marl.algorithms import Algorithm, SeedGroupAlgorithm
    from swarm_marl.algorithms.td3.batched import BatchedSharedTD3
    from swarm_marl.algorithms.td3.sb3 import SharedTD3

    for learner in (BatchedDDPG(), BatchedSharedTD3()):
        assert isinstance(learner, Algorithm) and isinstance(learner, SeedGroupAlgorithm)
    for learner in (PaperDDPG(), SharedTD3()):
        assert isinstance(learner, Algorithm) and not isinstance(learner, SeedGroupAlgorithm)


@pytest.mark.parametrize(
    ("batched", "reference"),
    [(BatchedDDPG, PaperDDPG), ("td3_shared_batched", "td3_shared")],
    ids=["ddpg", "td3_shared"],
)
def test_batched_learners_default_to_their_sb3_counterparts_settings(batched, reference) -> None:
    """Each learner file documents its own settings (CleanRL's Args); this keeps the two copies of the
    paper's hyperparameters from drifting apart: every setting both learners have defaults alike."""
    import dataclasses

    from swarm_marl.algorithms import get_algorithm

    batched = get_algorithm(batched) if isinstance(batched, str) else batched
    reference = get_algorithm(reference) if isinstance(reference, str) else reference
    mine = {f.name: f.default for f in dataclasses.fields(batched)}
    theirs = {f.name: f.default for f in dataclasses.fields(reference)}
    shared = sorted(set(mine) & set(theirs))
    assert len(shared) >= 8, shared  # the network, optimiser, buffer and noise settings
    assert {name: mine[name] for name in shared} == {name: theirs[name] for name in shared}
    assert batched.default_total_steps == reference.default_total_steps


# --------------------------------------------------------------------- one hyperparameter set
@pytest.mark.parametrize(("family", "sb3_only"), [
    ("ddpg", {"batch_norm", "train_freq", "gradient_steps", "n_envs"}),
    ("td3", {"train_freq", "gradient_steps", "n_copies"}),
])
def test_both_implementations_of_a_family_are_its_one_hyperparameter_set(family, sb3_only):
    import dataclasses

    from swarm_marl.algorithms.ddpg.hyperparameters import DDPGHyperparameters
    from swarm_marl.algorithms.td3.batched import BatchedSharedTD3
    from swarm_marl.algorithms.td3.hyperparameters import TD3Hyperparameters
    from swarm_marl.algorithms.td3.sb3 import SharedTD3

    base, sb3, batched = {"ddpg": (DDPGHyperparameters, PaperDDPG, BatchedDDPG),
                          "td3": (TD3Hyperparameters, SharedTD3, BatchedSharedTD3)}[family]
    assert issubclass(sb3, base) and issubclass(batched, base) and sb3.setting == batched.setting == base.setting
    shared = {field.name for field in dataclasses.fields(base)}
    assert {field.name for field in dataclasses.fields(batched)} == shared  # the batched learner adds nothing
    assert {field.name for field in dataclasses.fields(sb3)} - shared == sb3_only
    sb3_values, batched_values = dataclasses.asdict(sb3()), dataclasses.asdict(batched())
    assert {name: sb3_values[name] for name in shared} == batched_values
    # the same refusals, in the same words
    invalid = [{"learning_starts": -1}, {"learning_starts": 2.5}, {"gamma": 0.0}, {"batch_size": 0}, {"tau": -0.1},
               {"torch_threads": 0}]
    invalid += [{"momentum": 1.0}, {"noise": "pink"}, {"channels": (8,)}] if family == "ddpg" else \
        [{"noise_sigma": -0.1}, {"target_noise_clip": -1.0}, {"policy_delay": 0}]
    for options in invalid:
        with pytest.raises(ValueError) as from_sb3:
            sb3(**options)
        with pytest.raises(ValueError) as from_batched:
            batched(**options)
        assert str(from_sb3.value) == str(from_batched.value), options

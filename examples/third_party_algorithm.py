"""A complete third-party algorithm for swarm_marl, written against the public protocol only.

``HillClimb`` looks for one constant normalised action (k, beta, alpha) by stochastic hill climbing:
perturb the best action so far with Gaussian noise, run one training episode with the candidate,
keep it if its return is higher. It is small on purpose; it shows everything a plug-in needs:

* a class with ``name``, ``setting``, ``train(env_factory, total_steps, seed, callback)`` and
  ``load_policy(path)`` (here a frozen dataclass, whose fields are its hyperparameters);
* a policy with ``setting``, ``act(observations)`` and ``save(path)``, which writes ``policy.json``
  with ``swarm_marl.algorithms.save_policy_metadata`` so that ``swarm_marl.algorithms.load_policy``
  can reload it in any process (with ``trust_code=True``, or ``--trust-code`` on the command line,
  until the package registers it as an entry point: a policy naming unregistered code is refused).

Use it without installing anything::

    python examples/third_party_algorithm.py          # trains briefly, saves, reloads, evaluates

    from swarm_marl.algorithms import get_algorithm     # with the repository root on sys.path
    algo = get_algorithm("examples.third_party_algorithm:HillClimb", setting="decentralised")
    algo = get_algorithm("/abs/path/examples/third_party_algorithm.py:HillClimb")

or register it from your own package's ``pyproject.toml``::

    [project.entry-points."swarm_marl.algorithms"]
    hill_climb = "my_package.hill_climb:HillClimb"
"""

from __future__ import annotations

import json
import tempfile
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from swarm_marl.algorithms import (
    SETTINGS,
    EnvFactory,
    EpisodeRecord,
    Setting,
    TrainingCallback,
    env_options_of,
    get_algorithm,
    load_policy,
    read_policy_metadata,
    save_policy_metadata,
)
from swarm_marl.rollout import make_env, run_episode


class ConstantActionPolicy:
    """The same action for every swarm (centralised) or robot (decentralised)."""

    def __init__(self, action: np.ndarray, setting: Setting, env_options: dict[str, Any], hyperparameters: dict[str, Any]) -> None:
        self.action = np.asarray(action, dtype=np.float32)
        self.setting = setting
        self.env_options = env_options
        self.hyperparameters = hyperparameters

    def act(self, observations: np.ndarray) -> np.ndarray:
        return np.tile(self.action, (len(observations), 1))

    def save(self, path: str | Path) -> None:
        save_policy_metadata(path, algorithm=HillClimb, setting=self.setting,
                             env_options=self.env_options, hyperparameters=self.hyperparameters)
        (Path(path) / "action.json").write_text(json.dumps(self.action.tolist()))


@dataclass(frozen=True)
class HillClimb:
    """Stochastic hill climbing over one constant action, one training episode per candidate."""

    name: ClassVar[str] = "hill_climb"
    setting: Setting = "centralised"
    """"centralised" or "decentralised" (every robot takes the same action)."""
    noise: float = 0.2
    """Standard deviation of the Gaussian perturbation of the best action (normalised units)."""

    def __post_init__(self) -> None:
        if self.setting not in SETTINGS:
            raise ValueError(f"setting={self.setting!r} is invalid: expected one of {SETTINGS}")

    def train(self, env_factory: EnvFactory, total_steps: int, seed: int,
              callback: TrainingCallback | None = None) -> ConstantActionPolicy:
        callback = callback or TrainingCallback()
        rng = np.random.default_rng(seed)  # the run's only source of randomness
        env = env_factory()
        best, best_return = np.full(3, 0.5, dtype=np.float32), -np.inf
        candidate, steps, episode = best, 0, 0
        callback.on_start(total_steps)
        while steps < total_steps:
            # One episode of the candidate from a training seed (>= 2**31, never a small evaluation seed).
            episode_return, length, forces, done = 0.0, 0, [], False
            _, info = env.reset(seed=int(rng.integers(2**31, 2**32)))
            while not done and steps < total_steps:
                if self.setting == "centralised":
                    _, reward, terminated, truncated, info = env.step(candidate)
                else:
                    agents = env.agents
                    _, rewards, terminations, truncations, infos = env.step(dict.fromkeys(agents, candidate))
                    reward, info = float(np.mean(list(rewards.values()))), infos[agents[0]]
                    terminated, truncated = terminations[agents[0]], truncations[agents[0]]
                episode_return += float(reward)
                forces.append(info["mean_force"])
                length, steps, done = length + 1, steps + 1, terminated or truncated
            callback.on_progress(steps, total_steps)
            if not done:
                break  # the budget ran out mid-episode: an unfinished episode scores nothing
            callback.on_episode(EpisodeRecord(episode, steps, episode_return, float(np.mean(forces)),
                                              info["polarisation"], length, bool(info["diverged"])))
            episode += 1
            if episode_return > best_return:
                best, best_return = candidate, episode_return
            candidate = np.clip(best + self.noise * rng.standard_normal(3), 0.0, 1.0).astype(np.float32)
        options = env_options_of(env)
        env.close()
        callback.on_end(steps)
        return ConstantActionPolicy(best, self.setting, options, asdict(self))

    def load_policy(self, path: str | Path) -> ConstantActionPolicy:
        metadata = read_policy_metadata(path)
        action = np.asarray(json.loads((Path(path) / "action.json").read_text()), dtype=np.float32)
        return ConstantActionPolicy(action, metadata.setting, metadata.env_options, metadata.hyperparameters)


def main() -> None:
    """Train briefly on a small swarm, save, reload from disk, and compare with a constant mid-range action."""
    options = {"n_robots": 25, "max_cycles": 200, "preset": "trpo"}
    algorithm = HillClimb(setting="centralised")
    policy = algorithm.train(lambda: make_env("centralised", options), total_steps=20 * 200, seed=0)
    with tempfile.TemporaryDirectory() as directory:
        policy.save(directory)
        # Through policy.json, as a fresh process would. It names this file, not a registered or
        # bundled algorithm, so loading needs trust_code=True: we wrote it a line above.
        reloaded = load_policy(directory, trust_code=True)
        print(f"saved as {read_policy_metadata(directory).algorithm!r}; reloaded action {reloaded.act(np.zeros((1, 3, 5, 5)))[0]}")
    baseline = get_algorithm("constant", setting="centralised", record_episodes=False).train(
        lambda: make_env("centralised", options), total_steps=0, seed=0)
    for label, candidate in (("hill_climb", reloaded), ("constant 0.5", baseline)):
        metrics = run_episode(candidate, options, seed=0).metrics  # held-out seed 0
        print(f"{label:>12}: return {metrics['return']:8.2f}  final polarisation {metrics['final_polarisation']:.3f}")


if __name__ == "__main__":
    main()

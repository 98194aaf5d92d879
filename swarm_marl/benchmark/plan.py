"""The plan of a sweep: which runs a suite holds, and what determines each one's results.

* :func:`plan_runs` turns a suite into :class:`RunSpec` s (seed-major order, so a partial sweep
  holds every algorithm at its first seeds first); :func:`select_runs` picks those that
  ``--only KEY=VALUE`` names.
* :meth:`RunSpec.fingerprint` hashes everything that determines a run's results;
  :func:`training_key` only what determines its training, so that a run can take the trained policy
  of an identically trained run in another results folder (:class:`ReusedTraining`, found by
  :func:`swarm_marl.benchmark.store.find_trained_runs`).
"""

from __future__ import annotations

import functools
import hashlib
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from swarm_marl.api import EpisodeRecord, Setting
from swarm_marl.benchmark.protocol import applicability
from swarm_marl.benchmark.suites import AlgorithmEntry, Condition, FrozenMap, Suite, frozen_fields
from swarm_marl.config import CONFIG_DEFAULTS

#: The fields of a run's description that decide its training, and so its saved policy. Two runs
#: equal in these train the same policy, whatever their suite, label or evaluation scenarios.
TRAINING_FIELDS = ("spec", "hyperparameters", "setting", "train_options", "seed", "total_steps")


def training_key(description: Mapping[str, Any]) -> str:
    """A hash of what decides a run's training (:data:`TRAINING_FIELDS` of a ``run.json`` "run" or
    :meth:`RunSpec.describe`)."""
    text = json.dumps({key: description[key] for key in TRAINING_FIELDS}, sort_keys=True, allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


@dataclass(frozen=True)
class ReusedTraining:
    """The training of a finished run in another results folder, lent to a run with the same
    :func:`training_key`: its saved policy, learning curve and training time."""

    source: str
    """The source run's folder, relative to the results root ("paper/runs/ddpg/n100/seed_0")."""
    policy_archive: bytes
    records: tuple[EpisodeRecord, ...]
    train_seconds: float
    env_steps: int
    git_commit: str
    """The commit that trained it (this sweep's commit is recorded separately)."""
    fingerprint: str
    trust_code: bool = False
    """Import the code the lent policy names whatever it is (``bench --trust-code``); otherwise only
    the code this run's own spec names, registered entry points and swarm_marl's own."""

    def describe(self) -> dict[str, Any]:
        return {"run": self.source, "git_commit": self.git_commit, "fingerprint": self.fingerprint}


@dataclass(frozen=True)
class ScenarioPlan:
    """One evaluation scenario of a run: its env options, or why the policy cannot act there."""

    name: str
    options: FrozenMap
    """The scenario's env options (the training env's, updated by the scenario's)."""
    skip_reason: str | None = None

    def __post_init__(self) -> None:
        frozen_fields(self, "options")


@dataclass(frozen=True)
class RunSpec:
    """Everything that determines one run's results (and nothing that does not)."""

    suite: str
    label: str
    spec: str
    hyperparameters: FrozenMap
    """Keyword arguments of the algorithm's constructor: ``get_algorithm(spec, **hyperparameters)``."""
    setting: Setting
    train: str
    train_options: FrozenMap
    """Env options of the training env: ``make_env(setting, train_options)``."""
    seed: int
    total_steps: int
    scenarios: tuple[ScenarioPlan, ...]
    eval_seeds: tuple[int, ...]
    snapshot_steps: tuple[int, ...]
    reuse: ReusedTraining | None = field(default=None, compare=False, repr=False)
    """Training lent by another results folder (set by the sweep; not part of the fingerprint, since
    the same training gives the same policy)."""

    def __post_init__(self) -> None:
        frozen_fields(self, "hyperparameters", "train_options")

    @property
    def run_id(self) -> str:
        return f"{self.label}/{self.train}/seed_{self.seed}"

    @property
    def path(self) -> Path:
        """The run's folder, relative to the suite's results folder."""
        return Path("runs", self.label, self.train, f"seed_{self.seed}")

    def describe(self) -> dict[str, Any]:
        """A plain-JSON description (what ``run.json`` records and the fingerprint hashes)."""
        return {
            "suite": self.suite,
            "label": self.label,
            "spec": self.spec,
            "hyperparameters": dict(self.hyperparameters),
            "setting": self.setting,
            "train": self.train,
            "train_options": dict(self.train_options),
            "seed": self.seed,
            "total_steps": self.total_steps,
            "scenarios": [
                {"name": s.name, "options": dict(s.options), "skip_reason": s.skip_reason} for s in self.scenarios
            ],
            "eval_seeds": list(self.eval_seeds),
            "snapshot_steps": list(self.snapshot_steps),
        }

    @functools.cached_property
    def fingerprint(self) -> str:
        text = json.dumps(self.describe(), sort_keys=True, allow_nan=False)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    @property
    def training_key(self) -> str:
        return training_key(self.describe())


def _bound(value: int) -> str:
    """``value``, as ``2**k - 1`` where it is one (how the limits of seed generators are known)."""
    return f"2**{value.bit_length()} - 1" if value > 1 and (value + 1) & value == 0 else str(value)


def check_learner_limits(algorithm: Any, suite: Suite, entry: AlgorithmEntry, condition: Condition) -> None:
    """``ValueError`` for what ``algorithm`` declares it cannot take, found when the suite is planned
    rather than when its run starts: training seeds above its ``max_seed`` and training envs with
    fewer robots than its ``min_robots`` (optional class attributes; absent: no limit)."""
    where = f"suite {suite.name!r}: algorithm {entry.label!r} ({entry.spec})"
    max_seed = getattr(algorithm, "max_seed", None)
    if max_seed is not None:
        too_large = [seed for seed in suite.seeds if seed > max_seed]
        if too_large:
            raise ValueError(f"{where} takes training seeds up to {_bound(max_seed)}, got seed {too_large[0]}")
    min_robots = getattr(algorithm, "min_robots", None)
    n_robots = suite.train_options(entry, condition).get("n_robots", CONFIG_DEFAULTS["n_robots"])
    if min_robots is not None and n_robots < min_robots:
        raise ValueError(
            f"{where}, train {condition.name!r}: n_robots={n_robots} is invalid for it: it needs at least {min_robots} robots"
        )


def plan_runs(suite: Suite) -> list[RunSpec]:
    """Every run of ``suite``, seed-major. Builds each algorithm once (``get_algorithm``) to learn
    its setting, which decides which scenarios its policies apply to, and its limits
    (:func:`check_learner_limits`)."""
    from swarm_marl.algorithms import get_algorithm

    per_entry: list[tuple[AlgorithmEntry, Condition, FrozenMap, Setting, tuple[ScenarioPlan, ...]]] = []
    for condition in suite.train:
        for entry in suite.algorithms:
            algorithm = get_algorithm(entry.spec, **entry.hyperparameters)
            setting: Setting = algorithm.setting
            train_options = suite.train_options(entry, condition)
            check_learner_limits(algorithm, suite, entry, condition)
            plans: list[ScenarioPlan] = []
            for scenario in suite.scenarios:
                options = suite.eval_options(entry, condition, scenario)
                plans.append(ScenarioPlan(scenario.name, options, applicability(setting, train_options, options)))
            per_entry.append((entry, condition, train_options, setting, tuple(plans)))
    plan = []
    for seed in suite.seeds:
        for entry, condition, train_options, setting, scenarios in per_entry:
            plan.append(
                RunSpec(
                    suite=suite.name,
                    label=entry.label,
                    spec=entry.spec,
                    hyperparameters=entry.hyperparameters,
                    setting=setting,
                    train=condition.name,
                    train_options=train_options,
                    seed=seed,
                    total_steps=entry.budget(train_options),
                    scenarios=scenarios,
                    eval_seeds=suite.eval_seeds,
                    snapshot_steps=suite.snapshot_steps,
                )
            )
    return plan


#: Keys that ``--only KEY=VALUE[,VALUE...]`` filters on.
FILTER_KEYS = ("algorithm", "train", "seed", "setting")


def select_runs(plan: Sequence[RunSpec], only: Mapping[str, Sequence[str]]) -> list[RunSpec]:
    """The runs matching every ``only`` key (any of its values): algorithm (label), train, seed, setting."""
    unknown = sorted(set(only) - set(FILTER_KEYS))
    if unknown:
        raise ValueError(f"--only key(s) {unknown} are invalid: expected any of {list(FILTER_KEYS)}")

    def value(spec: RunSpec, key: str) -> str:
        return str({"algorithm": spec.label, "train": spec.train, "seed": spec.seed, "setting": spec.setting}[key])

    for key, values in only.items():
        known = sorted({value(spec, key) for spec in plan})
        missing = sorted({str(v) for v in values} - set(known))
        if missing:
            raise ValueError(
                f"--only {key}={','.join(missing)} matches no run of the suite; its {key} values are {known}"
            )
    return [spec for spec in plan if all(value(spec, key) in {str(v) for v in values} for key, values in only.items())]

"""Benchmark suites: which algorithms, trained where, for how long, from which seeds, evaluated where.

A suite is a frozen :class:`Suite`, built from a plain mapping (a TOML or YAML file, or one of the
built-ins in :data:`BUILTIN_SUITES`) by :func:`suite_from_mapping`, which rejects unknown keys at
every level and checks every env option against :class:`swarm_marl.config.AESFlockConfig`. A suite
file looks like this (TOML; YAML with the same structure works when pyyaml is installed)::

    name = "my_suite"
    description = "PPO against the hand-tuned gains at N = 25"
    seeds = [0, 1, 2]
    eval_episodes = 5
    snapshot_steps = [0, 100, 200]

    [env]                      # base options of every env (AESFlockConfig fields)
    n_robots = 25
    max_cycles = 200

    [[algorithms]]
    label = "ppo_shared"       # name in tables and folders
    spec = "ppo_shared"        # entry-point name or "package.module:Name"
    episodes = 20              # budget: training episodes of max_cycles steps (or steps = ...)
    env = { preset = "trpo" }  # options for this algorithm's training and evaluation envs
    hyperparameters = { n_envs = 2 }

    [[algorithms]]
    label = "fixed_gains"
    spec = "fixed_gains"
    steps = 0
    hyperparameters = { setting = "decentralised" }

    [[train]]                  # training conditions (default: one named "default")
    name = "n25"
    env = {}

    [[scenarios]]              # evaluation scenarios, applied on top of the training env
    name = "nominal"
    [[scenarios]]
    name = "noisy"
    env = { sensing_noise = 0.05 }

A suite may also say ``reuse_training_from = ["paper"]``: runs trained identically in
``results/paper`` (same spec, hyperparameters, setting, training env, seed and budget) are not
trained again; their saved policies are evaluated on this suite's scenarios (``run.json`` records
``training_reused_from``).

Flag overrides (``swarm-marl bench SUITE --set KEY=VALUE``) edit the mapping before it is
validated: ``eval_episodes=3``, ``env.max_cycles=100``, ``algorithms.ppo_shared.episodes=5``,
``scenarios.noisy.env.sensing_noise=0.1`` (tables in a list are addressed by label or name).
"""

from __future__ import annotations

import copy
import dataclasses
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import tomllib

from swarm_marl.benchmark.protocol import check_seeds_disjoint, evaluation_seeds
from swarm_marl.config import CONFIG_DEFAULTS, AESFlockConfig

#: A frozen mapping: sorted (key, value) pairs, values frozen recursively (lists become tuples,
#: nested mappings :class:`FrozenMap`). Plain tuples pickle, so suites travel to worker processes.
Frozen = tuple[tuple[str, Any], ...]


class FrozenMap(tuple):  # type: ignore[type-arg]
    """A nested mapping inside a :data:`Frozen` value (told apart from a list of pairs by its type)."""


_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.+-]*")


def check_folder_name(name: Any, what: str) -> str:
    """``name`` if it can name one folder under the results root (letters, digits and ``_ . + -``,
    not starting with ``.`` or a separator: never ``..``, ``.`` or a path); ``ValueError`` naming
    ``what`` otherwise. Every name that becomes a folder (suite, ``--name``, labels, training
    conditions, ``reuse_training_from``) goes through here."""
    if not isinstance(name, str) or not _NAME.fullmatch(name):
        raise ValueError(
            f"{what} {name!r} is invalid: expected letters, digits and _ . + - , not starting with '.' "
            "(it names one folder)"
        )
    return name


def freeze(mapping: Mapping[str, Any] | None) -> Frozen:
    """A hashable, immutable copy of a mapping of options (see :data:`Frozen`)."""

    def frozen_value(value: Any) -> Any:
        if isinstance(value, Mapping):
            return FrozenMap(freeze(value))
        if isinstance(value, (list, tuple)):
            return tuple(frozen_value(item) for item in value)
        return value

    return tuple(sorted((str(key), frozen_value(value)) for key, value in (mapping or {}).items()))


def thaw(frozen: Frozen) -> dict[str, Any]:
    """The plain dict (tuples back to lists) of a :data:`Frozen` mapping."""

    def plain(value: Any) -> Any:
        if isinstance(value, FrozenMap):
            return {key: plain(item) for key, item in value}
        if isinstance(value, tuple):
            return [plain(item) for item in value]
        return value

    return {key: plain(value) for key, value in frozen}


@dataclass(frozen=True)
class AlgorithmEntry:
    """One algorithm of a suite, with its hyperparameters and training budget."""

    label: str
    """Name in tables, plots and result folders; unique in the suite."""
    spec: str
    """What :func:`swarm_marl.algorithms.get_algorithm` resolves: entry-point name or "module:Name"."""
    hyperparameters: Frozen = ()
    """Keyword arguments of the algorithm's constructor."""
    episodes: int | None = None
    """Training budget in episodes of the training env (times its ``max_cycles`` env steps)."""
    steps: int | None = None
    """Training budget in env steps (one control step of one swarm). Exactly one of the two is set."""
    env: Frozen = ()
    """Env options of this algorithm's training and evaluation envs (for example its reward preset)."""

    def budget(self, train_options: Mapping[str, Any]) -> int:
        """Env steps of training in an env with these options."""
        if self.steps is not None:
            return self.steps
        assert self.episodes is not None
        return self.episodes * int(train_options.get("max_cycles", CONFIG_DEFAULTS["max_cycles"]))


@dataclass(frozen=True)
class Condition:
    """A named set of env options: a training condition or an evaluation scenario."""

    name: str
    env: Frozen = ()


@dataclass(frozen=True)
class Suite:
    """Algorithms x training conditions x seeds, each run evaluated on every scenario it applies to."""

    name: str
    """Results go to ``results/<name>/``."""
    algorithms: tuple[AlgorithmEntry, ...]
    seeds: tuple[int, ...]
    """Training seeds; each run's seed. Evaluation seeds are disjoint from them (checked)."""
    description: str = ""
    env: Frozen = ()
    """Base env options of every env of the suite."""
    train: tuple[Condition, ...] = (Condition("default"),)
    """Training conditions: env options on top of ``env``; every algorithm is trained in each."""
    scenarios: tuple[Condition, ...] = (Condition("nominal"),)
    """Evaluation scenarios: env options on top of a run's training env."""
    eval_episodes: int = 10
    """Evaluation episodes per trained policy and scenario; the same for every method."""
    eval_seed_base: int = 1_000_000
    """Evaluation episode e starts from ``reset(seed=eval_seed_base + e)``, for every method."""
    snapshot_steps: tuple[int, ...] = (0, 500, 1000)
    """Steps of the swarm snapshots (positions and headings) kept from each scenario's first episode."""
    bootstrap_reps: int = 10_000
    """Bootstrap resamples of the IQM intervals."""
    bootstrap_seed: int = 0
    """Seed of the one generator behind the bootstrap, so summaries are reproducible."""
    confidence: float = 0.95
    reuse_training_from: tuple[str, ...] = ()
    """Results folders (names under the same results root, e.g. ``"paper"``) whose finished runs lend
    their trained policies: a run whose training is defined identically there (same algorithm spec,
    hyperparameters, setting, training env, seed and budget) is evaluated on that saved policy
    instead of training again. Folders that do not exist, or hold no such run, lend nothing."""

    def __post_init__(self) -> None:
        def fail(message: str) -> None:
            raise ValueError(f"suite {self.name!r}: {message}")

        check_folder_name(self.name, "suite name")
        if not self.algorithms:
            fail("algorithms is empty: expected at least one [[algorithms]] table")
        for kind, names in (
            ("algorithm label", [entry.label for entry in self.algorithms]),
            ("train condition name", [condition.name for condition in self.train]),
            ("scenario name", [scenario.name for scenario in self.scenarios]),
        ):
            for name in names:
                try:
                    check_folder_name(name, kind)
                except ValueError as error:
                    fail(str(error))
            duplicates = sorted({name for name in names if names.count(name) > 1})
            if duplicates:
                fail(f"duplicate {kind}(s) {duplicates}")
        if not self.train:
            fail("train is empty: expected at least one training condition")
        if not self.scenarios:
            fail("scenarios is empty: expected at least one evaluation scenario")
        for entry in self.algorithms:
            if (entry.episodes is None) == (entry.steps is None):
                fail(
                    f"algorithm {entry.label!r}: set exactly one of episodes and steps "
                    f"(got episodes={entry.episodes}, steps={entry.steps})"
                )
            for key in ("episodes", "steps"):
                value = getattr(entry, key)
                if value is not None and (isinstance(value, bool) or not isinstance(value, int) or value < 0):
                    fail(f"algorithm {entry.label!r}: {key}={value!r} is invalid: expected an integer >= 0")
            if not isinstance(entry.spec, str) or not entry.spec:
                fail(
                    f"algorithm {entry.label!r}: spec={entry.spec!r} is invalid: "
                    "expected an entry-point name or 'module:Name'"
                )
        if not self.seeds or any(isinstance(s, bool) or not isinstance(s, int) or s < 0 for s in self.seeds):
            fail(f"seeds={list(self.seeds)!r} is invalid: expected a non-empty list of integers >= 0")
        if len(set(self.seeds)) != len(self.seeds):
            fail(f"seeds={list(self.seeds)!r} has duplicates")
        for key in ("eval_episodes", "bootstrap_reps"):
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                fail(f"{key}={value!r} is invalid: expected an integer >= 1")
        for key in ("eval_seed_base", "bootstrap_seed"):
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                fail(f"{key}={value!r} is invalid: expected an integer >= 0")
        if not isinstance(self.snapshot_steps, tuple) or any(
            isinstance(s, bool) or not isinstance(s, int) or s < 0 for s in self.snapshot_steps
        ):
            fail(f"snapshot_steps={list(self.snapshot_steps)!r} is invalid: expected integers >= 0")
        if not isinstance(self.reuse_training_from, tuple) or any(
            not isinstance(source, str) or not _NAME.fullmatch(source) for source in self.reuse_training_from
        ):
            fail(
                f"reuse_training_from={self.reuse_training_from!r} is invalid: "
                "expected a list of results folder names (letters, digits and _ . + -)"
            )
        if not 0.0 < self.confidence < 1.0:
            fail(f"confidence={self.confidence!r} is invalid: expected a number in (0, 1)")
        check_seeds_disjoint(self.seeds, evaluation_seeds(self.eval_seed_base, self.eval_episodes))
        # Every env the suite will build must be a valid configuration: fail now, not hours in.
        for entry in self.algorithms:
            for condition in self.train:
                for scenario in self.scenarios:
                    options = self.eval_options(entry, condition, scenario)
                    try:
                        AESFlockConfig.from_kwargs(**options)
                    except ValueError as error:
                        fail(
                            f"algorithm {entry.label!r}, train {condition.name!r}, scenario {scenario.name!r}: {error}"
                        )

    # ------------------------------------------------------------------------- options
    def train_options(self, entry: AlgorithmEntry, condition: Condition) -> dict[str, Any]:
        """Env options of ``entry``'s training env in ``condition``: suite env, then condition, then algorithm."""
        return {**thaw(self.env), **thaw(condition.env), **thaw(entry.env)}

    def eval_options(self, entry: AlgorithmEntry, condition: Condition, scenario: Condition) -> dict[str, Any]:
        """Env options of evaluating ``entry`` trained in ``condition`` on ``scenario`` (before the
        policy's own ``env_overrides``)."""
        return {**self.train_options(entry, condition), **thaw(scenario.env)}

    @property
    def eval_seeds(self) -> tuple[int, ...]:
        return evaluation_seeds(self.eval_seed_base, self.eval_episodes)

    def algorithm(self, label: str) -> AlgorithmEntry:
        for entry in self.algorithms:
            if entry.label == label:
                return entry
        raise KeyError(
            f"suite {self.name!r} has no algorithm labelled {label!r}; it has {[e.label for e in self.algorithms]}"
        )

    def to_mapping(self) -> dict[str, Any]:
        """The plain mapping that :func:`suite_from_mapping` turns back into this suite."""
        data: dict[str, Any] = {}
        for item in dataclasses.fields(self):
            value = getattr(self, item.name)
            if item.name == "algorithms":
                data["algorithms"] = [
                    {
                        "label": entry.label,
                        "spec": entry.spec,
                        "hyperparameters": thaw(entry.hyperparameters),
                        **({"episodes": entry.episodes} if entry.episodes is not None else {"steps": entry.steps}),
                        "env": thaw(entry.env),
                    }
                    for entry in value
                ]
            elif item.name in ("train", "scenarios"):
                data[item.name] = [{"name": condition.name, "env": thaw(condition.env)} for condition in value]
            elif item.name == "env":
                data["env"] = thaw(value)
            elif isinstance(value, tuple):
                data[item.name] = list(value)
            else:
                data[item.name] = value
        return data


# ----------------------------------------------------------------------------- parsing
_SUITE_KEYS = {f.name for f in dataclasses.fields(Suite)}
_ALGORITHM_KEYS = {f.name for f in dataclasses.fields(AlgorithmEntry)}
_CONDITION_KEYS = {f.name for f in dataclasses.fields(Condition)}


def _check_keys(mapping: Any, accepted: set[str], where: str, required: Sequence[str] = ()) -> None:
    if not isinstance(mapping, Mapping):
        raise ValueError(f"{where} must be a table (mapping), got {type(mapping).__name__}")
    unknown = sorted(set(mapping) - accepted)
    if unknown:
        raise ValueError(f"unknown key(s) {unknown} in {where}; accepted keys are {sorted(accepted)}")
    missing = [key for key in required if key not in mapping]
    if missing:
        raise ValueError(f"{where} lacks the required key(s) {missing}")


def _options(value: Any, where: str) -> Frozen:
    if value is None:
        return ()
    if not isinstance(value, Mapping):
        raise ValueError(f"{where} must be a table of options, got {type(value).__name__}")
    known = set(CONFIG_DEFAULTS)
    unknown = sorted(set(value) - known)
    if unknown:
        raise ValueError(f"unknown env option(s) {unknown} in {where}; accepted options are {sorted(known)}")
    return freeze(value)


def suite_from_mapping(data: Mapping[str, Any], source: str = "suite") -> Suite:
    """Build and validate a :class:`Suite` from a plain mapping; unknown keys raise ``ValueError``."""
    _check_keys(data, _SUITE_KEYS, source, required=("name", "algorithms", "seeds"))
    name = data["name"]
    where = f"{source} ({name!r})"
    raw_algorithms = data["algorithms"]
    if not isinstance(raw_algorithms, Sequence) or isinstance(raw_algorithms, (str, bytes)):
        raise ValueError(f"{where}: algorithms must be a list of tables")
    algorithms = []
    for index, item in enumerate(raw_algorithms):
        at = f"{where} algorithms[{index}]"
        _check_keys(item, _ALGORITHM_KEYS, at, required=("label",))
        hyperparameters = item.get("hyperparameters") or {}
        if not isinstance(hyperparameters, Mapping):
            raise ValueError(f"{at}.hyperparameters must be a table, got {type(hyperparameters).__name__}")
        algorithms.append(
            AlgorithmEntry(
                label=item["label"],
                spec=item.get("spec", item["label"]),
                hyperparameters=freeze(hyperparameters),
                episodes=item.get("episodes"),
                steps=item.get("steps"),
                env=_options(item.get("env"), f"{at}.env"),
            )
        )

    def conditions(key: str) -> tuple[Condition, ...] | None:
        if key not in data:
            return None
        items = data[key]
        if not isinstance(items, Sequence) or isinstance(items, (str, bytes)):
            raise ValueError(f"{where}: {key} must be a list of tables")
        built = []
        for index, item in enumerate(items):
            at = f"{where} {key}[{index}]"
            _check_keys(item, _CONDITION_KEYS, at, required=("name",))
            built.append(Condition(name=item["name"], env=_options(item.get("env"), f"{at}.env")))
        return tuple(built)

    kwargs: dict[str, Any] = {
        "name": name,
        "algorithms": tuple(algorithms),
        "seeds": tuple(data["seeds"]) if isinstance(data["seeds"], (list, tuple)) else data["seeds"],
        "env": _options(data.get("env"), f"{where}.env"),
    }
    for key in ("train", "scenarios"):
        built = conditions(key)
        if built is not None:
            kwargs[key] = built
    for key in ("description", "eval_episodes", "eval_seed_base", "bootstrap_reps", "bootstrap_seed", "confidence"):
        if key in data:
            kwargs[key] = data[key]
    for key in ("snapshot_steps", "reuse_training_from"):
        if key in data:
            value = data[key]
            kwargs[key] = tuple(value) if isinstance(value, (list, tuple)) else value
    if not isinstance(kwargs["seeds"], tuple):
        raise ValueError(f"{where}: seeds must be a list of integers, got {kwargs['seeds']!r}")
    return Suite(**kwargs)


def parse_value(text: str) -> Any:
    """A command-line value read as TOML (``3``, ``0.5``, ``true``, ``[1, 2]``, ``"x"``), else the bare string."""
    try:
        return tomllib.loads(f"value = {text}")["value"]
    except tomllib.TOMLDecodeError:
        return text


def parse_assignment(text: str) -> tuple[str, Any]:
    """``"KEY=VALUE"`` -> (KEY, parsed VALUE); ValueError naming the expected form otherwise."""
    key, sep, value = text.partition("=")
    if not sep or not key.strip():
        raise ValueError(f"{text!r} is invalid: expected KEY=VALUE")
    return key.strip(), parse_value(value.strip())


def apply_overrides(data: Mapping[str, Any], assignments: Sequence[tuple[str, Any]]) -> dict[str, Any]:
    """A deep copy of the suite mapping with dotted-path assignments applied (see the module docstring)."""
    result = copy.deepcopy(dict(data))
    for path, value in assignments:
        parts = path.split(".")
        node: Any = result
        for depth, part in enumerate(parts[:-1]):
            if isinstance(node, list):
                matches = [
                    item for item in node if isinstance(item, dict) and part in (item.get("label"), item.get("name"))
                ]
                if not matches:
                    names = [item.get("label", item.get("name")) for item in node if isinstance(item, dict)]
                    raise ValueError(
                        f"--set {path}: no entry {part!r} in {'.'.join(parts[:depth])}; entries are {names}"
                    )
                node = matches[0]
            elif isinstance(node, dict):
                node = node.setdefault(part, {})
                if not isinstance(node, (dict, list)):
                    raise ValueError(f"--set {path}: {'.'.join(parts[: depth + 1])} is a value, not a table")
            else:  # pragma: no cover - guarded above
                raise ValueError(f"--set {path}: cannot descend into {type(node).__name__}")
        if not isinstance(node, dict):
            raise ValueError(f"--set {path}: {'.'.join(parts[:-1])} is a list; name one of its entries")
        node[parts[-1]] = value
    return result


def read_suite_file(path: str | Path) -> dict[str, Any]:
    """The mapping in a ``.toml`` (stdlib tomllib) or ``.yaml``/``.yml`` file (needs pyyaml)."""
    path = Path(path)
    if path.suffix == ".toml":
        with open(path, "rb") as handle:
            try:
                return tomllib.load(handle)
            except tomllib.TOMLDecodeError as error:
                raise ValueError(f"{path} is not valid TOML: {error}") from None
    if path.suffix in (".yaml", ".yml"):
        try:
            import yaml
        except ImportError as error:
            raise ImportError(
                f"reading {path} needs pyyaml: pip install pyyaml (or write the suite as TOML)"
            ) from error
        with open(path, encoding="utf-8") as handle:
            try:
                data = yaml.safe_load(handle)
            except yaml.YAMLError as error:
                where = getattr(error, "problem_mark", None)
                at = f" at line {where.line + 1}, column {where.column + 1}" if where is not None else ""
                problem = getattr(error, "problem", None) or str(error).splitlines()[0]
                raise ValueError(f"{path} is not valid YAML{at}: {problem}") from None
        if not isinstance(data, dict):
            raise ValueError(f"{path} must hold a mapping at the top level, got {type(data).__name__}")
        return data
    raise ValueError(f"suite file {path} has an unknown extension: expected .toml, .yaml or .yml")


def suite_mapping(name_or_path: str) -> tuple[dict[str, Any], str]:
    """The raw mapping of a built-in suite name or a suite file, and where it came from."""
    if name_or_path in BUILTIN_SUITES:
        return copy.deepcopy(BUILTIN_SUITES[name_or_path]), f"built-in suite {name_or_path!r}"
    path = Path(name_or_path)
    if path.suffix in (".toml", ".yaml", ".yml") or path.exists():
        if not path.is_file():
            raise FileNotFoundError(f"suite file {path} does not exist")
        return read_suite_file(path), str(path)
    raise ValueError(f"unknown suite {name_or_path!r}: expected one of {sorted(BUILTIN_SUITES)} or a .toml/.yaml file")


def load_suite(name_or_path: str, overrides: Sequence[tuple[str, Any]] = ()) -> Suite:
    """A built-in suite or a suite file, with ``--set`` style overrides applied, validated."""
    data, source = suite_mapping(name_or_path)
    return suite_from_mapping(apply_overrides(data, overrides), source)


# ----------------------------------------------------------------------------- built-ins
# Every algorithm of a suite is trained and evaluated in its own reward preset: the centralised
# learners in the paper's (DDPG "ddpg", TRPO "trpo"); the decentralised learners in the preset of
# their centralised counterpart of the same family (off-policy td3_shared with DDPG, on-policy
# ppo_shared with TRPO), on the same env-step budget; the static search once in each preset's box.
# The references act per robot ("decentralised" setting: one action for all robots), so they apply
# at any N; random actions are drawn per swarm, as a centralised agent would.
def _paper_algorithms(search_episodes: int) -> list[dict[str, Any]]:
    return [
        {"label": "ddpg", "spec": "ddpg", "episodes": 100, "env": {"preset": "ddpg"}},
        {"label": "trpo", "spec": "trpo", "episodes": 270, "env": {"preset": "trpo"}},
        {"label": "td3_shared", "spec": "td3_shared", "episodes": 100, "env": {"preset": "ddpg"}},
        {"label": "ppo_shared", "spec": "ppo_shared", "episodes": 270, "env": {"preset": "trpo"}},
        {"label": "fixed_gains", "spec": "fixed_gains", "steps": 0, "hyperparameters": {"setting": "decentralised"}},
        {
            "label": "static_search_ddpg",
            "spec": "static_search",
            "episodes": search_episodes,
            "hyperparameters": {"setting": "decentralised"},
            "env": {"preset": "ddpg"},
        },
        {
            "label": "static_search_trpo",
            "spec": "static_search",
            "episodes": search_episodes,
            "hyperparameters": {"setting": "decentralised"},
            "env": {"preset": "trpo"},
        },
        {"label": "random", "spec": "random", "steps": 0, "env": {"preset": "ddpg"}},
    ]


BUILTIN_SUITES: dict[str, dict[str, Any]] = {}
"""Built-in suites by name, as the plain mappings a suite file would hold."""

BUILTIN_SUITES["quick"] = {
    "name": "quick",
    "description": (
        "Smoke benchmark, a few minutes on 2 cores: every kind of algorithm once (the centralised DDPG and "
        "TRPO, the decentralised shared-parameter TD3 and PPO, the hand-tuned gains, the static-gain "
        "search, random and constant actions) on tiny budgets (8 training episodes of 100 steps), "
        "N = 16, 2 seeds, 3 evaluation episodes; evaluated at the training N, under sensing and heading "
        "noise, and at N = 36, where the centralised policies do not apply. Its numbers show that the "
        "harness works, not how well anything learns."
    ),
    "seeds": [0, 1],
    "env": {"n_robots": 16, "max_cycles": 100},
    "algorithms": [
        {
            "label": "ddpg",
            "spec": "ddpg",
            "episodes": 8,
            "env": {"preset": "ddpg"},
            "hyperparameters": {"learning_starts": 100, "buffer_size": 10_000},
        },
        {
            "label": "trpo",
            "spec": "trpo",
            "episodes": 8,
            "env": {"preset": "trpo"},
            "hyperparameters": {"batch_size": 200, "n_envs": 2, "value_batch_size": 100},
        },
        {
            "label": "td3_shared",
            "spec": "td3_shared",
            "episodes": 8,
            "env": {"preset": "ddpg"},
            "hyperparameters": {"learning_starts": 100},
        },
        {
            "label": "ppo_shared",
            "spec": "ppo_shared",
            "episodes": 8,
            "env": {"preset": "trpo"},
            "hyperparameters": {"n_steps": 100},
        },
        {"label": "fixed_gains", "spec": "fixed_gains", "steps": 0, "hyperparameters": {"setting": "decentralised"}},
        {
            "label": "static_search",
            "spec": "static_search",
            "episodes": 40,
            "hyperparameters": {"setting": "decentralised", "grid_points": 3},
            "env": {"preset": "ddpg"},
        },
        {"label": "random", "spec": "random", "steps": 0, "env": {"preset": "ddpg"}},
        {"label": "constant", "spec": "constant", "steps": 0, "env": {"preset": "ddpg"}},
    ],
    "train": [{"name": "n16", "env": {}}],
    "scenarios": [
        {"name": "nominal", "env": {}},
        {"name": "noisy", "env": {"sensing_noise": 0.05, "heading_noise": 0.02}},
        {"name": "n36", "env": {"n_robots": 36}},
    ],
    "eval_episodes": 3,
    "snapshot_steps": [0, 50, 100],
    "bootstrap_reps": 2000,
}

BUILTIN_SUITES["paper"] = {
    "name": "paper",
    "description": (
        "The seed paper's setup: N = 100, 1000-step episodes; centralised DDPG (100 episodes, ddpg preset) "
        "and TRPO (270 episodes, trpo preset); the decentralised shared-parameter learners on the env-step "
        "budget of their centralised counterpart of the same family (td3_shared with DDPG's, ppo_shared "
        "with TRPO's); the lab's hand-tuned gains (k = 1, beta = 0.816, alpha = 0.181, at model level), the "
        "best static gains found inside each preset's box (600 search episodes), and random actions; "
        "5 seeds, 10 held-out evaluation episodes per policy."
    ),
    "seeds": [0, 1, 2, 3, 4],
    "env": {"n_robots": 100, "max_cycles": 1000},
    "algorithms": _paper_algorithms(search_episodes=600),
    "train": [{"name": "n100", "env": {}}],
    "scenarios": [{"name": "nominal", "env": {}}],
    "eval_episodes": 10,
    "snapshot_steps": [0, 500, 1000],
}

BUILTIN_SUITES["generalisation"] = {
    "name": "generalisation",
    "description": (
        "Train at N = 25 and N = 100 (the paper's budgets, as in the paper suite); evaluate at N = 25, 100 "
        "and 400, and at the training N under sensing noise (D_r = 0.05) and heading noise "
        "(D_theta = 0.02). Decentralised policies act per robot on a per-robot observation, so they apply "
        "at any N. A centralised policy sees an image of side ceil(sqrt N): it is evaluated only where "
        "that image has its training shape (its training N here), and the tables list the other cells "
        "as not applicable rather than padding or cropping the image. The N = 100 training runs are "
        "defined exactly as the paper suite's, so their trained policies are taken from results/paper "
        "where it holds them (reuse_training_from) rather than trained twice."
    ),
    "seeds": [0, 1, 2, 3, 4],
    "env": {"max_cycles": 1000},
    "algorithms": [entry for entry in _paper_algorithms(search_episodes=600) if entry["label"] != "random"],
    "train": [{"name": "n25", "env": {"n_robots": 25}}, {"name": "n100", "env": {"n_robots": 100}}],
    "scenarios": [
        {"name": "n25", "env": {"n_robots": 25}},
        {"name": "n100", "env": {"n_robots": 100}},
        {"name": "n400", "env": {"n_robots": 400}},
        {"name": "sensing_noise", "env": {"sensing_noise": 0.05}},
        {"name": "heading_noise", "env": {"heading_noise": 0.02}},
    ],
    "eval_episodes": 10,
    "snapshot_steps": [0, 500, 1000],
    "reuse_training_from": ["paper"],
}


# Task v1 (see docs/tasks.md): one preset, "v1", for every algorithm, each with its paper
# hyperparameters; the hand-tuned gains lie inside v1's box, so fixed_gains acts there without an
# override; one static search (one box). DDPG's paper gamma = 0.99 looks about 100 steps ahead,
# while ordering takes about 110-150 steps at the best static gains (results/v1_landscape): the
# gamma = 0.995 row measures what a longer horizon changes.
#: The seed-batched implementations of DDPG and shared TD3 (the same algorithms; the harness trains
#: their 5 seeds in one group). Module paths, so that they resolve before the entry points are reinstalled.
DDPG_BATCHED = "swarm_marl.algorithms.ddpg_batched:BatchedDDPG"
TD3_SHARED_BATCHED = "swarm_marl.algorithms.td3_shared_batched:BatchedSharedTD3"


def _paper_v1_algorithms(search_episodes: int) -> list[dict[str, Any]]:
    preset = {"preset": "v1"}
    return [
        {"label": "ddpg", "spec": DDPG_BATCHED, "episodes": 100, "env": preset},
        {"label": "trpo", "spec": "trpo", "episodes": 270, "env": preset},
        {"label": "td3_shared", "spec": TD3_SHARED_BATCHED, "episodes": 100, "env": preset},
        {"label": "ppo_shared", "spec": "ppo_shared", "episodes": 270, "env": preset},
        {
            "label": "fixed_gains",
            "spec": "fixed_gains",
            "steps": 0,
            "hyperparameters": {"setting": "decentralised", "model_level": False},
            "env": preset,
        },
        {
            "label": "static_search",
            "spec": "static_search",
            "episodes": search_episodes,
            "hyperparameters": {"setting": "decentralised"},
            "env": preset,
        },
        {"label": "random", "spec": "random", "steps": 0, "env": preset},
    ]


#: paper_v1 only: DDPG with a longer horizon (gamma 0.995 instead of the paper's 0.99).
_DDPG_GAMMA_0995 = {
    "label": "ddpg_gamma0995", "spec": DDPG_BATCHED, "episodes": 100, "hyperparameters": {"gamma": 0.995},
    "env": {"preset": "v1"},
}

BUILTIN_SUITES["paper_v1"] = {
    "name": "paper_v1",
    "description": (
        "The paper suite on task v1 (reward -10 F_unit + 3 psi, gains a * (1, 100, 2)): N = 100, 1000-step "
        "episodes; centralised DDPG (100 episodes) and TRPO (270), the decentralised shared-parameter TD3 and "
        "PPO on those budgets, every one with its paper hyperparameters in the v1 preset (DDPG and TD3 as the "
        "seed-batched ddpg_batched and td3_shared_batched, 5 seeds trained together); the hand-tuned gains "
        "(inside v1's box, no override), the best static gains in the box (600 search episodes), random "
        "actions; plus DDPG with gamma 0.995 (ordering takes longer than gamma 0.99's ~100-step horizon); 5 seeds, "
        "10 held-out evaluation episodes per policy."
    ),
    "seeds": [0, 1, 2, 3, 4],
    "env": {"n_robots": 100, "max_cycles": 1000, "task": "v1"},
    "algorithms": [*_paper_v1_algorithms(search_episodes=600), _DDPG_GAMMA_0995],
    "train": [{"name": "n100", "env": {}}],
    "scenarios": [{"name": "nominal", "env": {}}],
    "eval_episodes": 10,
    "snapshot_steps": [0, 500, 1000],
}

BUILTIN_SUITES["generalisation_v1"] = {
    "name": "generalisation_v1",
    "description": (
        "The generalisation suite on task v1: train at N = 25 and N = 100 (paper_v1's algorithms and budgets, "
        "without the random and gamma 0.995 rows); evaluate at N = 25, 100 and 400 and at the training N under "
        "sensing noise (D_r = 0.05) and heading noise (D_theta = 0.02); centralised policies only where the "
        "image has its training shape. The N = 100 training runs are paper_v1's, reused from results/paper_v1."
    ),
    "seeds": [0, 1, 2, 3, 4],
    "env": {"max_cycles": 1000, "task": "v1"},
    "algorithms": [entry for entry in _paper_v1_algorithms(search_episodes=600) if entry["label"] != "random"],
    "train": [{"name": "n25", "env": {"n_robots": 25}}, {"name": "n100", "env": {"n_robots": 100}}],
    "scenarios": [
        {"name": "n25", "env": {"n_robots": 25}},
        {"name": "n100", "env": {"n_robots": 100}},
        {"name": "n400", "env": {"n_robots": 400}},
        {"name": "sensing_noise", "env": {"sensing_noise": 0.05}},
        {"name": "heading_noise", "env": {"heading_noise": 0.02}},
    ],
    "eval_episodes": 10,
    "snapshot_steps": [0, 500, 1000],
    "reuse_training_from": ["paper_v1"],
}


#: failures_v1: the robot-failure scenarios, robots failing at step 300 of 1000.
FAILURE_FRACTIONS = (0.1, 0.3, 0.5)
FAILURE_STEP = 300

BUILTIN_SUITES["failures_v1"] = {
    "name": "failures_v1",
    "description": (
        "Robot failures on task v1, evaluation only: paper_v1's trained policies (their training reused from "
        "results/paper_v1: the same algorithms, budgets, training env and seeds) and the static references, "
        "evaluated with 10%, 30% and 50% of the robots failing at step 300 of 1000, each as vanishing robots "
        "(bonds cut, gone) and as frozen ones (bonded, inert), plus the nominal swarm; 5 seeds, 10 held-out "
        "episodes, every method meeting the same failures (the schedule drawn once per scenario and episode). "
        "Decentralised policies act on their surviving robots; centralised ones see the failed robots' image "
        "cells as 0 and the z-scores over the active robots."
    ),
    "seeds": [0, 1, 2, 3, 4],
    "env": {"n_robots": 100, "max_cycles": 1000, "task": "v1"},
    "algorithms": _paper_v1_algorithms(search_episodes=600),
    "train": [{"name": "n100", "env": {}}],
    "scenarios": [
        {"name": "nominal", "env": {}},
        *(
            {"name": f"{mode}_{round(100 * fraction)}",
             "env": {"failure_fraction": fraction, "failure_step": FAILURE_STEP, "failure_mode": mode}}
            for mode in ("vanish", "freeze")
            for fraction in FAILURE_FRACTIONS
        ),
    ],
    "eval_episodes": 10,
    "snapshot_steps": [0, FAILURE_STEP, 500, 1000],
    "reuse_training_from": ["paper_v1"],
}


def builtin_suite(name: str) -> Suite:
    """A built-in suite, validated."""
    if name not in BUILTIN_SUITES:
        raise ValueError(f"unknown built-in suite {name!r}: expected one of {sorted(BUILTIN_SUITES)}")
    return suite_from_mapping(BUILTIN_SUITES[name], f"built-in suite {name!r}")


__all__ = [
    "AlgorithmEntry",
    "BUILTIN_SUITES",
    "Condition",
    "Frozen",
    "FrozenMap",
    "Suite",
    "apply_overrides",
    "builtin_suite",
    "check_folder_name",
    "freeze",
    "load_suite",
    "parse_assignment",
    "parse_value",
    "read_suite_file",
    "suite_from_mapping",
    "suite_mapping",
    "thaw",
]

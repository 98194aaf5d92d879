"""Benchmark suites: which algorithms, trained where, for how long, from which seeds, evaluated where.

A suite is a frozen :class:`Suite`, built from a plain mapping (a TOML or YAML file; the built-ins,
:data:`BUILTIN_SUITES`, are the TOML files of ``swarm_marl/benchmark/builtin_suites/``, read by the
same :func:`read_suite_file`) by :func:`suite_from_mapping`, which rejects unknown keys at
every level and checks every env option against :class:`swarm_marl.config.AESFlockConfig`. Its
option tables (env options, hyperparameters) are :class:`FrozenMap` s, read directly where they are
used (``get_algorithm(entry.spec, **entry.hyperparameters)``) and written to JSON as ``dict(map)``;
:func:`swarm_marl.benchmark.plan.plan_runs` carries them unchanged into each run's spec. A suite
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
import tomllib
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NoReturn

from swarm_marl.benchmark.protocol import EVAL_EPISODES
from swarm_marl.config import CONFIG_DEFAULTS, AESFlockConfig
from swarm_marl.seeding import EVAL_SEED_BASE, check_seeds_disjoint, evaluation_seeds


def _plain(value: Any) -> Any:
    """``value`` as plain data in its canonical form: tables become dicts with sorted keys, lists
    and tuples lists (what a TOML file writes and ``json`` reads back), recursively."""
    if isinstance(value, Mapping):
        return {str(key): _plain(value[key]) for key in sorted(value, key=str)}
    if isinstance(value, (list, tuple)):
        return [_plain(item) for item in value]
    return value


def _hashable(value: Any) -> Any:
    if isinstance(value, dict):
        return ("__table__", tuple((key, _hashable(item)) for key, item in value.items()))
    if isinstance(value, list):
        return tuple(_hashable(item) for item in value)
    return value


class FrozenMap(Mapping[str, Any]):
    """A read-only mapping of options: a suite's or a run's env options or hyperparameters.

    Keys are sorted; values are the plain data a suite file holds (numbers, strings, lists,
    tables as dicts), and every read returns a copy of a list or table, so an algorithm's
    constructor or an env built with ``**options`` gets exactly what the suite said and nothing it
    does reaches the spec. Equal to a mapping with the same content, hashable, and picklable
    (run specs travel to worker processes). ``dict(options)`` is its plain-JSON form.
    """

    __slots__ = ("_data", "_hash")

    def __init__(self, mapping: Mapping[str, Any] | Iterable[tuple[str, Any]] = ()) -> None:
        self._data: dict[str, Any] = _plain(dict(mapping))
        self._hash: int | None = None

    def __getitem__(self, key: str) -> Any:
        value = self._data[key]
        return copy.deepcopy(value) if isinstance(value, (list, dict)) else value

    def __iter__(self) -> Iterator[str]:
        return iter(self._data)

    def __len__(self) -> int:
        return len(self._data)

    def __contains__(self, key: object) -> bool:
        return key in self._data

    def __eq__(self, other: object) -> bool:
        if isinstance(other, FrozenMap):
            return self._data == other._data
        if isinstance(other, Mapping):
            return self._data == _plain(dict(other))
        return NotImplemented

    def __hash__(self) -> int:
        if self._hash is None:
            self._hash = hash(_hashable(self._data))
        return self._hash

    def __or__(self, other: Mapping[str, Any]) -> FrozenMap:
        """These options updated by ``other``'s (a new map; keys sorted again)."""
        return FrozenMap({**self._data, **other})

    def __repr__(self) -> str:
        return f"FrozenMap({self._data!r})"

    def __reduce__(self) -> tuple[Any, ...]:
        return (FrozenMap, (self._data,))


#: The type of a suite's and a run's option mappings.
Frozen = FrozenMap


def frozen_fields(instance: Any, *names: str) -> None:
    """Make the fields ``names`` of the frozen dataclass ``instance`` :class:`FrozenMap` s where they
    were given as other mappings (or (key, value) pairs), so a spec built by hand holds the same
    type as one read from a file."""
    for name in names:
        value = getattr(instance, name)
        if not isinstance(value, FrozenMap):
            object.__setattr__(instance, name, FrozenMap(value))


def freeze(mapping: Mapping[str, Any] | None) -> FrozenMap:
    """``FrozenMap(mapping)`` (None gives the empty map)."""
    return FrozenMap(mapping or {})


def thaw(frozen: Mapping[str, Any] | Iterable[tuple[str, Any]]) -> dict[str, Any]:
    """A plain dict copy of a :class:`FrozenMap` (tables as dicts, lists as lists): what JSON writes.
    The harness reads its maps directly; this is for code that wants a mutable copy."""
    return dict(frozen if isinstance(frozen, FrozenMap) else FrozenMap(frozen))


_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.+-]*")


def _is_int_at_least(value: Any, low: int) -> bool:
    """An integer (not a bool) >= ``low``."""
    return not isinstance(value, bool) and isinstance(value, int) and value >= low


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


@dataclass(frozen=True)
class AlgorithmEntry:
    """One algorithm of a suite, with its hyperparameters and training budget."""

    label: str
    """Name in tables, plots and result folders; unique in the suite."""
    spec: str
    """What :func:`swarm_marl.algorithms.get_algorithm` resolves: entry-point name or "module:Name"."""
    hyperparameters: FrozenMap = field(default_factory=FrozenMap)
    """Keyword arguments of the algorithm's constructor."""
    episodes: int | None = None
    """Training budget in episodes of the training env (times its ``max_cycles`` env steps)."""
    steps: int | None = None
    """Training budget in env steps (one control step of one swarm). Exactly one of the two is set."""
    env: FrozenMap = field(default_factory=FrozenMap)
    """Env options of this algorithm's training and evaluation envs (for example its reward preset)."""

    def __post_init__(self) -> None:
        frozen_fields(self, "hyperparameters", "env")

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
    env: FrozenMap = field(default_factory=FrozenMap)

    def __post_init__(self) -> None:
        frozen_fields(self, "env")


@dataclass(frozen=True)
class Suite:
    """Algorithms x training conditions x seeds, each run evaluated on every scenario it applies to."""

    name: str
    """Results go to ``results/<name>/``."""
    algorithms: tuple[AlgorithmEntry, ...]
    seeds: tuple[int, ...]
    """Training seeds; each run's seed. Evaluation seeds are disjoint from them (checked)."""
    description: str = ""
    env: FrozenMap = field(default_factory=FrozenMap)
    """Base env options of every env of the suite."""
    train: tuple[Condition, ...] = (Condition("default"),)
    """Training conditions: env options on top of ``env``; every algorithm is trained in each."""
    scenarios: tuple[Condition, ...] = (Condition("nominal"),)
    """Evaluation scenarios: env options on top of a run's training env."""
    eval_episodes: int = EVAL_EPISODES
    """Evaluation episodes per trained policy and scenario; the same for every method."""
    eval_seed_base: int = EVAL_SEED_BASE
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
        fail = self._fail
        frozen_fields(self, "env")
        check_folder_name(self.name, "suite name")
        self._check_parts()
        self._check_algorithms()
        self._check_settings()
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

    def _fail(self, message: str) -> NoReturn:
        raise ValueError(f"suite {self.name!r}: {message}")

    def _check_parts(self) -> None:
        """Algorithms, training conditions and scenarios: at least one each, names unique folder names."""
        if not self.algorithms:
            self._fail("algorithms is empty: expected at least one [[algorithms]] table")
        for kind, names in (
            ("algorithm label", [entry.label for entry in self.algorithms]),
            ("train condition name", [condition.name for condition in self.train]),
            ("scenario name", [scenario.name for scenario in self.scenarios]),
        ):
            for name in names:
                try:
                    check_folder_name(name, kind)
                except ValueError as error:
                    self._fail(str(error))
            duplicates = sorted({name for name in names if names.count(name) > 1})
            if duplicates:
                self._fail(f"duplicate {kind}(s) {duplicates}")
        if not self.train:
            self._fail("train is empty: expected at least one training condition")
        if not self.scenarios:
            self._fail("scenarios is empty: expected at least one evaluation scenario")

    def _check_algorithms(self) -> None:
        """Each algorithm entry: exactly one budget, an integer >= 0, and a spec."""
        for entry in self.algorithms:
            if (entry.episodes is None) == (entry.steps is None):
                self._fail(
                    f"algorithm {entry.label!r}: set exactly one of episodes and steps "
                    f"(got episodes={entry.episodes}, steps={entry.steps})"
                )
            for key in ("episodes", "steps"):
                value = getattr(entry, key)
                if value is not None and not _is_int_at_least(value, 0):
                    self._fail(f"algorithm {entry.label!r}: {key}={value!r} is invalid: expected an integer >= 0")
            if not isinstance(entry.spec, str) or not entry.spec:
                self._fail(
                    f"algorithm {entry.label!r}: spec={entry.spec!r} is invalid: "
                    "expected an entry-point name or 'module:Name'"
                )

    def _check_settings(self) -> None:
        """Seeds, episode counts, snapshot steps, reuse sources and the confidence level."""
        if not self.seeds or not all(_is_int_at_least(s, 0) for s in self.seeds):
            self._fail(f"seeds={list(self.seeds)!r} is invalid: expected a non-empty list of integers >= 0")
        if len(set(self.seeds)) != len(self.seeds):
            self._fail(f"seeds={list(self.seeds)!r} has duplicates")
        for key, low in (("eval_episodes", 1), ("bootstrap_reps", 1), ("eval_seed_base", 0), ("bootstrap_seed", 0)):
            value = getattr(self, key)
            if not _is_int_at_least(value, low):
                self._fail(f"{key}={value!r} is invalid: expected an integer >= {low}")
        if not isinstance(self.description, str):
            self._fail(f"description={self.description!r} is invalid: expected a string")
        steps = self.snapshot_steps
        if not isinstance(steps, tuple) or not all(_is_int_at_least(s, 0) for s in steps):
            shown = list(steps) if isinstance(steps, tuple) else steps
            self._fail(f"snapshot_steps={shown!r} is invalid: expected a list of integers >= 0")
        if not isinstance(self.reuse_training_from, tuple) or any(
            not isinstance(source, str) or not _NAME.fullmatch(source) for source in self.reuse_training_from
        ):
            self._fail(
                f"reuse_training_from={self.reuse_training_from!r} is invalid: "
                "expected a list of results folder names (letters, digits and _ . + -)"
            )
        confidence = self.confidence
        if isinstance(confidence, bool) or not isinstance(confidence, (int, float)) or not 0.0 < confidence < 1.0:
            self._fail(f"confidence={self.confidence!r} is invalid: expected a number in (0, 1)")

    # ------------------------------------------------------------------------- options
    def train_options(self, entry: AlgorithmEntry, condition: Condition) -> FrozenMap:
        """Env options of ``entry``'s training env in ``condition``: suite env, then condition, then algorithm."""
        return self.env | condition.env | entry.env

    def eval_options(self, entry: AlgorithmEntry, condition: Condition, scenario: Condition) -> FrozenMap:
        """Env options of evaluating ``entry`` trained in ``condition`` on ``scenario`` (before the
        policy's own ``env_overrides``)."""
        return self.train_options(entry, condition) | scenario.env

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
                        "hyperparameters": dict(entry.hyperparameters),
                        **({"episodes": entry.episodes} if entry.episodes is not None else {"steps": entry.steps}),
                        "env": dict(entry.env),
                    }
                    for entry in value
                ]
            elif item.name in ("train", "scenarios"):
                data[item.name] = [{"name": condition.name, "env": dict(condition.env)} for condition in value]
            elif item.name == "env":
                data["env"] = dict(value)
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


def _options(value: Any, where: str) -> FrozenMap:
    if value is None:
        return FrozenMap()
    if not isinstance(value, Mapping):
        raise ValueError(f"{where} must be a table of options, got {type(value).__name__}")
    known = set(CONFIG_DEFAULTS)
    unknown = sorted(set(value) - known)
    if unknown:
        raise ValueError(f"unknown env option(s) {unknown} in {where}; accepted options are {sorted(known)}")
    return FrozenMap(value)


def _tables(data: Mapping[str, Any], key: str, where: str) -> Iterator[tuple[str, Any]]:
    """The tables of the list ``data[key]``, each with where it is (``<where> key[i]``) for errors."""
    items = data[key]
    if not isinstance(items, Sequence) or isinstance(items, (str, bytes)):
        raise ValueError(f"{where}: {key} must be a list of tables")
    for index, item in enumerate(items):
        yield f"{where} {key}[{index}]", item


def _algorithm_entry(item: Any, at: str) -> AlgorithmEntry:
    _check_keys(item, _ALGORITHM_KEYS, at, required=("label",))
    hyperparameters = item.get("hyperparameters") or {}
    if not isinstance(hyperparameters, Mapping):
        raise ValueError(f"{at}.hyperparameters must be a table, got {type(hyperparameters).__name__}")
    return AlgorithmEntry(
        label=item["label"],
        spec=item.get("spec", item["label"]),
        hyperparameters=FrozenMap(hyperparameters),
        episodes=item.get("episodes"),
        steps=item.get("steps"),
        env=_options(item.get("env"), f"{at}.env"),
    )


def _condition(item: Any, at: str) -> Condition:
    _check_keys(item, _CONDITION_KEYS, at, required=("name",))
    return Condition(name=item["name"], env=_options(item.get("env"), f"{at}.env"))


def suite_from_mapping(data: Mapping[str, Any], source: str = "suite") -> Suite:
    """Build and validate a :class:`Suite` from a plain mapping; unknown keys raise ``ValueError``."""
    _check_keys(data, _SUITE_KEYS, source, required=("name", "algorithms", "seeds"))
    name = data["name"]
    where = f"{source} ({name!r})"
    kwargs: dict[str, Any] = {
        "name": name,
        "algorithms": tuple(_algorithm_entry(item, at) for at, item in _tables(data, "algorithms", where)),
        "seeds": tuple(data["seeds"]) if isinstance(data["seeds"], (list, tuple)) else data["seeds"],
        "env": _options(data.get("env"), f"{where}.env"),
    }
    for key in ("train", "scenarios"):
        if key in data:
            kwargs[key] = tuple(_condition(item, at) for at, item in _tables(data, key, where))
    for key in ("description", "eval_episodes", "eval_seed_base", "bootstrap_reps", "bootstrap_seed", "confidence"):
        if key in data:
            kwargs[key] = data[key]
    for key in ("snapshot_steps", "reuse_training_from"):
        if key in data:
            value = data[key]
            kwargs[key] = tuple(value) if isinstance(value, (list, tuple)) else value
    if not isinstance(kwargs["seeds"], tuple):
        raise ValueError(f"{where}: seeds must be a list of integers, got {kwargs['seeds']!r}")
    try:
        return Suite(**kwargs)
    except ValueError as error:
        # The suite's own checks name the key; the file (or built-in) it came from is named here.
        raise ValueError(f"{source}: {error}") from error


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
        return read_suite_file(builtin_suite_file(name_or_path)), f"built-in suite {name_or_path!r}"
    path = Path(name_or_path)
    if path.suffix in (".toml", ".yaml", ".yml") or path.exists():
        if not path.is_file():
            raise FileNotFoundError(f"suite file {path} does not exist")
        return read_suite_file(path), str(path)
    raise ValueError(f"unknown suite {name_or_path!r}: expected one of {sorted(BUILTIN_SUITES)} or a .toml/.yaml file")


def load_suite(name_or_path: str, overrides: Sequence[tuple[str, Any]] = (), *, trust_code: bool = False) -> Suite:
    """A built-in suite or a suite file, with ``--set`` style overrides applied, validated.

    A suite file is data that may come from anywhere, and running it imports the code its specs
    name: a spec that is neither a registered entry point nor bundled with swarm_marl
    (:func:`swarm_marl.algorithms.is_trusted_spec`, the rule saved policies follow) raises
    :class:`~swarm_marl.algorithms.UntrustedCodeError` unless ``trust_code=True``
    (``swarm-marl bench --trust-code``). Nothing is imported here either way.
    """
    data, source = suite_mapping(name_or_path)
    suite = suite_from_mapping(apply_overrides(data, overrides), source)
    if not trust_code:
        check_trusted_specs(suite, source)
    return suite


def check_trusted_specs(suite: Suite, source: str) -> None:
    """Raise :class:`~swarm_marl.algorithms.UntrustedCodeError` naming the first algorithm of
    ``suite`` (read from ``source``) whose spec may not be imported without the user's say-so."""
    from swarm_marl.algorithms.registry import UntrustedCodeError, is_trusted_spec

    for entry in suite.algorithms:
        if not is_trusted_spec(entry.spec):
            raise UntrustedCodeError(
                f"{source}: algorithm {entry.label!r} names {entry.spec!r}, which is neither a registered entry "
                "point nor bundled with swarm_marl; running the suite would import and run that code: pass "
                "--trust-code (trust_code=True) if you trust where this suite file came from"
            )


# ----------------------------------------------------------------------------- built-ins
#: The folder of the built-in suite files, shipped as package data: ``<name>.toml`` per suite.
BUILTIN_SUITE_DIR = Path(__file__).resolve().parent / "builtin_suites"


def builtin_suite_file(name: str) -> Path:
    """The file of built-in suite ``name`` (a suite file like any other: a copy gives the same suite)."""
    if name not in BUILTIN_SUITES:
        raise ValueError(f"unknown built-in suite {name!r}: expected one of {sorted(BUILTIN_SUITES)}")
    return BUILTIN_SUITE_DIR / f"{name}.toml"


#: The order ``swarm-marl bench --list`` shows them in (smallest first); other files follow by name.
_LISTED_FIRST = ("quick", "paper", "generalisation", "paper_v1", "generalisation_v1", "failures_v1")

BUILTIN_SUITES: dict[str, dict[str, Any]] = {
    file.stem: read_suite_file(file)
    for file in sorted(
        BUILTIN_SUITE_DIR.glob("*.toml"),
        key=lambda f: (_LISTED_FIRST.index(f.stem) if f.stem in _LISTED_FIRST else len(_LISTED_FIRST), f.stem),
    )
}
"""Built-in suites by name, as the plain mappings their files hold (read with :func:`read_suite_file`)."""


def builtin_suite(name: str) -> Suite:
    """A built-in suite, validated."""
    builtin_suite_file(name)  # a name, never a path
    return load_suite(name)


__all__ = [
    "BUILTIN_SUITES",
    "BUILTIN_SUITE_DIR",
    "AlgorithmEntry",
    "Condition",
    "Frozen",
    "FrozenMap",
    "Suite",
    "apply_overrides",
    "builtin_suite",
    "builtin_suite_file",
    "check_folder_name",
    "check_trusted_specs",
    "freeze",
    "frozen_fields",
    "load_suite",
    "parse_assignment",
    "parse_value",
    "read_suite_file",
    "suite_from_mapping",
    "suite_mapping",
    "thaw",
]

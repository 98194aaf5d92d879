"""Checks of what a user hands the envs (reset options, actions) and of the memory a config needs.

Every env adapter (:mod:`swarm_marl.envs.aes_flock`, :mod:`swarm_marl.envs.centralised`, the vector
envs) and the episode engine validate their input here, before any state or generator changes, so
a rejected call leaves the env exactly as it was and every env words an error the same way. The
other direction too: :func:`readonly` guards the exact state they hand out.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from typing import Any, NamedTuple

import numpy as np

from swarm_marl.config import MAX_POSITION_MAGNITUDE, AESFlockConfig, InsufficientMemoryError

#: Array kinds accepted as numbers: float, signed and unsigned int. Bool, complex, strings, bytes,
#: objects, dates and structured arrays are refused rather than cast (a cast would hide a bug:
#: True becomes 1.0, a complex number loses its imaginary part, "0.5" parses).
NUMERIC_KINDS = frozenset("fiu")

#: PettingZoo's ``api_test`` and ``parallel_api_test`` call ``reset(seed=0, options={"options": 1})``
#: to check that reset takes options; that probe key is ignored, every other unknown key raises.
PETTINGZOO_PROBE_KEY = "options"

#: Environment variable that sets the memory limit (bytes) of :func:`check_memory`.
MAX_BYTES_VARIABLE = "SWARM_MARL_MAX_BYTES"


def readonly(array: np.ndarray) -> np.ndarray:
    """A read-only view of ``array``: what the envs hand out of their exact state, so that a user's
    write raises instead of changing the simulation behind the env's back."""
    view = array.view()
    view.setflags(write=False)
    return view


def numeric_array(value: Any, owner: str) -> np.ndarray:
    """``value`` as a float64 array; ``TypeError`` naming ``owner`` for non-numeric input.

    Ragged nested sequences become object arrays and are refused the same way.
    """
    try:
        array = np.asarray(value)
    except (ValueError, TypeError):  # ragged in a way numpy refuses outright
        raise TypeError(f"{owner} must be an array of numbers; got a ragged {type(value).__name__}") from None
    if array.dtype.kind not in NUMERIC_KINDS:
        raise TypeError(f"{owner} must be an array of numbers (float or int); got dtype {array.dtype} "
                        f"({_describe(value)})")
    return array.astype(np.float64, copy=False)


def _describe(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def action_row(value: Any, owner: str) -> np.ndarray:
    """One agent's action as a (3,) float64 array: numeric, shape (3,), finite; errors name ``owner``.

    The per-agent form of what the engine checks for a whole batch (the AEC form checks each
    agent's action at that agent's own step with it, and the ParallelEnv uses it to say which
    agent's action is malformed).
    """
    row = numeric_array(value, f"action of {owner}")
    if row.shape != (3,):
        raise ValueError(f"each action must have shape (3,); action of {owner} has shape {row.shape}")
    if not np.isfinite(row).all():
        raise not_finite_error(owner, row)
    return row


def action_batch(value: Any, shape: tuple[int, ...], owner: str = "actions") -> np.ndarray:
    """A batch of actions as a float64 array of exactly ``shape``; errors name ``owner``.

    Numeric as :func:`numeric_array` checks it, and the shape itself, never reshaped into it (a flat
    (B * 3,) or a transposed (3, B) batch is refused), worded as the engine words it.
    """
    array = numeric_array(value, owner)
    if array.shape != shape:
        raise shape_error(owner, shape, array.shape)
    return array


def shape_error(owner: str, expected: tuple[int, ...], got: tuple[int, ...]) -> ValueError:
    """The error of a batch of actions of the wrong shape, worded once for the engine and every adapter."""
    return ValueError(f"{owner} must have shape {expected}, got {got}")


def not_finite_error(owner: str, row: np.ndarray) -> ValueError:
    """The error of a NaN or infinite action component (the engine raises it too)."""
    component = int(np.flatnonzero(~np.isfinite(row))[0])
    return ValueError(f"action of {owner} is not finite: {row.tolist()} (component {component})")


def reset_options(options: Any, accepted: tuple[str, ...]) -> Mapping[str, Any]:
    """``options`` of a ``reset`` call as a Mapping ({} for None); ``ValueError`` for anything else
    or for a key outside ``accepted`` (the probe key of PettingZoo's API tests aside)."""
    if options is None:
        return {}
    if not isinstance(options, Mapping):
        raise ValueError(
            f"reset options must be a dict or None, got {type(options).__name__}; accepted keys are {list(accepted)}"
        )
    unknown = [key for key in options if key not in accepted and key != PETTINGZOO_PROBE_KEY]
    if unknown:
        raise ValueError(f"unknown reset option {unknown[0]!r}; accepted keys are {list(accepted)}")
    return options


def checked_option(value: Any, name: str, shape: tuple[int, ...], batch: int, per_swarm: bool = True) -> np.ndarray | None:
    """An exact-state reset option as a (B, *shape) float64 array (None stays None).

    ``per_swarm``: also accept one value per swarm, (B, *shape) (the vector envs); a single env
    accepts only ``shape``. Values must be numeric and finite, and positions no larger in
    magnitude than ``MAX_POSITION_MAGNITUDE`` (beyond it the squared distances of the metrics lose
    all precision and, from about 1e154, overflow).
    """
    if value is None:
        return None
    array = numeric_array(value, f"options[{name!r}]")
    if array.shape == shape:
        array = np.broadcast_to(array, (batch,) + shape)
    elif not per_swarm:
        raise ValueError(f"options[{name!r}] must have shape {shape}, got {array.shape}")
    if array.shape != (batch,) + shape:
        raise ValueError(f"options[{name!r}] must have shape {shape} or {(batch,) + shape}, got {array.shape}")
    if not np.isfinite(array).all():
        raise ValueError(f"options[{name!r}] must be finite")
    if name == "positions" and np.abs(array).max() > MAX_POSITION_MAGNITUDE:
        raise ValueError(f"options['positions'] must lie within |x|, |y| <= {MAX_POSITION_MAGNITUDE:g}; "
                         f"got a coordinate of {np.abs(array).max():g}")
    return array


class FailureSchedule(NamedTuple):
    """The reset option ``failures`` of B swarms, validated: what :func:`checked_failures` returns
    and accepts again unchanged, so a schedule checked by an env is not checked twice by the engine."""

    steps: tuple[np.ndarray | None, ...]
    """One (N,) int64 array of failure steps per swarm (``np.iinfo(np.int64).max``: never), or None
    for a swarm that draws its failures as usual."""


def checked_failures(value: Any, n_robots: int, batch: int, per_swarm: bool = True) -> FailureSchedule | None:
    """The reset option ``failures`` as a :class:`FailureSchedule` (None: every swarm draws).

    A single env takes one mapping robot index -> step; a vector env (``per_swarm``) a sequence of
    B of them (an entry None draws as usual). Robots are ints in [0, N), steps ints >= 1; robots
    not named never fail (the failure step is ``np.iinfo(np.int64).max``). ``ValueError`` naming
    the robot otherwise (also for a value that is not a mapping, or a sequence of them). A
    FailureSchedule (already validated) is returned as it is, once its swarm count is checked.
    """
    if value is None:
        return None
    if isinstance(value, FailureSchedule):
        if len(value.steps) != batch or any(s is not None and s.shape != (n_robots,) for s in value.steps):
            raise ValueError(f"a failure schedule of {len(value.steps)} swarm(s) for {batch} swarm(s) of "
                             f"{n_robots} robots")
        return value
    if per_swarm:
        if isinstance(value, (Mapping, str, bytes)) or not hasattr(value, "__len__"):
            raise ValueError(
                f"options['failures'] must be a sequence of {batch} mappings robot -> step (one per swarm, "
                f"None to draw), got {type(value).__name__}")
        if len(value) != batch:
            raise ValueError(f"options['failures'] must hold one mapping per swarm ({batch}), got {len(value)}")
        return FailureSchedule(tuple(None if entry is None else _failure_steps(entry, n_robots, f"options['failures'][{b}]")
                                     for b, entry in enumerate(value)))
    return FailureSchedule((_failure_steps(value, n_robots, "options['failures']"),))


def _failure_steps(mapping: Any, n_robots: int, owner: str) -> np.ndarray:
    if not isinstance(mapping, Mapping):
        raise ValueError(
            f"{owner} must be a mapping robot index -> failure step, got {type(mapping).__name__}")
    steps = np.full(n_robots, np.iinfo(np.int64).max, dtype=np.int64)
    for robot, step in mapping.items():
        if isinstance(robot, (bool, np.bool_)) or not isinstance(robot, (int, np.integer)) or not 0 <= robot < n_robots:
            raise ValueError(f"{owner}: robot {robot!r} is invalid: expected an integer index in [0, {n_robots})")
        if isinstance(step, (bool, np.bool_)) or not isinstance(step, (int, np.integer)) or step < 1:
            raise ValueError(f"{owner}: robot {int(robot)} has failure step {step!r}: expected an integer >= 1")
        steps[int(robot)] = min(int(step), np.iinfo(np.int64).max)
    return steps


# -------------------------------------------------------------------------------------- memory
#: Bytes per robot and swarm, per bond slot and fixed (engine arrays, lattice, observations),
#: and per agent of the per-robot envs (names, spaces, observation and info dicts). Fitted to the
#: peak resident memory of construction, reset and two steps at N = 10^6 (square lattice, D = 8:
#: centralised 818 B, per-robot 1,850 B per robot), rounded up.
_BYTES_PER_SLOT = 64
_BYTES_PER_ROBOT = 320
_BYTES_PER_AGENT = 1100


def bond_slots(config: AESFlockConfig) -> int:
    """An upper bound on the lattice's maximum degree D, from the cut-off alone (no lattice built).

    Neighbours within the cut-off lie within m = cutoff / spacing columns and cutoff / (spacing
    sqrt(3) / 2) rows (the hex lattice's row spacing, the smaller of the two lattices').
    """
    columns = math.floor(config.cutoff / config.spacing)
    rows = math.floor(config.cutoff / (config.spacing * math.sqrt(3.0) / 2.0))
    return min(config.n_robots - 1, (2 * columns + 1) * (2 * rows + 1) - 1)


def estimated_bytes(config: AESFlockConfig, num_swarms: int, per_robot_agents: bool) -> int:
    """A generous estimate of the memory that ``num_swarms`` swarms of ``config`` need."""
    per_robot = _BYTES_PER_ROBOT + _BYTES_PER_SLOT * bond_slots(config)
    if per_robot_agents:
        per_robot += _BYTES_PER_AGENT
    return config.n_robots * num_swarms * per_robot


def memory_limit() -> tuple[int, str]:
    """(limit in bytes, where it comes from): ``SWARM_MARL_MAX_BYTES`` if set, else the available memory."""
    text = os.environ.get(MAX_BYTES_VARIABLE)
    if text:
        try:
            limit = float(text)
        except ValueError:
            limit = math.nan
        if not (math.isfinite(limit) and limit > 0):
            raise ValueError(f"{MAX_BYTES_VARIABLE}={text!r} is invalid: expected a number of bytes > 0 (e.g. 8e9)")
        return int(limit), f"{MAX_BYTES_VARIABLE}={text}"
    available = _available_memory()
    if available is None:
        return 2**63 - 1, "no limit (available memory unknown)"
    return available, "available memory"


def _available_memory() -> int | None:
    try:
        with open("/proc/meminfo") as meminfo:
            for line in meminfo:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def check_memory(config: AESFlockConfig, num_swarms: int, per_robot_agents: bool) -> None:
    """Refuse, before anything is allocated, a configuration whose estimate exceeds the limit."""
    needed = estimated_bytes(config, num_swarms, per_robot_agents)
    limit, source = memory_limit()
    if needed > limit:
        raise InsufficientMemoryError(
            f"n_robots={config.n_robots} x {num_swarms} swarm(s) needs about {needed / 1e9:.3g} GB, more than the "
            f"{source} ({limit / 1e9:.3g} GB); set {MAX_BYTES_VARIABLE} (bytes) to raise the limit"
        )

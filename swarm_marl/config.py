"""The one configuration object of the AES flocking environments.

Every keyword that the environments accept is a field of :class:`AESFlockConfig`; the envs build it
with :meth:`AESFlockConfig.from_kwargs`, so an unknown keyword or an out-of-range value fails at
construction with a ``ValueError`` that names the field and what it accepts (an unknown keyword
raises :class:`UnknownOptionError`, which is also a ``TypeError``). ``task`` selects the task
version (:mod:`swarm_marl.tasks`), which owns the presets, rewards and episode rules; the
simulation core receives only :attr:`AESFlockConfig.physics`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Literal, NoReturn

import numpy as np

from swarm_marl.core.params import PHYSICS_FIELDS, PhysicsConfig
from swarm_marl.tasks import TASKS, Preset, Task, get_task
from swarm_marl.tasks import v0 as _v0
from swarm_marl.tasks.v0 import RewardPreset  # noqa: F401 - re-exported: the v0 preset class

Lattice = Literal["square", "hex"]
Integrator = Literal["semi_implicit", "explicit"]
RewardMode = Literal["team", "local"]
FailureMode = Literal["vanish", "freeze"]
StateFormat = Literal["image", "flat", "hwc"]


#: Task v0's presets ("ddpg", "trpo"); every task's are in ``swarm_marl.tasks.TASKS[name].presets``.
PRESETS = _v0.PRESETS

#: The largest position coordinate magnitude a swarm may start from (reset options, and the nominal
#: lattice plus jitter): far beyond any real swarm, and far enough below 1e154, where squared
#: distances overflow, that the metrics stay finite and meaningful.
MAX_POSITION_MAGNITUDE = 1.0e12

#: The largest value of an integer option: the engine holds steps, step limits and robot counts as
#: int64, and int64's own maximum marks a robot that never fails (``engine.kernels.NEVER``).
MAX_INTEGER_OPTION = int(np.iinfo(np.int64).max) - 1


class UnknownOptionError(ValueError, TypeError):
    """An option that :class:`AESFlockConfig` does not have.

    A ``ValueError`` like every invalid option, and a ``TypeError`` worded as Python words an
    unexpected keyword argument, so that wrappers which probe keyword arguments and retry without
    them on ``TypeError`` (TorchRL's ``GymEnv`` with ``frameskip``) work.
    """


class InsufficientMemoryError(MemoryError, ValueError):
    """A configuration (``n_robots`` times the swarms) whose estimated memory exceeds the limit, refused
    before anything is allocated; also a ``ValueError``, as an invalid option is."""


def _is_real(value: Any) -> bool:
    """A real number: a Python or numpy integer or float of any width, never a bool."""
    return not isinstance(value, (bool, np.bool_)) and isinstance(value, (int, float, np.integer, np.floating))


def _one_of(value: Any, accepted: tuple[Any, ...]) -> bool:
    """Whether ``value`` is one of ``accepted``: an array (whose ``==`` is elementwise) or any other
    value whose comparison fails is none of them."""
    if isinstance(value, np.ndarray):
        return False
    try:
        return bool(value in accepted)
    except (TypeError, ValueError):
        return False


#: Hand-tuned gains of the lab's own AES simulator (k, beta, alpha); alpha lies outside both presets.
HAND_TUNED_GAINS: tuple[float, float, float] = (1.0, 0.816, 0.181)


@dataclass(frozen=True)
class AESFlockConfig:
    """Every option of the AES flocking task. Frozen; validated on construction.

    The fields are documented in ``docs/tasks.md``; the defaults are the paper's N = 100 setup.
    """

    task: str = "v0"
    """Task version: "v0" (the paper's reward) or "v1" (see ``swarm_marl.tasks``)."""

    n_robots: int = 100
    """Number of robots N (>= 2)."""
    lattice: Lattice = "square"
    """Initial lattice: "square" (side ceil(sqrt N), 8 bonds) or "hex" (triangular, 6 bonds)."""
    spacing: float = 5.0
    """Lattice spacing l0; the nominal (rest) length of orthogonal bonds."""
    cutoff: float = 7.1
    """Bond cut-off r_c: pairs nearer than this on the nominal lattice are bonded for the episode."""
    position_noise: float = 0.5
    """Standard deviation of the Gaussian jitter added to each initial coordinate."""
    v0: float = 0.02
    """Self-propulsion speed."""
    dt: float = 1.0
    """Length of one control step."""
    substeps: int = 1
    """Integration sub-steps per control step (h = dt / substeps)."""
    integrator: Integrator = "semi_implicit"
    """"semi_implicit" (move along the updated heading) or "explicit" (along the old heading)."""
    sensing_noise: float = 0.0
    """D_r: strength of the random unit vector added to the sensed force, scaled by 1/sqrt(h)."""
    heading_noise: float = 0.0
    """D_theta: strength of the Gaussian heading noise, scaled by sqrt(h)."""
    max_speed: float | None = None
    """Optional limit on |v| for real robots (None: unlimited, as in the model)."""
    max_turn_rate: float | None = None
    """Optional limit on the commanded |d theta / dt| (None: unlimited)."""
    max_cycles: int = 1000
    """Control steps per episode; the episode is truncated after this many."""
    preset: str | None = None
    """Action bounds and reward weights, one of the task's presets ("ddpg" or "trpo" on v0, "v1" on
    v1); None: the task's default ("ddpg" on v0, "v1" on v1). Stored resolved."""
    action_bounds_override: tuple[float, float, float] | None = None
    """Model-level runs only: gains reached by an action of 1, replacing the preset's bounds (for
    example the lab's hand-tuned alpha = 0.181 lies outside both presets). None: the preset's."""
    reward_mode: RewardMode = "team"
    """Per-robot env only: "team" (everyone gets the centralised reward) or "local"."""
    image_channels: int = 3
    """Centralised observation: 3 (x, y, theta; the paper) or 4 (x, y, cos theta, sin theta)."""
    state_format: StateFormat = "image"
    """Per-robot env only: layout of ``state()`` and ``state_space``. "image" (C, side, side), the
    paper's; "hwc" (side, side, C), for CNNs that read channels last; "flat" (C * side * side,), for
    MLP critics. The values are the same image's in every layout."""
    divergence_factor: float = 1000.0
    """The episode ends as diverged when the radius of gyration exceeds this times the lattice's."""
    failure_fraction: float = 0.0
    """Robot failures: round(fraction x N) robots, drawn at each reset from the env's generator, fail
    at ``failure_step`` (in [0, 1); 0: none). A reset option ``failures`` replaces the draw."""
    failure_step: int = 300
    """The step (>= 1) at which the drawn robots fail (after ``max_cycles``: never)."""
    failure_mode: FailureMode = "vanish"
    """"vanish" (the robot leaves the physics, its bonds cut) or "freeze" (stays bonded, never moves)."""

    def __post_init__(self) -> None:
        def fail(name: str, accepted: str) -> NoReturn:
            raise ValueError(f"{name}={getattr(self, name)!r} is invalid: expected {accepted}")

        def finite_positive(name: str) -> None:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
                fail(name, "a finite number > 0")

        def finite_non_negative(name: str) -> None:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
                fail(name, "a finite number >= 0")

        def integer_at_least(name: str, low: int) -> None:
            value = getattr(self, name)
            if (isinstance(value, bool) or not isinstance(value, (int, np.integer))
                    or not low <= value <= MAX_INTEGER_OPTION):
                fail(name, f"an integer in [{low}, {MAX_INTEGER_OPTION}] (the engine counts in int64)")

        # numpy scalars of any width are the numbers they hold (np.float32(0.3) as np.float64(0.3) is),
        # stored as Python's, so that equal configs compare, hash and write to JSON alike.
        for item in dataclasses.fields(self):
            value = getattr(self, item.name)
            if isinstance(value, np.integer):
                object.__setattr__(self, item.name, int(value))
            elif isinstance(value, np.floating):
                object.__setattr__(self, item.name, float(value))

        integer_at_least("n_robots", 2)
        integer_at_least("substeps", 1)
        integer_at_least("max_cycles", 1)
        integer_at_least("failure_step", 1)
        fraction = self.failure_fraction
        if (isinstance(fraction, bool) or not isinstance(fraction, (int, float)) or not math.isfinite(fraction)
                or not 0.0 <= fraction < 1.0):
            fail("failure_fraction", "a number in [0, 1)")
        for name in ("spacing", "cutoff", "v0", "dt", "divergence_factor"):
            finite_positive(name)
        for name in ("position_noise", "sensing_noise", "heading_noise"):
            finite_non_negative(name)
        for name in ("max_speed", "max_turn_rate"):
            if getattr(self, name) is not None:
                finite_positive(name)
        if not isinstance(self.task, str) or not _one_of(self.task, tuple(TASKS)):
            fail("task", f"one of {tuple(TASKS)}")
        task = get_task(self.task)
        if self.preset is None:
            object.__setattr__(self, "preset", task.default_preset)
        if not isinstance(self.preset, str):
            fail("preset", f"one of {tuple(task.presets)}")
        task.preset(self.preset)  # ValueError naming the task's presets (and the preset's own task)
        choices = {
            "lattice": ("square", "hex"),
            "integrator": ("semi_implicit", "explicit"),
            "reward_mode": ("team", "local"),
            "image_channels": (3, 4),
            "failure_mode": ("vanish", "freeze"),
            "state_format": ("image", "flat", "hwc"),
        }
        for name, accepted in choices.items():
            if not _one_of(getattr(self, name), accepted):
                fail(name, f"one of {accepted}")
        if self.action_bounds_override is not None:
            bounds = self.action_bounds_override
            if (not isinstance(bounds, (tuple, list, np.ndarray)) or len(bounds) != 3
                    or not all(_is_real(b) and math.isfinite(b) and b >= 0 for b in bounds)):
                fail("action_bounds_override", "None or three finite numbers >= 0 (k, beta, alpha)")
            object.__setattr__(self, "action_bounds_override", tuple(float(b) for b in bounds))
        if self.cutoff <= self.spacing:
            fail("cutoff", f"a value > spacing={self.spacing} so that every robot has a bond")
        if self.spacing * self.side > MAX_POSITION_MAGNITUDE:
            fail("spacing", f"a value with spacing * side ({self.side}) <= {MAX_POSITION_MAGNITUDE:g}, the largest "
                 "position magnitude")
        if self.position_noise > MAX_POSITION_MAGNITUDE:
            fail("position_noise", f"a value <= {MAX_POSITION_MAGNITUDE:g}, the largest position magnitude")

    @classmethod
    def from_kwargs(cls, **kwargs: Any) -> AESFlockConfig:
        """Build a config from keyword options; unknown names raise :class:`UnknownOptionError`.

        Its message names the first unknown keyword in Python's words ("unexpected keyword
        argument 'name'"), then every unknown one and the accepted options.
        """
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = [name for name in kwargs if name not in known]
        if unknown:
            raise UnknownOptionError(
                f"{cls.__name__} got an unexpected keyword argument {unknown[0]!r}: unknown option(s) "
                f"{sorted(unknown)}; accepted options are {sorted(known)}"
            )
        return cls(**kwargs)

    def replace(self, **changes: Any) -> AESFlockConfig:
        """A copy with some fields changed (validated like a new config).

        Changing ``task`` without giving ``preset`` selects the new task's default preset.
        """
        fields = dataclasses.asdict(self)
        if "task" in changes and changes["task"] != self.task and "preset" not in changes:
            fields["preset"] = None
        return type(self).from_kwargs(**{**fields, **changes})

    def check_centralised(self) -> None:
        """Raise ``ValueError`` for the per-robot-only options that a centralised env cannot honour."""
        if self.reward_mode != "team":
            raise ValueError("reward_mode='local' is invalid for the centralised env: expected 'team'")
        if self.state_format != "image":
            raise ValueError(f"state_format={self.state_format!r} is invalid for the centralised env (its observation "
                             "is the image itself): expected 'image'")

    @property
    def task_spec(self) -> Task:
        """The task version object (:mod:`swarm_marl.tasks`)."""
        return get_task(self.task)

    @property
    def reward_preset(self) -> Preset:
        """The preset in use (its action bounds and reward weights)."""
        assert self.preset is not None  # resolved by __post_init__
        return get_task(self.task).preset(self.preset)

    @property
    def physics(self) -> PhysicsConfig:
        """The physics fields only: what the simulation core receives."""
        return PhysicsConfig(**{name: getattr(self, name) for name in PHYSICS_FIELDS})

    @property
    def action_bounds(self) -> np.ndarray:
        """Gains reached by a normalised action of 1, as a float64 array (k, beta, alpha)."""
        bounds = self.action_bounds_override or self.reward_preset.action_bounds
        return np.asarray(bounds, dtype=np.float64)

    @property
    def substep_length(self) -> float:
        """h = dt / substeps."""
        return self.dt / self.substeps

    @property
    def n_failing(self) -> int:
        """Robots drawn to fail at each reset: round(failure_fraction x N) (Python's round)."""
        return round(self.failure_fraction * self.n_robots)

    @property
    def side(self) -> int:
        """Side of the (square) grid that the robots and the centralised image use: ceil(sqrt N)."""
        return math.isqrt(self.n_robots - 1) + 1


#: The default configuration's fields (``preset`` resolved to task v0's default, "ddpg").
CONFIG_DEFAULTS: dict[str, Any] = dataclasses.asdict(AESFlockConfig())

"""Task versions: presets, rewards, episode rules and observations over one physics core.

``AESFlockConfig(task="v0")`` (the default) selects :data:`swarm_marl.tasks.v0.TASK`; every env,
vector env and the batched static-action episodes read their task from the config. See
:mod:`swarm_marl.tasks.base` for what a task is and how to add one, and ``docs/tasks.md`` for the
specification of each version.
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType

from swarm_marl.tasks import v0, v1
from swarm_marl.tasks.base import ENGINE_FLAG_FIELDS, ENGINE_FLOAT_FIELDS, Preset, Task

#: Every task version by name (the values of ``AESFlockConfig.task``).
TASKS: Mapping[str, Task] = MappingProxyType({task.name: task for task in (v0.TASK, v1.TASK)})


def get_task(name: str) -> Task:
    """The registered task ``name``; ``ValueError`` listing the known ones otherwise."""
    try:
        return TASKS[name]
    except (KeyError, TypeError):
        raise ValueError(f"task={name!r} is invalid: expected one of {tuple(TASKS)}") from None


__all__ = ["ENGINE_FLAG_FIELDS", "ENGINE_FLOAT_FIELDS", "TASKS", "Preset", "Task", "get_task"]

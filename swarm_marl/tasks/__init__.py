"""Task versions: presets, rewards, episode rules and observations over one physics core.

``AESFlockConfig(task="v0")`` (the default) selects the task registered as "v0"
(``swarm_marl/tasks/v0.py``); every env, vector env and the batched static-action episodes read
their task from the config. See :mod:`swarm_marl.tasks.base` for what a task is,
:mod:`swarm_marl.tasks.registry` for how tasks are found and registered (the package's own
modules ``vN.py``, the ``swarm_marl.tasks`` entry points, :func:`register_task`),
:mod:`swarm_marl.tasks.ids` for the names each is published under, and ``docs/tasks.md`` for the
specification of each version.
"""

from __future__ import annotations

from swarm_marl.tasks.base import ENGINE_FLAG_FIELDS, ENGINE_FLOAT_FIELDS, Preset, Task
from swarm_marl.tasks.ids import TaskIds
from swarm_marl.tasks.registry import (
    ENTRY_POINT_GROUP,
    TASKS,
    TaskPluginWarning,
    get_task,
    on_register,
    register_task,
)

__all__ = [
    "ENGINE_FLAG_FIELDS",
    "ENGINE_FLOAT_FIELDS",
    "ENTRY_POINT_GROUP",
    "TASKS",
    "Preset",
    "Task",
    "TaskIds",
    "TaskPluginWarning",
    "get_task",
    "on_register",
    "register_task",
]

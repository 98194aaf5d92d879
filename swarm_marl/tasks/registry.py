"""The task registry: every task by name, the one source of what swarm_marl publishes.

Tasks come from three places, in this order:

* the package's own versions: every module ``swarm_marl/tasks/vN.py`` with its instance ``TASK``
  (found by file name, so a new version is its module alone);
* the entry-point group ``swarm_marl.tasks`` of installed distributions, each entry naming a
  :class:`~swarm_marl.tasks.base.Task` instance whose ``name`` is the entry's name::

      [project.entry-points."swarm_marl.tasks"]
      example_v0 = "example_task:TASK"

* :func:`register_task` calls at run time.

The first two are loaded once, at the first look-up. Whatever reads the registry (the
``swarm_marl.<module>`` factories, the Gymnasium and PettingZoo ids, the BenchMARL task list, the
marl-eval names, the config's ``task`` check) reads :data:`TASKS` or subscribes with
:func:`on_register`, which also hears of tasks registered later. The names each task is published
under are :attr:`Task.ids <swarm_marl.tasks.base.Task.ids>` (:mod:`swarm_marl.tasks.ids`).

A task registered by a :func:`register_task` call alone exists only in the processes that make the
call: a pickled task or env (``Task.__reduce__`` looks its task up by name) or a saved policy can be
loaded only where the task is registered again; an entry point has no such limit.
"""

from __future__ import annotations

import importlib
import pkgutil
import re
import warnings
from collections.abc import Callable, Iterator, Mapping
from importlib.metadata import entry_points
from pathlib import Path

from swarm_marl.tasks.base import Task
from swarm_marl.tasks.ids import NAME_PATTERN

#: The entry-point group that third-party tasks register in.
ENTRY_POINT_GROUP = "swarm_marl.tasks"

_tasks: dict[str, Task] = {}
_listeners: list[Callable[[Task], None]] = []
_loaded = False


class TaskPluginWarning(UserWarning):
    """An entry point of the ``swarm_marl.tasks`` group that could not be loaded (its task is left out)."""


def register_task(task: Task) -> Task:
    """Add ``task`` to the registry and publish it (everything subscribed by :func:`on_register`).

    ``ValueError`` when its name is not ``vN`` / ``<family>_vN`` or is taken by another task;
    registering the same instance again does nothing. Returns ``task``.
    """
    if not isinstance(task, Task):
        raise TypeError(f"register_task expects a swarm_marl.tasks.Task instance, got {type(task).__name__}")
    name = getattr(task, "name", None)
    if not isinstance(name, str) or NAME_PATTERN.fullmatch(name) is None:
        raise ValueError(f"task name {name!r} is invalid: expected 'vN' or '<family>_vN' (snake case, e.g. "
                         f"'example_v0')")
    known = _tasks.get(name)
    if known is task:
        return task
    if known is not None:
        raise ValueError(f"task name {name!r} is taken by {known!r} (of {type(known).__module__})")
    ids = task.ids
    clash = next((other for other in _tasks.values() if other.ids.module == ids.module), None)
    if clash is not None:
        raise ValueError(f"task {name!r} would be published as {ids.module!r}, as task {clash.name!r} is")
    _tasks[name] = task
    for listener in tuple(_listeners):
        listener(task)
    return task


def on_register(listener: Callable[[Task], None]) -> None:
    """Call ``listener(task)`` for every registered task now and for each one registered later."""
    _load()
    _listeners.append(listener)
    for task in tuple(_tasks.values()):
        listener(task)


def get_task(name: str) -> Task:
    """The registered task ``name``; ``ValueError`` listing the known ones otherwise."""
    _load()
    try:
        return _tasks[name]
    except (KeyError, TypeError):
        raise ValueError(f"task={name!r} is invalid: expected one of {tuple(_tasks)}") from None


class _TaskView(Mapping[str, Task]):
    """Read-only, live view of the registry (loads the package's and the entry points' tasks first)."""

    def __getitem__(self, name: str) -> Task:
        _load()
        return _tasks[name]

    def __iter__(self) -> Iterator[str]:
        _load()
        return iter(tuple(_tasks))

    def __len__(self) -> int:
        _load()
        return len(_tasks)

    def __repr__(self) -> str:
        return f"TASKS({', '.join(self)})"


#: Every registered task by name (the values of ``AESFlockConfig.task``), read-only.
TASKS: Mapping[str, Task] = _TaskView()


def package_task_modules() -> list[str]:
    """Names of the package's own task modules, ``swarm_marl.tasks.vN``, by version."""
    versions = [int(found.name[1:]) for found in pkgutil.iter_modules([str(Path(__file__).parent)])
                if re.fullmatch(r"v\d+", found.name)]
    return [f"{__package__}.v{version}" for version in sorted(versions)]


def _load() -> None:
    """Register the package's tasks, then the entry points' (once; a task module's own imports may
    look tasks up while this runs, and see those registered so far)."""
    global _loaded
    if _loaded:
        return
    _loaded = True
    for module in package_task_modules():
        register_task(importlib.import_module(module).TASK)
    for point in sorted(entry_points(group=ENTRY_POINT_GROUP), key=lambda point: point.name):
        try:
            task = point.load()
            if getattr(task, "name", None) != point.name:
                raise ValueError(f"it names {task!r}, whose name is not {point.name!r}")
            register_task(task)
        except Exception as error:  # noqa: BLE001 - a broken plug-in must not break every import of swarm_marl
            warnings.warn(f"task entry point {point.name!r} = {point.value!r} ({ENTRY_POINT_GROUP!r}) is left out: "
                          f"{type(error).__name__}: {error}", TaskPluginWarning, stacklevel=2)

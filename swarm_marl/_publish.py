"""What every registered task is published as, made from the task registry (:mod:`swarm_marl.tasks.registry`).

For a task with ids :class:`~swarm_marl.tasks.ids.TaskIds` ``ids`` (e.g. task "v1"):

* the module ``swarm_marl.<ids.module>`` (``swarm_marl.aes_flock_v1``, also an attribute of
  :mod:`swarm_marl`): PettingZoo-style factories ``parallel_env``, ``env`` and ``raw_env`` of the
  per-robot env on that task, and ``centralised_env`` and ``vector_env``, the Gymnasium id's entry
  points;
* the Gymnasium id ``ids.gymnasium`` (``swarm_marl/AESFlock-v1``): the centralised env, with the
  batched :class:`swarm_marl.vector.AESFlockVectorEnv` as its vector entry point
  (``gym.make_vec(id, n, vectorization_mode="vector_entry_point")``);
* the PettingZoo id ``ids.pettingzoo`` (``swarm_marl/AESFlockRobots-v1``) in PettingZoo's parallel
  and AEC registries, where the installed PettingZoo has them (>= 1.27).

Each factory fixes its task: ``task=`` naming another raises ``ValueError``. Gymnasium's "is out of
date" warning (given for an id when a higher version of its name is registered) is silenced for
every published id, since every registered task is maintained.
"""

from __future__ import annotations

import importlib.machinery
import re
import sys
import types
import warnings
from typing import Any

import gymnasium
import pettingzoo
from pettingzoo import AECEnv
from pettingzoo.utils.wrappers import OrderEnforcingWrapper

from swarm_marl.envs import aes_flock
from swarm_marl.envs.aes_flock import AESFlockAECEnv, AESFlockEnv
from swarm_marl.envs.centralised import AESFlockCentralisedEnv
from swarm_marl.tasks import Task, on_register
from swarm_marl.vector import AESFlockVectorEnv


def with_task(task: str, options: dict[str, Any], what: str) -> dict[str, Any]:
    """``options`` with ``task`` set; ``ValueError`` when they ask for another task."""
    if options.get("task", task) != task:
        raise ValueError(f"task={options['task']!r} is invalid for {what}: expected {task!r} (each id and module "
                         f"names one task; the others have their own)")
    return {**options, "task": task}


def task_module(task: Task) -> types.ModuleType:
    """The module ``swarm_marl.<task.ids.module>`` of PettingZoo-style factories on ``task``."""
    name, module_name = task.name, task.ids.module
    module = types.ModuleType(f"swarm_marl.{module_name}", aes_flock.__doc__)
    # made, not loaded from a file: a spec without a loader keeps importlib.util.find_spec answering
    module.__spec__, module.__package__ = importlib.machinery.ModuleSpec(module.__name__, None), "swarm_marl"

    def parallel_env(render_mode: str | None = None, **options: Any) -> AESFlockEnv:
        return AESFlockEnv(render_mode=render_mode, **with_task(name, options, module_name))

    def raw_env(render_mode: str | None = None, **options: Any) -> AECEnv:
        return OrderEnforcingWrapper(AESFlockAECEnv(parallel_env(render_mode=render_mode, **options)))

    def env(render_mode: str | None = None, **options: Any) -> AECEnv:
        return raw_env(render_mode=render_mode, **options)

    def centralised_env(render_mode: str | None = None, **options: Any) -> AESFlockCentralisedEnv:
        return AESFlockCentralisedEnv(render_mode=render_mode, **with_task(name, options, task.ids.gymnasium))

    def vector_env(num_envs: int, **options: Any) -> AESFlockVectorEnv:
        return AESFlockVectorEnv(num_envs, **with_task(name, options, task.ids.gymnasium))

    parallel_env.__doc__ = (f"The per-robot ParallelEnv on task {name}; ``options`` are fields of "
                            ":class:`swarm_marl.config.AESFlockConfig`.")
    raw_env.__doc__ = ("The AEC form: :class:`AESFlockAECEnv` (``parallel_to_aec``'s wrapper, checking each action "
                       "at its agent's step) inside PettingZoo's ``OrderEnforcingWrapper``, as ``parallel_to_aec`` "
                       "builds it.")
    env.__doc__ = "The AEC form, as PettingZoo's ``env()`` factories give it."
    centralised_env.__doc__ = f"The centralised Gymnasium env on task {name} (the entry point of ``{task.ids.gymnasium}``)."
    vector_env.__doc__ = (f"``num_envs`` centralised envs on task {name} stepped together (the vector entry point of "
                          f"``{task.ids.gymnasium}``).")
    for factory in (parallel_env, raw_env, env, centralised_env, vector_env):
        # pickle finds a function by module and qualified name: these are module-level here
        factory.__module__, factory.__qualname__ = module.__name__, factory.__name__
    module.__dict__.update(TASK=task, AESFlockAECEnv=AESFlockAECEnv, AESFlockEnv=AESFlockEnv, env=env,
                           parallel_env=parallel_env, raw_env=raw_env, centralised_env=centralised_env,
                           vector_env=vector_env,
                           __all__=["AESFlockAECEnv", "AESFlockEnv", "TASK", "centralised_env", "env", "parallel_env",
                                    "raw_env", "vector_env"])
    return module


def publish(task: Task) -> None:
    """Publish ``task``: its module, its Gymnasium id and its PettingZoo ids (see the module docstring)."""
    ids = task.ids
    module = task_module(task)
    sys.modules[module.__name__] = module
    setattr(sys.modules["swarm_marl"], ids.module, module)
    if ids.gymnasium not in gymnasium.registry:
        # Episode length is the env's own ``max_cycles`` option, so no TimeLimit wrapper is added.
        gymnasium.register(id=ids.gymnasium, entry_point=f"{module.__name__}:centralised_env",
                           vector_entry_point=f"{module.__name__}:vector_env")
    warnings.filterwarnings("ignore", message=rf".*The environment {re.escape(ids.gymnasium)} is out of date",
                            category=DeprecationWarning)
    if hasattr(pettingzoo, "register") and hasattr(pettingzoo, "parallel_registry"):
        for kind, factory in (("parallel", "parallel_env"), ("aec", "env")):
            if ids.pettingzoo not in getattr(pettingzoo, f"{kind}_registry"):
                pettingzoo.register(kind, ids.pettingzoo, entry_point=f"{module.__name__}:{factory}")


def publish_all() -> None:
    """Publish every registered task, and each one registered from now on."""
    on_register(publish)

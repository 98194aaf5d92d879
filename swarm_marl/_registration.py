"""The entry points behind the registered ids: each fixes its task, so no id names two different envs.

Gymnasium (single-agent envs only): ``swarm_marl/AESFlock-v0`` and ``swarm_marl/AESFlock-v1`` are
the centralised env on task v0 / v1, and their vector entry point is the batched
:class:`swarm_marl.vector.AESFlockVectorEnv` (``gym.make_vec(id, n)``). PettingZoo:
``swarm_marl/AESFlockRobots-v0`` / ``-v1`` are the per-robot env; ``swarm_marl/AESFlock-v0`` is
kept there too as the per-robot v0 env (its name before the robot ids existed).
"""

from __future__ import annotations

from typing import Any

from swarm_marl.envs.centralised import AESFlockCentralisedEnv


def with_task(task: str, options: dict[str, Any], what: str) -> dict[str, Any]:
    """``options`` with ``task`` set; ``ValueError`` when they ask for another task."""
    if options.get("task", task) != task:
        raise ValueError(f"task={options['task']!r} is invalid for {what}: expected {task!r} (each id and module "
                         f"names one task; the others have their own)")
    return {**options, "task": task}


def centralised_v0(render_mode: str | None = None, **options: Any) -> AESFlockCentralisedEnv:
    return AESFlockCentralisedEnv(render_mode=render_mode, **with_task("v0", options, "swarm_marl/AESFlock-v0"))


def centralised_v1(render_mode: str | None = None, **options: Any) -> AESFlockCentralisedEnv:
    return AESFlockCentralisedEnv(render_mode=render_mode, **with_task("v1", options, "swarm_marl/AESFlock-v1"))


def vector_v0(num_envs: int, **options: Any) -> Any:
    from swarm_marl.vector import AESFlockVectorEnv

    return AESFlockVectorEnv(num_envs, **with_task("v0", options, "swarm_marl/AESFlock-v0"))


def vector_v1(num_envs: int, **options: Any) -> Any:
    from swarm_marl.vector import AESFlockVectorEnv

    return AESFlockVectorEnv(num_envs, **with_task("v1", options, "swarm_marl/AESFlock-v1"))

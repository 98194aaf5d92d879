"""swarm_marl: robot-swarm flocking (the Active Elastic Sheet model) as a MARL benchmark.

Importing it publishes every registered task (:mod:`swarm_marl.tasks.registry`): the modules
``swarm_marl.aes_flock_v0``, ``swarm_marl.aes_flock_v1``, ... and the Gymnasium and PettingZoo ids
(:mod:`swarm_marl._publish`).
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping

from swarm_marl import _publish
from swarm_marl.config import PRESETS, AESFlockConfig
from swarm_marl.envs import AESFlockCentralisedEnv, AESFlockEnv
from swarm_marl.tasks import TASKS, register_task

__version__ = "0.1.0"


class _IdMap(Mapping[str, str]):
    """One id of every registered task, by task name: a live, read-only view of the registry."""

    def __init__(self, field: str) -> None:
        self._field = field

    def __getitem__(self, task: str) -> str:
        return str(getattr(TASKS[task].ids, self._field))

    def __iter__(self) -> Iterator[str]:
        return iter(TASKS)

    def __len__(self) -> int:
        return len(TASKS)

    def __repr__(self) -> str:
        return repr(dict(self))


#: Gymnasium ids of the centralised env (Gymnasium's registry holds single-agent envs only), by task.
CENTRALISED_ENV_IDS: Mapping[str, str] = _IdMap("gymnasium")
#: PettingZoo ids of the per-robot env, by task.
ROBOTS_ENV_IDS: Mapping[str, str] = _IdMap("pettingzoo")
#: The Gymnasium id of the default task's (v0's) centralised env.
CENTRALISED_ENV_ID = CENTRALISED_ENV_IDS["v0"]

_publish.publish_all()


__all__ = [
    "CENTRALISED_ENV_ID",
    "CENTRALISED_ENV_IDS",
    "PRESETS",
    "ROBOTS_ENV_IDS",
    "AESFlockCentralisedEnv",
    "AESFlockConfig",
    "AESFlockEnv",
    "__version__",
    "register_task",
]
__all__.extend(task.ids.module for task in TASKS.values())  # aes_flock_v0, aes_flock_v1, ...

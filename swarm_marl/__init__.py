"""swarm_marl: robot-swarm flocking (the Active Elastic Sheet model) as a MARL benchmark."""

from __future__ import annotations

import warnings

import gymnasium
import pettingzoo

from swarm_marl import aes_flock_v0, aes_flock_v1
from swarm_marl.config import PRESETS, AESFlockConfig
from swarm_marl.envs import AESFlockCentralisedEnv, AESFlockEnv

__version__ = "0.1.0"

#: Gymnasium ids of the centralised env (Gymnasium's registry holds single-agent envs only), by task.
CENTRALISED_ENV_IDS = {"v0": "swarm_marl/AESFlock-v0", "v1": "swarm_marl/AESFlock-v1"}
#: PettingZoo ids of the per-robot env, by task.
ROBOTS_ENV_IDS = {"v0": "swarm_marl/AESFlockRobots-v0", "v1": "swarm_marl/AESFlockRobots-v1"}
CENTRALISED_ENV_ID = CENTRALISED_ENV_IDS["v0"]
#: The per-robot v0 env's first PettingZoo id, kept working beside ``ROBOTS_ENV_IDS["v0"]``.
PETTINGZOO_ENV_ID = CENTRALISED_ENV_ID

# Gymnasium's make() warns that an id is "out of date" when a higher version is registered; here v0
# and v1 are two maintained tasks (v0 is the paper's), so that one warning is silenced, for v0 only.
warnings.filterwarnings("ignore", message=r".*The environment swarm_marl/AESFlock-v0 is out of date",
                        category=DeprecationWarning)

for _task, _id in CENTRALISED_ENV_IDS.items():
    if _id not in gymnasium.registry:
        # Episode length is the env's own ``max_cycles`` option, so no TimeLimit wrapper is added.
        gymnasium.register(id=_id, entry_point=f"swarm_marl._registration:centralised_{_task}",
                           vector_entry_point=f"swarm_marl._registration:vector_{_task}")

# PettingZoo >= 1.27 has a registry of its own: pettingzoo.make("parallel", "swarm_marl/AESFlockRobots-v1").
if hasattr(pettingzoo, "register") and hasattr(pettingzoo, "parallel_registry"):
    _robot_ids = [(PETTINGZOO_ENV_ID, "aes_flock_v0"), *((_id, f"aes_flock_{_task}") for _task, _id in ROBOTS_ENV_IDS.items())]
    for _kind, _factory in (("parallel", "parallel_env"), ("aec", "env")):
        for _id, _module in _robot_ids:
            if _id not in getattr(pettingzoo, f"{_kind}_registry"):
                pettingzoo.register(_kind, _id, entry_point=f"swarm_marl.{_module}:{_factory}")

__all__ = [
    "CENTRALISED_ENV_ID",
    "CENTRALISED_ENV_IDS",
    "PETTINGZOO_ENV_ID",
    "PRESETS",
    "ROBOTS_ENV_IDS",
    "AESFlockCentralisedEnv",
    "AESFlockConfig",
    "AESFlockEnv",
    "__version__",
    "aes_flock_v0",
    "aes_flock_v1",
]

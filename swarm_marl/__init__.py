"""swarm_marl: robot-swarm flocking (the Active Elastic Sheet model) as a MARL benchmark."""

from __future__ import annotations

import gymnasium
import pettingzoo

from swarm_marl import aes_flock_v0
from swarm_marl.config import AESFlockConfig, PRESETS
from swarm_marl.envs import AESFlockCentralisedEnv, AESFlockEnv

__version__ = "0.1.0"

CENTRALISED_ENV_ID = "swarm_marl/AESFlock-v0"
#: The per-robot env's id in PettingZoo's registry (same name, PettingZoo's own namespace).
PETTINGZOO_ENV_ID = CENTRALISED_ENV_ID

if CENTRALISED_ENV_ID not in gymnasium.registry:
    # Episode length is the env's own ``max_cycles`` option, so no TimeLimit wrapper is added.
    gymnasium.register(id=CENTRALISED_ENV_ID, entry_point="swarm_marl.envs.centralised:AESFlockCentralisedEnv")

# PettingZoo >= 1.27 has a registry of its own: pettingzoo.make("parallel", "swarm_marl/AESFlock-v0").
if hasattr(pettingzoo, "register") and hasattr(pettingzoo, "parallel_registry"):
    for _kind, _factory in (("parallel", "parallel_env"), ("aec", "env")):
        if PETTINGZOO_ENV_ID not in getattr(pettingzoo, f"{_kind}_registry"):
            pettingzoo.register(_kind, PETTINGZOO_ENV_ID, entry_point=f"swarm_marl.aes_flock_v0:{_factory}")

__all__ = [
    "AESFlockCentralisedEnv",
    "AESFlockConfig",
    "AESFlockEnv",
    "CENTRALISED_ENV_ID",
    "PETTINGZOO_ENV_ID",
    "PRESETS",
    "__version__",
    "aes_flock_v0",
]

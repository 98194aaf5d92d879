"""swarm_marl: robot-swarm flocking (the Active Elastic Sheet model) as a MARL benchmark."""

from __future__ import annotations

import gymnasium

from swarm_marl import aes_flock_v0
from swarm_marl.config import AESFlockConfig, PRESETS
from swarm_marl.envs import AESFlockCentralisedEnv, AESFlockEnv

__version__ = "0.1.0"

CENTRALISED_ENV_ID = "swarm_marl/AESFlock-v0"

if CENTRALISED_ENV_ID not in gymnasium.registry:
    # Episode length is the env's own ``max_cycles`` option, so no TimeLimit wrapper is added.
    gymnasium.register(id=CENTRALISED_ENV_ID, entry_point="swarm_marl.envs.centralised:AESFlockCentralisedEnv")

__all__ = [
    "AESFlockCentralisedEnv",
    "AESFlockConfig",
    "AESFlockEnv",
    "CENTRALISED_ENV_ID",
    "PRESETS",
    "__version__",
    "aes_flock_v0",
]

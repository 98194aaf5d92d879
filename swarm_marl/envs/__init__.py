"""The RL-API adapters over :mod:`swarm_marl.core`."""

from swarm_marl.envs.aes_flock import AESFlockEnv
from swarm_marl.envs.centralised import AESFlockCentralisedEnv

__all__ = ["AESFlockCentralisedEnv", "AESFlockEnv"]

"""The paper's centralised DDPG: one set of hyperparameters, two implementations.

- :mod:`~swarm_marl.algorithms.ddpg.hyperparameters`: :class:`DDPGHyperparameters`, the one definition;
- :mod:`~swarm_marl.algorithms.ddpg.sb3`: ``ddpg``, :class:`PaperDDPG` on Stable-Baselines3;
- :mod:`~swarm_marl.algorithms.ddpg.batched`: ``ddpg_batched``, :class:`BatchedDDPG`, S seeds in one loop.

Nothing is imported here, so that naming one implementation loads only its own dependencies.
"""

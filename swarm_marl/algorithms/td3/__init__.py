"""Parameter-shared TD3 on per-robot observations: one set of hyperparameters, two implementations,
and the TD3 update that DDPG shares.

- :mod:`~swarm_marl.algorithms.td3.hyperparameters`: :class:`TD3Hyperparameters`, the one definition;
- :mod:`~swarm_marl.algorithms.td3.sb3`: ``td3_shared``, :class:`SharedTD3` on Stable-Baselines3;
- :mod:`~swarm_marl.algorithms.td3.batched`: ``td3_shared_batched``, :class:`BatchedSharedTD3`, S seeds in one loop;
- :mod:`~swarm_marl.algorithms.td3.lean_update`: SB3's ``TD3.train`` with less overhead, used by
  ``td3_shared`` and by ``ddpg`` (SB3's DDPG is TD3 with one critic, no policy delay and no target
  smoothing).

Nothing is imported here, so that naming one implementation loads only its own dependencies.
"""

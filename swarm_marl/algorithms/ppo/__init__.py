"""Parameter-shared PPO on per-robot observations.

- :mod:`~swarm_marl.algorithms.ppo.sb3`: ``ppo_shared``, :class:`SharedPPO` on Stable-Baselines3.
"""

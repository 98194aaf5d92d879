"""Adapters to RL libraries that need more than the PettingZoo and Gymnasium APIs (optional extras).

- :mod:`swarm_marl.integrations.benchmarl`: the AES flocking tasks as a BenchMARL task
  (``pip install -c constraints/cpu-torch.txt "swarm_marl[benchmarl]"``).
- :mod:`swarm_marl.integrations.supersuit`: the per-robot ParallelEnv as an SB3 ``VecEnv`` through
  SuperSuit, with SuperSuit 3.11's gaps with SB3 fixed (for your own SB3 models: the bundled
  learners train on :mod:`swarm_marl.vector`).

The integrations sit below :mod:`swarm_marl.algorithms` and :mod:`swarm_marl.benchmark` and import
neither.

Each module imports its library at import time, so importing :mod:`swarm_marl` never needs them.
"""

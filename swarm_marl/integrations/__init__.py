"""Adapters to RL libraries that need more than the PettingZoo and Gymnasium APIs (optional extras).

- :mod:`swarm_marl.integrations.benchmarl`: the AES flocking tasks as a BenchMARL task
  (``pip install -c constraints/cpu-torch.txt "swarm_marl[benchmarl]"``).

Each module imports its library at import time, so importing :mod:`swarm_marl` never needs them.
"""

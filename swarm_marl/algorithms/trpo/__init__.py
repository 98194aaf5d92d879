"""The paper's centralised TRPO on sb3-contrib.

- :mod:`~swarm_marl.algorithms.trpo.sb3`: ``trpo``, :class:`PaperTRPO`;
- :mod:`~swarm_marl.algorithms.trpo.fisher`: its Fisher-vector products in closed form.
"""

"""Alternative drivers of the simulation core for many swarms at once.

``numba_batched``: the CPU path used by :mod:`swarm_marl.vector` (in-place, bond-wise SIMD forces,
cached heading trig); bitwise equal to :func:`swarm_marl.core.dynamics.step`.
``swarm_marl.core.torch_backend``: the same maths vectorised in torch, for GPUs.
"""

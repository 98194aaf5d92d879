"""The episode engine: the one implementation of the episode rules, between the physics and the RL APIs.

It sits above :mod:`swarm_marl.core` (the physics), :mod:`swarm_marl.tasks` (rewards, episode ends,
observations) and :mod:`swarm_marl.config`, and below every adapter: the single envs
(:mod:`swarm_marl.envs`), the vector envs (:mod:`swarm_marl.vector`) and the batched static-gain
search (:mod:`swarm_marl.algorithms.references`) all hold a :class:`BatchedSwarms`.

* :mod:`swarm_marl.engine.batched` — :class:`BatchedSwarms`: B swarms' episodes as one set of arrays
  (reset, action checks and clipping, step, divergence, failures, seeds);
* :mod:`swarm_marl.engine.kernels` — the compiled phases of a step (prepare, finish, and the two
  with the serial driver in one call), over named groups of arrays; failed robots as masks;
* :mod:`swarm_marl.engine.validation` — the checks of what a user hands any env (reset options,
  actions) and of the memory a config needs, shared by the engine and every adapter so that all of
  them word an error the same way.
"""

from swarm_marl.engine.batched import RNG_MODES, BatchedSwarms, SeedLike, StepOutcome, picklable_state, swarm_seeds

__all__ = ["RNG_MODES", "BatchedSwarms", "SeedLike", "StepOutcome", "picklable_state", "swarm_seeds"]

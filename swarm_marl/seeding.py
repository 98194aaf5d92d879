"""Where every episode seed comes from: training seeds, evaluation seeds, and why they never meet.

* Training. Whatever a bundled algorithm runs during ``train`` starts its episodes from seeds
  derived from the run's seed by :func:`training_seeds`: reproducible and all in
  [:data:`TRAINING_SEED_BASE`, 2 * TRAINING_SEED_BASE), that is >= 2**31. An algorithm may also seed
  its parallel training envs with ``run_seed + i`` for i below :data:`DERIVED_SEED_SPAN`, as SB3's
  ``VecEnv.seed`` does.
* Evaluation. Evaluation episode e of a scenario starts from ``reset(seed=base + e)``
  (:func:`evaluation_seeds`), base :data:`EVAL_SEED_BASE` unless a suite or the command line says
  otherwise. :func:`check_seeds_disjoint` refuses evaluation seeds that could be a training env's.

The benchmark (:mod:`swarm_marl.benchmark.protocol`, re-exported by :mod:`swarm_marl.benchmark`) and
the algorithms (:mod:`swarm_marl.algorithms.references`, the learners) both read these rules here.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = [
    "DERIVED_SEED_SPAN",
    "EVAL_SEED_BASE",
    "TRAINING_SEED_BASE",
    "check_seeds_disjoint",
    "evaluation_seeds",
    "training_seeds",
]

#: Training episode seeds are drawn from [TRAINING_SEED_BASE, 2 * TRAINING_SEED_BASE).
TRAINING_SEED_BASE = 2**31
#: An algorithm may seed its parallel training envs with run_seed + i for i < this.
DERIVED_SEED_SPAN = 10_000
#: First evaluation seed of a suite (and of ``swarm-marl eval`` / ``render``) unless one is given.
EVAL_SEED_BASE = 1_000_000


def training_seeds(seed: int, count: int) -> list[int]:
    """``count`` episode seeds for a run with seed ``seed``: reproducible, >= 2**31, so never an
    evaluation seed below 2**31. Derived with ``np.random.SeedSequence`` so that nearby run seeds
    give unrelated episode seeds."""
    if count < 0:
        raise ValueError(f"count={count!r} is invalid: expected an integer >= 0")
    words = np.random.SeedSequence(seed).generate_state(max(count, 1), dtype=np.uint32)[:count]
    return [TRAINING_SEED_BASE + int(word >> 1) for word in words]


def evaluation_seeds(base: int, episodes: int) -> tuple[int, ...]:
    """The reset seeds of the evaluation episodes: base, base + 1, ..., base + episodes - 1."""
    return tuple(range(base, base + episodes))


def check_seeds_disjoint(train_seeds: Sequence[int], eval_seeds: Sequence[int]) -> None:
    """Raise ``ValueError`` if an evaluation seed could be a training env's seed.

    A training run with seed s may reset its envs with seeds s .. s + DERIVED_SEED_SPAN - 1, and the
    bundled algorithms draw their training episodes' seeds from [2**31, 2**32)
    (:data:`TRAINING_SEED_BASE`), so evaluation seeds stay below 2**31.
    """
    too_high = [seed for seed in eval_seeds if seed >= TRAINING_SEED_BASE]
    if too_high:
        raise ValueError(
            f"evaluation seeds {too_high[:3]} are >= 2**31, where the bundled algorithms draw their training "
            f"episode seeds: keep eval_seed_base + eval_episodes below {TRAINING_SEED_BASE}"
        )
    reserved = [(seed, seed + DERIVED_SEED_SPAN) for seed in train_seeds]
    clashes = sorted({e for e in eval_seeds for low, high in reserved if low <= e < high})
    if clashes:
        raise ValueError(
            f"evaluation seeds {clashes[:5]}{'...' if len(clashes) > 5 else ''} overlap the training seeds "
            f"{sorted(train_seeds)} (each reserves seed .. seed + {DERIVED_SEED_SPAN - 1} for its envs): "
            f"raise eval_seed_base or change the training seeds"
        )

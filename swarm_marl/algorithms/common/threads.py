"""torch's intra-op thread count for the duration of a training run (every bundled torch learner)."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

import torch as th


@contextlib.contextmanager
def torch_threads(count: int) -> Iterator[None]:
    """Run the block with ``torch.set_num_threads(count)`` and restore the previous count after.

    One thread: for these small networks it measured several times faster than two on the 2-core
    development machine (intra-op threading costs more than it saves at batch 32).
    """
    previous = th.get_num_threads()
    th.set_num_threads(int(count))
    try:
        yield
    finally:
        th.set_num_threads(previous)

"""Progress of a sweep: one bar over the runs and one per run in training (tqdm, when installed).

Training reports progress through a plain callable ``sink(run_id, env_steps, total_steps)``. In the
driver process the sink is :meth:`SweepProgress.training`; worker processes and Ray tasks get a
:class:`QueueSink` over a queue that the driver drains into it, so bars are drawn only by the driver.
"""

from __future__ import annotations

import contextlib
import sys
import threading
import time
from collections.abc import Callable
from typing import Any

#: ``sink(run_id, env_steps, total_steps)``: training progress of one run.
ProgressSink = Callable[[str, int, int], None]


class QueueSink:
    """A picklable sink that puts ``(run_id, env_steps, total_steps)`` on a queue (multiprocessing
    manager queue or ``ray.util.queue.Queue``); a full or closed queue drops the update."""

    def __init__(self, queue: Any) -> None:
        self.queue = queue

    def __call__(self, run_id: str, env_steps: int, total_steps: int) -> None:
        with contextlib.suppress(Exception):  # progress must never fail a run
            self.queue.put_nowait((run_id, int(env_steps), int(total_steps)))


class ThrottledSink:
    """Forwards at most one update per ``interval`` seconds or percent of the run, plus the last."""

    def __init__(self, sink: ProgressSink, run_id: str, interval: float = 0.5) -> None:
        self.sink, self.run_id, self.interval = sink, run_id, interval
        self._last_time = 0.0
        self._last_steps = -1

    def __call__(self, env_steps: int, total_steps: int) -> None:
        now = time.monotonic()
        step = max(1, total_steps // 100)
        if env_steps >= total_steps or now - self._last_time >= self.interval or env_steps - self._last_steps >= step:
            self._last_time, self._last_steps = now, env_steps
            self.sink(self.run_id, env_steps, total_steps)


def _tqdm() -> Any | None:
    try:
        from tqdm.auto import tqdm
    except ImportError:
        return None
    return tqdm


class SweepProgress:
    """Bars (or, without tqdm, one line per finished run) on stderr; silent when ``quiet``.

    Per-run training bars are drawn only on a terminal; in a log (stderr not a tty) the sweep bar
    and one line per finished run remain. Thread-safe: the driver's queue-draining thread and its
    main thread both call it.
    """

    def __init__(self, total_runs: int, quiet: bool = False, description: str = "sweep") -> None:
        self.quiet = quiet
        self._lock = threading.Lock()
        self._tqdm = None if quiet else _tqdm()
        self._bars: dict[str, Any] = {}
        self._free_positions: list[int] = []
        self._next_position = 1
        self._done = 0
        self.total = total_runs
        self._run_bars = self._tqdm is not None and sys.stderr.isatty()
        self._sweep = (
            self._tqdm(total=total_runs, desc=description, unit="run", position=0, leave=True, dynamic_ncols=True)
            if self._tqdm is not None
            else None
        )

    def training(self, run_id: str, env_steps: int, total_steps: int) -> None:
        """The sink: move ``run_id``'s training bar to ``env_steps`` of ``total_steps``."""
        if not self._run_bars:
            return
        with self._lock:
            bar = self._bars.get(run_id)
            if bar is None:
                assert self._tqdm is not None  # _run_bars implies tqdm
                position = self._free_positions.pop(0) if self._free_positions else self._next_position
                if position == self._next_position:
                    self._next_position += 1
                bar = self._tqdm(
                    total=max(total_steps, 1),
                    desc=run_id,
                    unit="step",
                    position=position,
                    leave=False,
                    dynamic_ncols=True,
                )
                bar.position_index = position
                self._bars[run_id] = bar
            bar.n = min(env_steps, bar.total)
            bar.refresh()

    def message(self, text: str) -> None:
        if self.quiet:
            return
        with self._lock:
            if self._tqdm is not None:
                self._tqdm.write(text, file=sys.stderr)
            else:
                print(text, file=sys.stderr, flush=True)

    def finished(self, run_id: str, text: str) -> None:
        """``run_id`` ended (finished or failed): close its bar, advance the sweep bar, log ``text``."""
        with self._lock:
            self._done += 1
            bar = self._bars.pop(run_id, None)
            if bar is not None:
                self._free_positions.append(bar.position_index)
                self._free_positions.sort()
                bar.close()
            if self._sweep is not None:
                self._sweep.update(1)
        if self._tqdm is None and not self.quiet:
            self.message(f"[{self._done}/{self.total}] {text}")
        else:
            self.message(text)

    def close(self) -> None:
        with self._lock:
            for bar in self._bars.values():
                bar.close()
            self._bars.clear()
            if self._sweep is not None:
                self._sweep.close()
                self._sweep = None

"""Where runs execute: this process, a pool of local worker processes, or Ray tasks.

Every executor runs the same units, :func:`swarm_marl.benchmark.groups.seed_groups` of the runs (a
run alone through :func:`~swarm_marl.benchmark.execute.execute_run`, or the seeds of one training
condition through one ``train_seeds`` call where the algorithm has it), and hands each outcome,
as soon as its unit returns it, to the driver's ``on_outcome`` (which stores it). Workers write no results
file, so a worker that dies or is orphaned can never leave a partial one, and a cluster needs no
shared file system: outcomes, saved policies included, travel back to the driver.

* ``"local"`` with ``jobs=1``: in this process, one unit after another.
* ``"local"`` with ``jobs > 1``: a ``ProcessPoolExecutor`` of ``jobs`` spawned processes, one unit
  each at a time, torch on one thread in each (two 1-thread runs side by side were measured to give
  about twice the throughput of one 2-thread run on 2 cores). Each worker watches its parent and
  exits when the driver dies, SIGKILL included (:func:`_exit_with_parent`), so no worker (nor the
  multiprocessing resource tracker, which ends with its last client) outlives a killed sweep.
* ``"ray"``: each unit is a Ray task with ``num_cpus=1`` on the cluster at ``ray_address`` (or a
  Ray instance already initialised in this process, or a local one started with ``jobs`` CPUs).
  Ray is an optional dependency, imported only here.
"""

from __future__ import annotations

import multiprocessing
import os
import queue as queue_module
import threading
import time
import traceback
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Any, Literal, Self

from swarm_marl.benchmark.groups import execute_unit, seed_groups
from swarm_marl.benchmark.plan import RunSpec
from swarm_marl.benchmark.progress import QueueSink, SweepProgress
from swarm_marl.benchmark.rows import RunOutcome

Executor = Literal["local", "ray"]
EXECUTORS: tuple[Executor, ...] = ("local", "ray")
OnOutcome = Callable[[RunSpec, RunOutcome], None]

# The progress queue of a local worker process, set once by the pool's initializer (a process-wide
# handle, inherited at start, as multiprocessing queues must be).
_WORKER_QUEUE: Any = None


#: How often (seconds) a worker checks that the driver that started it is still alive.
PARENT_CHECK_SECONDS = 0.5


def _exit_with_parent(parent: int) -> None:
    """Start a daemon thread that ends this process when its parent ``parent`` has gone (the
    process is re-parented, so ``os.getppid()`` changes). A kill of the driver cannot run any clean-up
    of its own, so the workers notice it themselves; their run is lost, as the driver's would be."""

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(PARENT_CHECK_SECONDS)
        os._exit(1)

    threading.Thread(target=watch, name="swarm-marl-parent-watch", daemon=True).start()


def _init_worker(progress_queue: Any, parent: int) -> None:
    global _WORKER_QUEUE
    _exit_with_parent(parent)
    _WORKER_QUEUE = progress_queue
    for variable in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMBA_NUM_THREADS"):
        os.environ.setdefault(variable, "1")


def _execute_in_worker(unit: list[RunSpec], grouped: bool) -> list[RunOutcome]:
    return execute_unit(unit, QueueSink(_WORKER_QUEUE) if _WORKER_QUEUE is not None else None, grouped)


def _failed(spec: RunSpec, error: BaseException | str) -> RunOutcome:
    text = error if isinstance(error, str) else "".join(traceback.format_exception(error))
    return RunOutcome(run_id=spec.run_id, error=text)


class _Drain:
    """A driver thread moving progress updates from a queue to the bars."""

    def __init__(self, get: Callable[[float], Any], progress: SweepProgress) -> None:
        self._get, self._progress = get, progress
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="swarm-marl-progress", daemon=True)

    def __enter__(self) -> Self:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)

    def _loop(self) -> None:
        while not self._stop.is_set():
            try:
                update = self._get(0.2)
            except queue_module.Empty:
                continue
            except Exception:  # noqa: BLE001 - a closed queue at shutdown
                return
            if update is not None:
                self._progress.training(*update)


def run_sequential(units: Sequence[list[RunSpec]], on_outcome: OnOutcome, progress: SweepProgress,
                   grouped: bool = True) -> None:
    for unit in units:
        for spec, outcome in zip(unit, execute_unit(unit, progress.training, grouped)):
            on_outcome(spec, outcome)


def run_process_pool(units: Sequence[list[RunSpec]], jobs: int, on_outcome: OnOutcome, progress: SweepProgress,
                     grouped: bool = True) -> None:
    context = multiprocessing.get_context("spawn")
    progress_queue = context.Queue(maxsize=10_000)
    with _Drain(lambda timeout: progress_queue.get(timeout=timeout), progress), ProcessPoolExecutor(
        max_workers=jobs, mp_context=context, initializer=_init_worker, initargs=(progress_queue, os.getpid())
    ) as pool:
        futures = {pool.submit(_execute_in_worker, unit, grouped): unit for unit in units}
        for future in as_completed(futures):
            unit = futures[future]
            try:
                outcomes = future.result()
            except Exception as error:  # noqa: BLE001 - a worker that died (BrokenProcessPool)
                outcomes = [_failed(spec, error) for spec in unit]
            for spec, outcome in zip(unit, outcomes):
                on_outcome(spec, outcome)
    progress_queue.close()


def run_ray(
    units: Sequence[list[RunSpec]], jobs: int, on_outcome: OnOutcome, progress: SweepProgress, address: str | None = None,
    grouped: bool = True,
) -> None:
    try:
        import ray
        from ray.util.queue import Empty as RayEmpty
        from ray.util.queue import Queue as RayQueue
    except ImportError as error:
        raise ImportError('--executor ray needs ray: pip install "ray>=2.9" (or swarm_marl[ray])') from error
    started_here = False
    if not ray.is_initialized():
        if address:
            ray.init(address=address, log_to_driver=False)
        else:
            ray.init(num_cpus=jobs, include_dashboard=False, log_to_driver=False, object_store_memory=256 * 1024**2)
        started_here = True
    try:
        progress_queue = RayQueue(maxsize=10_000)

        def get(timeout: float) -> Any:
            try:
                return progress_queue.get(timeout=timeout)
            except RayEmpty:
                raise queue_module.Empty from None

        remote = ray.remote(num_cpus=1, max_retries=0)(execute_unit)
        with _Drain(get, progress):
            pending = {remote.remote(unit, QueueSink(progress_queue), grouped): unit for unit in units}  # type: ignore[call-arg]
            while pending:
                done, _ = ray.wait(list(pending), num_returns=1)
                for reference in done:
                    unit = pending.pop(reference)
                    try:
                        outcomes = ray.get(reference)
                    except Exception as error:  # noqa: BLE001 - a lost worker or node
                        outcomes = [_failed(spec, error) for spec in unit]
                    for spec, outcome in zip(unit, outcomes):
                        on_outcome(spec, outcome)
        progress_queue.shutdown()
    finally:
        if started_here:
            ray.shutdown()


def run_all(
    specs: Sequence[RunSpec],
    on_outcome: OnOutcome,
    progress: SweepProgress,
    executor: Executor = "local",
    jobs: int = 1,
    ray_address: str | None = None,
    group_seeds: bool = True,
) -> None:
    """Execute ``specs`` on ``executor``, calling ``on_outcome`` in this thread as each finishes.

    ``group_seeds``: train the runs that differ only by seed together where the algorithm has
    ``train_seeds`` (:func:`~swarm_marl.benchmark.groups.seed_groups`); False: one run at a time.
    """
    if executor not in EXECUTORS:
        raise ValueError(f"executor={executor!r} is invalid: expected one of {EXECUTORS}")
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise ValueError(f"jobs={jobs!r} is invalid: expected an integer >= 1")
    if not specs:
        return
    units = seed_groups(specs, enabled=group_seeds)
    if executor == "ray":
        run_ray(units, jobs, on_outcome, progress, ray_address, group_seeds)
    elif jobs == 1 or len(units) == 1:
        run_sequential(units, on_outcome, progress, group_seeds)
    else:
        run_process_pool(units, min(jobs, len(units)), on_outcome, progress, group_seeds)

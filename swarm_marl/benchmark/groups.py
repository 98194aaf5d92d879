"""Seed groups: the pending runs that differ only by seed, trained in one ``train_seeds`` call.

An algorithm opts in by defining ``train_seeds(env_factory, total_steps, seeds, callbacks)``
(see :mod:`swarm_marl.api`). The executors then hand each *group* of pending runs of
one suite entry, training condition and budget (every field of their :class:`RunSpec` but the
seed: :func:`group_key`) to :func:`execute_group`, which trains the seeds together and evaluates each seed's saved
policy as :func:`~swarm_marl.benchmark.execute.execute_run` does. Each seed still becomes its own
:class:`RunOutcome` and run folder; ``group_size`` records how many were trained together, and
``train_seconds`` is the group's wall-clock.

What groups: runs still to do in this invocation, in plan order, so ``--only seed=3`` trains a
group of one, finished seeds are never retrained, and ``--max-runs`` (applied before grouping)
counts a group of S as S runs. A group is the unit of loss: its runs are stored after its training
(and each one's evaluation) finishes, so a kill during training loses the whole group; as the
seeds of a group are independent runs, rerunning the unfinished seeds as a smaller group trains
the same policies. A training error fails every run of the group.
"""

from __future__ import annotations

import dataclasses
import functools
import socket
import tempfile
import time
import traceback
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from swarm_marl.benchmark.execute import (
    RecordingCallback,
    evaluate_saved,
    execute_run,
    single_thread,
    write_missing_metadata,
)
from swarm_marl.benchmark.io import pack_dir, utc_now
from swarm_marl.benchmark.plan import RunSpec
from swarm_marl.benchmark.progress import ProgressSink
from swarm_marl.benchmark.rows import RunOutcome
from swarm_marl.benchmark.store import POLICY_DIR
from swarm_marl.rollout import make_env


def trains_seed_groups(spec: str) -> bool:
    """Whether the algorithm class named by ``spec`` defines ``train_seeds`` (False if it cannot be resolved:
    the run then fails on its own, through ``execute_run``)."""
    from swarm_marl.algorithms import resolve_algorithm_class

    try:
        return callable(getattr(resolve_algorithm_class(spec), "train_seeds", None))
    except Exception:  # noqa: BLE001 - an unresolvable spec is reported by the run itself
        return False


#: The fields of a :class:`RunSpec` that the runs of one seed group share: every compared one but the seed.
GROUP_FIELDS = tuple(item.name for item in dataclasses.fields(RunSpec) if item.compare and item.name != "seed")


def group_key(spec: RunSpec) -> tuple[Any, ...]:
    """What ``spec`` shares with the other runs of its seed group (hashable: the spec's own typed fields)."""
    return tuple(getattr(spec, name) for name in GROUP_FIELDS)


def seed_groups(specs: Sequence[RunSpec], enabled: bool = True) -> list[list[RunSpec]]:
    """``specs`` as execution units in order of first appearance: runs of one :func:`group_key`
    together when their algorithm trains seed groups (and ``enabled``), every other run alone."""
    units: list[list[RunSpec]] = []
    by_key: dict[tuple[Any, ...], list[RunSpec]] = {}
    supported: dict[str, bool] = {}
    for spec in specs:
        if enabled and spec.reuse is None:
            if spec.spec not in supported:
                supported[spec.spec] = trains_seed_groups(spec.spec)
            if supported[spec.spec]:
                key = group_key(spec)
                if key in by_key:
                    by_key[key].append(spec)
                    continue
                by_key[key] = [spec]
                units.append(by_key[key])
                continue
        units.append([spec])
    return units


def execute_unit(specs: Sequence[RunSpec], sink: ProgressSink | None = None, grouped: bool = True
                 ) -> list[RunOutcome]:
    """One unit of :func:`seed_groups`: a group through ``execute_group``; a run alone through
    ``execute_run`` (``train``), unless ``grouped`` and its algorithm trains seed groups (a group of one)."""
    if len(specs) == 1 and not (grouped and specs[0].reuse is None and trains_seed_groups(specs[0].spec)):
        return [execute_run(specs[0], sink)]
    return execute_group(specs, sink)


def execute_group(specs: Sequence[RunSpec], sink: ProgressSink | None = None) -> list[RunOutcome]:
    """Train the runs ``specs`` (equal but for the seed) with one ``train_seeds`` call, then evaluate
    each seed's saved policy; never raises for a failing algorithm (the outcomes hold the error)."""
    from swarm_marl.algorithms import get_algorithm

    first = specs[0]
    host = socket.gethostname()
    outcomes = [RunOutcome(run_id=spec.run_id, started=utc_now(), host=host, group_size=len(specs)) for spec in specs]
    with single_thread(), tempfile.TemporaryDirectory(prefix="swarm_marl_group_") as folder:
        try:
            algorithm = get_algorithm(first.spec, **first.hyperparameters)
            if algorithm.setting != first.setting:
                raise RuntimeError(f"{first.spec} builds a {algorithm.setting} algorithm, planned as {first.setting}")
            callbacks = [RecordingCallback(spec.run_id, sink) for spec in specs]
            factory = functools.partial(make_env, first.setting, first.train_options)
            start = time.perf_counter()
            policies = algorithm.train_seeds(factory, first.total_steps, [spec.seed for spec in specs], callbacks)  # type: ignore[attr-defined]
            seconds = time.perf_counter() - start
            if len(policies) != len(specs):
                raise RuntimeError(f"{first.spec}.train_seeds returned {len(policies)} policies for {len(specs)} seeds")
            saved = []
            for spec, outcome, policy, callback in zip(specs, outcomes, policies, callbacks):
                outcome.train_seconds = seconds
                outcome.records = list(callback.records)
                outcome.env_steps = callback.env_steps or spec.total_steps
                path = Path(folder) / f"seed_{spec.seed}" / POLICY_DIR
                policy.save(path)
                write_missing_metadata(path, algorithm, spec)
                outcome.policy_archive = pack_dir(path)
                saved.append(path)
        except Exception:  # noqa: BLE001 - a failing group must not stop the sweep
            error = traceback.format_exc()
            for outcome in outcomes:
                outcome.error, outcome.finished = error, utc_now()
            return outcomes
        for spec, outcome, path in zip(specs, outcomes, saved):
            try:
                evaluate_saved(spec, outcome, path)
            except Exception:  # noqa: BLE001 - one failing evaluation fails only its run
                outcome.error = traceback.format_exc()
            outcome.finished = utc_now()
    return outcomes

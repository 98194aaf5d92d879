"""One run's execution: train one algorithm from one seed in one condition (or take a lent
trained policy), evaluate the saved policy, and return everything as a
:class:`~swarm_marl.benchmark.rows.RunOutcome`.

:func:`execute_run` runs anywhere (this process, a worker process, a Ray task): it touches no
results file, and the saved policy travels in the outcome as a tar archive. Algorithms are built
with ``get_algorithm`` and driven only through the protocol in :mod:`swarm_marl.api`.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import socket
import tempfile
import time
import traceback
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from swarm_marl.algorithms import METADATA_FILE, read_policy_metadata
from swarm_marl.api import EpisodeRecord, TrainingCallback
from swarm_marl.benchmark.io import pack_dir, unpack_dir, utc_now
from swarm_marl.benchmark.plan import RunSpec
from swarm_marl.benchmark.progress import ProgressSink, ThrottledSink
from swarm_marl.benchmark.protocol import evaluate_policy
from swarm_marl.benchmark.rows import RunOutcome
from swarm_marl.benchmark.store import POLICY_DIR
from swarm_marl.rollout import make_env


class RecordingCallback(TrainingCallback):
    """Keeps the learning curve (every EpisodeRecord) and forwards progress to a sink."""

    def __init__(self, run_id: str, sink: ProgressSink | None) -> None:
        self.records: list[EpisodeRecord] = []
        self.env_steps = 0
        self._progress = ThrottledSink(sink, run_id) if sink is not None else None
        self._total = 0

    def on_start(self, total_steps: int) -> None:
        self._total = total_steps
        if self._progress is not None:
            self._progress(0, total_steps)

    def on_progress(self, env_steps: int, total_steps: int) -> None:
        self.env_steps = max(self.env_steps, int(env_steps))
        if self._progress is not None:
            self._progress(env_steps, total_steps)

    def on_episode(self, record: EpisodeRecord) -> None:
        self.records.append(record)
        self.env_steps = max(self.env_steps, int(record.env_steps))

    def on_end(self, env_steps: int) -> None:
        self.env_steps = max(self.env_steps, int(env_steps))
        if self._progress is not None:
            self._progress(self._total or env_steps, self._total or env_steps)


@contextlib.contextmanager
def single_thread() -> Iterator[None]:
    """torch on one thread for the run (measured several times faster than 2 for these small nets,
    and runs side by side do not oversubscribe the cores); restored afterwards."""
    try:
        import torch
    except ImportError:  # pragma: no cover - torch is a dependency
        yield
        return
    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(previous)


def write_missing_metadata(saved: Path, algorithm: Any, spec: RunSpec) -> None:
    """Write ``policy.json`` beside what ``Policy.save`` wrote when it wrote none: the protocol asks a
    policy for its own files only, and the harness knows the rest (the algorithm's spec, setting,
    hyperparameters and training env), so a plug-in implementing only the two protocols of
    :mod:`swarm_marl.api` reloads through its own ``load_policy``. A ``policy.json`` that
    the policy wrote itself (every bundled one does) is kept as it is."""
    from swarm_marl.algorithms import algorithm_spec, save_policy_metadata
    from swarm_marl.config import AESFlockConfig

    if (saved / METADATA_FILE).is_file():
        return
    save_policy_metadata(
        saved,
        algorithm=algorithm_spec(algorithm),
        setting=spec.setting,
        env_options=dataclasses.asdict(AESFlockConfig.from_kwargs(**spec.train_options)),
        hyperparameters=spec.hyperparameters,
    )


def execute_run(spec: RunSpec, sink: ProgressSink | None = None) -> RunOutcome:
    """Train (or take ``spec.reuse``'s trained policy) and evaluate one run; never raises for a
    failing algorithm (the outcome holds the error)."""
    from swarm_marl.algorithms import get_algorithm

    outcome = RunOutcome(run_id=spec.run_id, started=utc_now(), host=socket.gethostname())
    try:
        with single_thread(), tempfile.TemporaryDirectory(prefix="swarm_marl_policy_") as folder:
            saved = Path(folder) / POLICY_DIR
            if spec.reuse is None:
                algorithm = get_algorithm(spec.spec, **spec.hyperparameters)
                if algorithm.setting != spec.setting:
                    raise RuntimeError(f"{spec.spec} builds a {algorithm.setting} algorithm, planned as {spec.setting}")
                callback = RecordingCallback(spec.run_id, sink)
                factory = functools.partial(make_env, spec.setting, spec.train_options)
                start = time.perf_counter()
                policy = algorithm.train(factory, spec.total_steps, spec.seed, callback)
                outcome.train_seconds = time.perf_counter() - start
                outcome.records = list(callback.records)
                outcome.env_steps = callback.env_steps or spec.total_steps
                policy.save(saved)
                write_missing_metadata(saved, algorithm, spec)
                outcome.policy_archive = pack_dir(saved)
            else:
                unpack_dir(spec.reuse.policy_archive, saved)
                outcome.policy_archive = spec.reuse.policy_archive
                outcome.records = list(spec.reuse.records)
                outcome.train_seconds = spec.reuse.train_seconds
                outcome.env_steps = spec.reuse.env_steps
            evaluate_saved(spec, outcome, saved)
    except Exception:  # noqa: BLE001 - one failing run must not stop the sweep
        outcome.error = traceback.format_exc()
    outcome.finished = utc_now()
    return outcome


def evaluate_saved(spec: RunSpec, outcome: RunOutcome, saved: Path) -> None:
    """Evaluate the policy saved at ``saved`` on the run's scenarios into ``outcome``."""
    from swarm_marl.algorithms import algorithm_spec, is_trusted_spec, load_policy, resolve_algorithm_class

    # The suite named spec.spec, so its code is trusted; a policy trained here was saved by
    # it. A lent policy comes from another folder: trusted only if it names that same code,
    # or the user passed --trust-code.
    named = read_policy_metadata(saved).algorithm
    trusted = (
        spec.reuse is None
        or spec.reuse.trust_code
        or is_trusted_spec(named)
        or named in (spec.spec, algorithm_spec(resolve_algorithm_class(spec.spec)))
    )
    # What is evaluated is the saved policy, reloaded for every episode: the tables
    # describe the artefact in the run folder, and `swarm-marl eval` reproduces them.
    start = time.perf_counter()
    for scenario in spec.scenarios:
        if scenario.skip_reason is None:
            outcome.evaluations[scenario.name] = evaluate_policy(
                functools.partial(load_policy, saved, trust_code=trusted),
                scenario.options,
                spec.eval_seeds,
                spec.snapshot_steps,
            )
    outcome.eval_seconds = time.perf_counter() - start

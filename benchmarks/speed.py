# ruff: noqa: B023 - the timed lambdas run inside the loop iteration that defines them
"""Simulation speed of swarm_marl, in one run, against a plain numpy implementation and VMAS.

    python benchmarks/speed.py                 # full table, writes results/performance/speed.{csv,md}
    python benchmarks/speed.py --quick         # fewer cases, short timings
    python benchmarks/speed.py --smoke --out DIR           # every section once, in seconds (the tests' run)
    python benchmarks/speed.py --failures-only --out DIR   # the robot-failure rows only
    python benchmarks/speed.py --baseline-root OLD --compare-only --out DIR   # before/after env steps only

Measures (each figure the median of ``--repeats`` timed blocks; the machine may be shared, so the
load average is recorded before and after):

* env steps at N = 100: ``AESFlockCentralisedEnv.step``, ``aes_flock_v0`` ParallelEnv step, and the
  vector envs (Gymnasium ``AESFlockVectorEnv``, SB3 ``AESFlockSB3VecEnv``, per-robot
  ``AESFlockRobotVecEnv``) with a cost breakdown of the centralised step;
* robot failures: the env steps with 30% of the robots vanished or frozen against the intact swarm,
  N = 100, B = 1 and 64 (``--failures-only`` runs just these, into ``speed_failures.{csv,md}``);
* the batched core at N = 100 for B in {1, 16, 256, 1024, 4096}: the in-place driver behind the
  vector envs (``core.backends.numba_batched``) and the pure ``core.dynamics.step``;
* one swarm at N in {100, 1000, 10000, 100000}: reset, step and observation times, ns per robot-step;
* a per-robot profile of the step (trig, forces, integration) and the serial/thread crossover that
  sets ``PARALLEL_THRESHOLD``;
* the references: a plain vectorised numpy step written below (bonds gathered, forces scattered
  through a sparse incidence matrix), the torch backend on CPU, and VMAS's "flocking" scenario at
  N = 100 when ``vmas`` is importable;
* training environment steps/s of the baselines, through ``benchmarks/training_speed.py`` when that
  file exists (hook: :func:`training_rows`; not in ``--smoke``, whose run would take minutes);
* before/after (``--baseline-root``, a checkout of an older commit): the centralised env step, the
  ParallelEnv step and the vector env step (B = 1 and 64) at N = 100, timed by worker processes that
  import the package from the baseline tree and from this one, alternately, ``--rounds`` times each
  (thread CPU time, the median of ``--repeats`` blocks per worker); a row's figure is the median of
  the rounds' ratios this / baseline, target <= 1.05. The baseline's numba cache goes to a temporary
  folder, so nothing is written into that tree. ``--compare-only`` runs just this, into
  ``OUT/speed_compare.{csv,md}``; with ``--smoke`` and no baseline, this tree is compared with itself.

Outputs: ``OUT/speed.{csv,md}``; ``--failures-only``: ``OUT/speed_failures.{csv,md}``;
``--compare-only``: ``OUT/speed_compare.{csv,md}``. Nothing else is written.
"""

from __future__ import annotations

import argparse
import csv
import datetime
import importlib.util
import json
import math
import os
import platform
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve()
ROOT = HERE.parents[1]
#: The env forms of the before/after comparison, all at N = 100.
COMPARE_FORMS = ("AESFlockCentralisedEnv.step", "aes_flock_v0 ParallelEnv.step", "AESFlockVectorEnv.step B=1",
                 "AESFlockVectorEnv.step B=64")


def _compare_step(form: str) -> Callable[[], Any]:
    """A closure stepping one env of ``form`` (public API only: it runs against older trees too)."""
    from swarm_marl import AESFlockCentralisedEnv, aes_flock_v0
    from swarm_marl.vector import AESFlockVectorEnv

    options = {"n_robots": 100, "max_cycles": 10**9}  # episodes never end while timed
    action = np.full(3, 0.5, dtype=np.float32)
    if form == "AESFlockCentralisedEnv.step":
        central = AESFlockCentralisedEnv(**options)
        central.reset(seed=0)
        return lambda: central.step(action)
    if form == "aes_flock_v0 ParallelEnv.step":
        par = aes_flock_v0.parallel_env(**options)
        par.reset(seed=0)
        actions = {agent: action for agent in par.possible_agents}
        return lambda: par.step(actions)
    batch = int(form.rsplit("=", 1)[1])
    vector = AESFlockVectorEnv(batch, **options)
    vector.reset(seed=0)
    batch_actions = np.full((batch, 3), 0.5, dtype=np.float32)
    return lambda: vector.step(batch_actions)


def compare_worker(repeats: int, block_s: float) -> None:
    """Time every form of COMPARE_FORMS with the package on ``sys.path`` (the worker's tree); print one JSON line.

    Thread CPU time, in blocks of about ``block_s`` CPU seconds, the forms alternating block by block.
    """
    import swarm_marl

    steps = {form: _compare_step(form) for form in COMPARE_FORMS}
    calls = {}
    for form, step in steps.items():
        for _ in range(20):  # warm: compile, caches
            step()
        count, start = 0, time.thread_time()
        while time.thread_time() - start < block_s:
            step()
            count += 1
        calls[form] = max(1, count)
    samples: dict[str, list[float]] = {form: [] for form in steps}
    for _ in range(repeats):
        for form, step in steps.items():
            start = time.thread_time()
            for _ in range(calls[form]):
                step()
            samples[form].append((time.thread_time() - start) / calls[form] * 1e6)
    result = {"package": swarm_marl.__file__, **{form: statistics.median(samples[form]) for form in steps}}
    print("RESULT " + json.dumps(result), flush=True)


if __name__ == "__main__" and sys.argv[1:2] == ["--compare-worker"]:
    # A worker imports the package of the tree on its PYTHONPATH (this one or the baseline), so it
    # stops here, before this tree is put on sys.path and its internals are imported.
    compare_worker(int(sys.argv[2]), float(sys.argv[3]))
    sys.exit(0)

sys.path.insert(0, str(ROOT))

import swarm_marl
from benchmarks._timing import alternate_trees, cpu_model, git_commit, load_average
from swarm_marl import AESFlockCentralisedEnv, aes_flock_v0
from swarm_marl.config import AESFlockConfig
from swarm_marl.core import _kernels, build_lattice, dynamics, initial_state, metrics
from swarm_marl.core.backends import numba_batched
from swarm_marl.core.observations import centralised_image, local_observations

GAINS = np.array([1.0, 2.0, 0.05])  # physical (k, beta, alpha) used for every core timing
ACTION = np.array([0.5, 0.5, 0.5], dtype=np.float32)


# ------------------------------------------------------------------------------ timing
class Timer:
    """Median (and best) seconds per call of ``fn`` over ``repeats`` blocks of about ``block_s`` each."""

    def __init__(self, repeats: int, block_s: float) -> None:
        self.repeats, self.block_s = repeats, block_s

    def __call__(self, fn: Callable[[], Any], min_calls: int = 1) -> tuple[float, float]:
        fn()  # warm: compile, caches
        calls, elapsed = min_calls, 0.0
        while True:
            start = time.perf_counter()
            for _ in range(calls):
                fn()
            elapsed = time.perf_counter() - start
            if elapsed >= self.block_s / 4 or calls >= 1 << 20:
                break
            calls *= 2
        calls = max(min_calls, int(calls * self.block_s / max(elapsed, 1e-9)))
        samples = []
        for _ in range(self.repeats):
            start = time.perf_counter()
            for _ in range(calls):
                fn()
            samples.append((time.perf_counter() - start) / calls)
        return statistics.median(samples), min(samples)


# --------------------------------------------------------------- plain numpy reference
class PlainNumpyAES:
    """The AES step written plainly in vectorised numpy, as a reference for the compiled core.

    Bonds are gathered (one row per bond), the spring force of each bond is computed once, and the
    bond forces are scattered to the robots through the (N, E) incidence matrix (+1 at the lower end,
    -1 at the upper end; scipy.sparse). Semi-implicit Euler, noise off: the same model as the core.
    """

    def __init__(self, config: AESFlockConfig) -> None:
        from scipy.sparse import csr_matrix

        lattice = build_lattice(config)
        self.config, self.lattice = config, lattice
        self.lower, self.upper = lattice.bonds[:, 0], lattice.bonds[:, 1]
        self.rest = lattice.rest_lengths
        e = np.arange(len(self.rest))
        self.incidence = csr_matrix(
            (np.r_[np.ones(len(e)), -np.ones(len(e))], (np.r_[self.lower, self.upper], np.r_[e, e])),
            shape=(lattice.n_robots, len(e)))

    def forces(self, positions: np.ndarray) -> np.ndarray:
        batch, n, _ = positions.shape
        r = positions[:, self.lower] - positions[:, self.upper]  # (B, E, 2), x_i - x_j
        distance = np.sqrt((r * r).sum(axis=-1))
        bond = -((distance - self.rest) / (self.rest * distance))[..., None] * r  # force on the lower end
        flat = bond.transpose(1, 0, 2).reshape(len(self.rest), batch * 2)
        return np.asarray(self.incidence @ flat).reshape(n, batch, 2).transpose(1, 0, 2)

    def step(self, positions: np.ndarray, headings: np.ndarray, forces: np.ndarray, gains: np.ndarray):
        k, beta, alpha = gains
        gx, gy = k * forces[..., 0], k * forces[..., 1]
        theta = headings + beta * (np.cos(headings) * gy - np.sin(headings) * gx)
        cos, sin = np.cos(theta), np.sin(theta)
        speed = self.config.v0 + alpha * (cos * gx + sin * gy)
        positions = positions + np.stack([speed * cos, speed * sin], axis=-1)
        headings = theta - 2.0 * np.pi * np.ceil((theta - np.pi) / (2.0 * np.pi))
        return positions, headings, self.forces(positions)


# ------------------------------------------------------------------------------ rows
class Table:
    def __init__(self, meta: dict[str, str]) -> None:
        self.rows: list[dict[str, Any]] = []
        self.meta = meta

    def add(self, section: str, case: str, n: int | str, batch: int | str, seconds_per_call: float,
            best: float, robots_per_call: float | None, note: str = "") -> dict[str, Any]:
        row = {
            "section": section, "case": case, "n_robots": n, "batch": batch,
            "us_per_call": seconds_per_call * 1e6, "best_us_per_call": best * 1e6,
            "calls_per_s": 1.0 / seconds_per_call,
            "robot_steps_per_s": (robots_per_call / seconds_per_call) if robots_per_call else "",
            "ns_per_robot_step": (seconds_per_call / robots_per_call * 1e9) if robots_per_call else "",
            "note": note, "version": self.meta["swarm_marl"], "commit": self.meta["commit"],
        }
        self.rows.append(row)
        rs = f"{row['robot_steps_per_s'] / 1e6:10.2f} M robot-steps/s" if robots_per_call else " " * 26
        print(f"  {section:12s} {case:44s} N={n!s:>6} B={batch!s:>5}  {seconds_per_call * 1e6:12.1f} us  {rs}  {note}",
              flush=True)
        return row


def machine_meta(argv: list[str]) -> dict[str, str]:
    import numba
    import scipy

    def version(module: str) -> str:
        try:
            return __import__(module).__version__
        except (ImportError, AttributeError):
            return "not installed"

    return {
        "command": " ".join(["python"] + argv),
        "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "cpu": cpu_model(), "cpu_count": str(os.cpu_count()),
        "numba_threads": str(numba.config.NUMBA_NUM_THREADS), "numba_threading_layer": numba.config.THREADING_LAYER,
        "python": platform.python_version(), "numpy": np.__version__, "numba": numba.__version__,
        "scipy": scipy.__version__, "torch": version("torch"), "gymnasium": version("gymnasium"),
        "stable_baselines3": version("stable_baselines3"), "vmas": version("vmas"),
        "swarm_marl": swarm_marl.__version__, "commit": git_commit(ROOT),
        "PARALLEL_THRESHOLD": str(_kernels.PARALLEL_THRESHOLD),
        "load_average_start": load_average(),
    }


# -------------------------------------------------------------------------- sections
def env_steps(table: Table, timer: Timer) -> dict[str, float]:
    print("env steps, N = 100", flush=True)
    central = AESFlockCentralisedEnv()
    central.reset(seed=0)

    def central_step() -> None:
        _, _, terminated, truncated, _ = central.step(ACTION)
        if terminated or truncated:
            central.reset()

    t_central = table.add("env", "AESFlockCentralisedEnv.step", 100, 1, *timer(central_step), 100)["us_per_call"]

    par = aes_flock_v0.parallel_env()
    par.reset(seed=0)
    actions = {agent: ACTION for agent in par.possible_agents}

    def parallel_step() -> None:
        par.step(actions)
        if not par.agents:
            par.reset()

    t_parallel = table.add("env", "aes_flock_v0 ParallelEnv.step", 100, 1, *timer(parallel_step), 100)["us_per_call"]

    # Where the centralised step's time goes: the engine's step (B = 1, with the image the env
    # observes), and the rest, the env adapter's Python (infos, the Gymnasium return).
    from swarm_marl.engine import BatchedSwarms

    config = AESFlockConfig(max_cycles=10**9)
    engine = BatchedSwarms(config, 1)
    engine.seed(0)
    engine.reset()
    results = np.empty(1, dtype=engine.results_dtype)
    engine_actions = np.full((1, 3), 0.5)
    t_engine = table.add("env-breakdown", "centralised step: BatchedSwarms.step (physics, metrics, reward, image)",
                         100, 1, *timer(lambda: engine.step(engine_actions, want_images=True, out=results)),
                         100)["us_per_call"]
    table.rows.append({**table.rows[-1], "case": "centralised step: everything else (env adapter, Python)",
                       "us_per_call": t_central - t_engine, "best_us_per_call": "", "calls_per_s": "",
                       "robot_steps_per_s": "", "ns_per_robot_step": ""})
    print(f"  {'env-breakdown':12s} centralised step: everything else (env adapter)  {t_central - t_engine:10.1f} us")
    # The same work through the core's pure functions (new arrays each call), for comparison.
    state, lattice = initial_state(engine.lattice, config, np.random.default_rng(0), 1), engine.lattice
    gains = np.array([[[0.5, 2.0, 0.05]]])
    rng = np.random.default_rng(0)
    stiffness = np.full((1, 1), 0.5)
    parts = {
        "dynamics.step": lambda: dynamics.step(state, gains, lattice, config, rng),
        "metrics.swarm_summary": lambda: metrics.swarm_summary(state.positions, state.headings, state.unit_forces,
                                                               stiffness, lattice),
        "observations.centralised_image": lambda: centralised_image(state.positions, state.headings, lattice),
        "dynamics.is_diverged": lambda: dynamics.is_diverged(state, lattice, config),
    }
    for name, fn in parts.items():
        table.add("env-breakdown", f"pure core function: {name}", 100, 1, *timer(fn), None,
                  note="not part of the step (the engine runs these in place, in one call)")
    return {"central_us": t_central, "parallel_us": t_parallel}


def sizes(mode: str, smoke: tuple, quick: tuple, full: tuple) -> tuple:
    """The cases of one section for ``mode`` ("smoke", "quick" or "full")."""
    return {"smoke": smoke, "quick": quick, "full": full}[mode]


def vector_envs(table: Table, timer: Timer, mode: str) -> None:
    from swarm_marl.vector import AESFlockRobotVecEnv, AESFlockSB3VecEnv, AESFlockVectorEnv

    print("vector envs, N = 100 (env-steps/s = calls/s x B)", flush=True)
    for batch in sizes(mode, (1,), (1, 16, 256), (1, 16, 256, 1024)):
        env = AESFlockVectorEnv(batch)
        env.reset(seed=0)
        actions = np.full((batch, 3), 0.5, dtype=np.float32)
        table.add("vector", "AESFlockVectorEnv.step (Gymnasium)", 100, batch,
                  *timer(lambda: env.step(actions)), 100 * batch, note=f"{batch} env-steps per call")
    for batch in sizes(mode, (2,), (16,), (16, 256)):
        sb3 = AESFlockSB3VecEnv(batch)
        sb3.reset()
        actions = np.full((batch, 3), 0.5, dtype=np.float32)
        table.add("vector", "AESFlockSB3VecEnv.step (SB3)", 100, batch, *timer(lambda: sb3.step(actions)),
                  100 * batch)
    for batch in sizes(mode, (1,), (1, 16), (1, 16, 64)):
        robots = AESFlockRobotVecEnv(batch)
        robots.reset()
        actions = np.full((batch * 100, 3), 0.5, dtype=np.float32)
        table.add("vector", "AESFlockRobotVecEnv.step (B x N agents)", 100, batch,
                  *timer(lambda: robots.step(actions)), 100 * batch, note=f"{batch * 100} agents")


def failure_steps(table: Table, timer: Timer, mode: str) -> None:
    """Env steps with 30% of the robots failed (at step 1) against the intact swarm, N = 100, B = 1 and 64."""
    from swarm_marl.vector import AESFlockRobotVecEnv, AESFlockVectorEnv

    print("robot failures, N = 100: intact vs 30% failed at step 1 (episodes never end while timed)", flush=True)
    cases = {"intact": {}, **{f"30% {mode}": {"failure_fraction": 0.3, "failure_step": 1, "failure_mode": mode}
                              for mode in ("vanish", "freeze")}}
    for note, failures in cases.items():
        options = {"max_cycles": 10**9, **failures}
        central = AESFlockCentralisedEnv(**options)
        central.reset(seed=0)
        table.add("failures", "AESFlockCentralisedEnv.step", 100, 1, *timer(lambda: central.step(ACTION)), 100,
                  note=note)
        par = aes_flock_v0.parallel_env(**options)
        par.reset(seed=0)
        table.add("failures", "aes_flock_v0 ParallelEnv.step", 100, 1,
                  *timer(lambda: par.step({agent: ACTION for agent in par.agents})), 100, note=note)
        for batch in sizes(mode, (1,), (1, 64), (1, 64)):
            vector = AESFlockVectorEnv(batch, **options)
            vector.reset(seed=0)
            actions = np.full((batch, 3), 0.5, dtype=np.float32)
            table.add("failures", "AESFlockVectorEnv.step (Gymnasium)", 100, batch,
                      *timer(lambda: vector.step(actions)), 100 * batch, note=note)
            robots = AESFlockRobotVecEnv(batch, **options)
            robots.reset()
            robot_actions = np.full((batch * 100, 3), 0.5, dtype=np.float32)
            table.add("failures", "AESFlockRobotVecEnv.step (B x N agents)", 100, batch,
                      *timer(lambda: robots.step(robot_actions)), 100 * batch, note=note)


def _driver_case(n: int, batch: int, threshold: int | None = None):
    config = AESFlockConfig(n_robots=n)
    lattice = build_lattice(config)
    stencil = numba_batched.BondStencil(lattice)
    state = initial_state(lattice, config, np.random.default_rng(0), batch)
    positions, headings, cache, forces = numba_batched.in_place_copies(state.positions, state.headings, state.unit_forces)
    active = np.ones(batch, dtype=bool)
    gains = np.ascontiguousarray(np.broadcast_to(GAINS, (batch, 1, 3)))
    params = dynamics.step_params(config)

    def step() -> None:
        numba_batched.step_in_place(positions, headings, cache, forces, gains, None, None, params, 1, lattice,
                                    stencil, active, threshold)

    return step, (state, gains, lattice, config)


def batched_core(table: Table, timer: Timer, mode: str) -> dict[int, float]:
    print("batched core, N = 100", flush=True)
    best: dict[int, float] = {}
    for batch in sizes(mode, (1, 256), (1, 16, 256, 1024), (1, 16, 256, 1024, 4096)):
        step, (state, gains, lattice, config) = _driver_case(100, batch)
        row = table.add("core-batched", "numba_batched.step_in_place", 100, batch, *timer(step), 100 * batch,
                        note="threads" if 100 * batch >= _kernels.PARALLEL_THRESHOLD else "serial")
        best[batch] = row["robot_steps_per_s"]
        if 100 * batch >= _kernels.PARALLEL_THRESHOLD:
            serial, _ = _driver_case(100, batch, threshold=10**12)
            row = table.add("core-batched", "numba_batched.step_in_place", 100, batch, *timer(serial), 100 * batch,
                            note="forced serial (one core)")
            best[batch] = max(best[batch], row["robot_steps_per_s"])
        rng = np.random.default_rng(0)
        table.add("core-batched", "dynamics.step (pure, copies state)", 100, batch,
                  *timer(lambda: dynamics.step(state, gains, lattice, config, rng)), 100 * batch)
    return best


def single_swarm(table: Table, timer: Timer, mode: str) -> dict[int, float]:
    print("one swarm, N = 100 ... 100,000", flush=True)
    per_robot: dict[int, float] = {}
    for n in sizes(mode, (100, 1000), (100, 1000, 10_000), (100, 1000, 10_000, 100_000)):
        config = AESFlockConfig(n_robots=n)
        start = time.perf_counter()
        lattice = build_lattice(config)
        state = initial_state(lattice, config, np.random.default_rng(0), 1)
        table.add("one-swarm", "reset: build_lattice + initial_state", n, 1, time.perf_counter() - start,
                  time.perf_counter() - start, None, note="once, not a median")
        step, _ = _driver_case(n, 1)
        row = table.add("one-swarm", "numba_batched.step_in_place", n, 1, *timer(step), n)
        per_robot[n] = row["ns_per_robot_step"]
        rng = np.random.default_rng(0)
        gains = GAINS.reshape(1, 1, 3)
        table.add("one-swarm", "dynamics.step (pure, copies state)", n, 1,
                  *timer(lambda: dynamics.step(state, gains, lattice, config, rng)), n)
        table.add("one-swarm", "local_observations", n, 1,
                  *timer(lambda: local_observations(state.positions, state.headings, state.unit_forces, lattice,
                                                    0.0, 1.0, rng)), n)
        table.add("one-swarm", "centralised_image", n, 1,
                  *timer(lambda: centralised_image(state.positions, state.headings, lattice)), n)
        table.add("one-swarm", "swarm_summary (metrics)", n, 1,
                  *timer(lambda: metrics.swarm_summary(state.positions, state.headings, state.unit_forces,
                                                       np.ones((1, 1)), lattice)), n)
    return per_robot


def profile(table: Table, timer: Timer, mode: str) -> None:
    """Per-robot cost of the pieces of one step (serial, N = 10,000: in L2, no thread effects).

    The pieces are the batched driver's own compiled functions, called by keyword or given their
    named groups (their argument lists change with the engine; a positional call would bind the
    wrong arrays or miss one).
    """
    from numba import njit

    n = 1000 if mode == "smoke" else 10_000
    print(f"profile of one step (serial, N = {n:,})", flush=True)
    config = AESFlockConfig(n_robots=n)
    lattice = build_lattice(config)
    stencil = numba_batched.BondStencil(lattice)
    state = initial_state(lattice, config, np.random.default_rng(0), 1)
    positions, headings, forces = state.positions.copy(), state.headings.copy(), state.unit_forces.copy()
    cache = np.empty_like(positions)
    numba_batched.unit_headings_into(headings, np.ones(1, dtype=bool), cache)
    gains, params = GAINS.reshape(1, 1, 3), tuple(dynamics.step_params(config))  # (kernels take a plain tuple)
    q = len(stencil.offsets)
    x, y, fx, fy = (np.empty(n) for _ in range(4))
    tx, ty = np.empty((q, n)), np.empty((q, n))

    @njit(cache=False)
    def trig(h, out):  # what the heading update must call: libm cos and sin, once each per robot
        for i in range(h.shape[1]):
            out[0, i, 0] = math.cos(h[0, i])
            out[0, i, 1] = math.sin(h[0, i])

    swarm = tuple(numba_batched.SwarmArrays(positions=positions, headings=headings, unit_headings=cache,
                                            unit_forces=forces, gains=gains))

    @njit(cache=False)
    def integrate_range(swarm, params):  # names the groups in compiled code (a NamedTuple from Python types slowly)
        numba_batched._integrate_range(0, 0, n, 0, numba_batched.SwarmArrays(*swarm), _kernels.StepNoise(None, None),
                                       params, None)

    def integrate() -> None:
        integrate_range(swarm, params)

    def bonds() -> None:
        numba_batched._bond_phase(lo=0, hi=n, offsets=stencil.offsets, weight=stencil.weight, rest=stencil.rest,
                                  x=x, y=y, tx=tx, ty=ty)

    def accumulate() -> None:
        numba_batched._accumulate_phase(b=0, lo=0, hi=n, unit_forces=forces, offsets=stencil.offsets, tx=tx, ty=ty,
                                        fx=fx, fy=fy)

    @njit(cache=False)
    def slot_forces(p, nb, rest, stiff, out):
        for i in range(p.shape[1]):
            _kernels._unit_force_on(p, 0, i, nb, rest, stiff, out)

    numba_batched._load_xy(positions=positions, b=0, lo=0, hi=n, x=x, y=y)
    pieces = {
        "libm cos + sin of every heading (floor of the heading update)": lambda: trig(headings, cache),
        "integrate (advance_robot incl. one cos + sin)": integrate,
        "forces: bond terms (SIMD sqrt/div, each bond once)": bonds,
        "forces: accumulate in slot order": accumulate,
        "forces the core's way (slot loop, each bond twice)": lambda: slot_forces(
            positions, lattice.neighbours, lattice.slot_rest_lengths, lattice.slot_stiffness, forces),
    }
    numba_batched.unit_headings_into(headings, np.ones(1, dtype=bool), cache)
    for name, fn in pieces.items():
        table.add("profile", name, n, 1, *timer(fn), n)


def threshold_sweep(table: Table, timer: Timer, mode: str) -> int | None:
    """Serial against threaded driver at N = 100: the smallest B x N from which threads win."""
    print("serial / threads crossover (N = 100)", flush=True)
    crossover = None
    for batch in sizes(mode, (1, 2), (1, 2, 4, 8, 16, 32, 64), (1, 2, 4, 8, 16, 32, 64)):
        serial, _ = _driver_case(100, batch, threshold=10**12)
        threads, _ = _driver_case(100, batch, threshold=0)
        t_serial = table.add("threshold", "serial driver", 100, batch, *timer(serial), 100 * batch)["us_per_call"]
        t_threads = table.add("threshold", "threaded driver", 100, batch, *timer(threads), 100 * batch)["us_per_call"]
        if crossover is None and t_threads < 0.8 * t_serial:
            crossover = 100 * batch
    return crossover


def references(table: Table, timer: Timer, mode: str) -> dict[str, float]:
    print("references: plain numpy, torch backend (CPU)", flush=True)
    out: dict[str, float] = {}
    for n, batch in sizes(mode, ((100, 1),), ((100, 1), (100, 256), (10_000, 1)),
                          ((100, 1), (100, 256), (100, 1024), (1000, 1), (10_000, 1), (100_000, 1))):
        config = AESFlockConfig(n_robots=n)
        plain = PlainNumpyAES(config)
        state = initial_state(plain.lattice, config, np.random.default_rng(0), batch)
        if (n, batch) == (100, 1):  # the reference really is the same model
            mine = dynamics.step(state, GAINS.reshape(1, 1, 3), plain.lattice, config, np.random.default_rng(0))
            theirs = plain.step(state.positions, state.headings, state.unit_forces, GAINS)
            assert np.abs(theirs[0] - mine.positions).max() < 1e-9 and np.abs(theirs[2] - mine.unit_forces).max() < 1e-9
        args = (state.positions, state.headings, state.unit_forces, GAINS)
        row = table.add("reference", "plain numpy (incidence-matrix scatter)", n, batch,
                        *timer(lambda: plain.step(*args)), n * batch)
        out[f"numpy_{n}_{batch}"] = row["robot_steps_per_s"]
    try:
        import torch

        from swarm_marl.core.torch_backend import TorchCore
    except ImportError as error:
        print(f"  torch backend skipped: {error}")
        return out
    # One torch thread: on this shared 2-core machine, 2 OpenMP threads spin-waiting for a busy core
    # made the torch step 40-100x slower (measured), which would say nothing about torch itself.
    torch.set_num_threads(1)
    for batch in sizes(mode, (16,), (256,), (256, 4096)):
        config = AESFlockConfig()
        lattice = build_lattice(config)
        for dtype in (torch.float64, torch.float32):
            core = TorchCore(lattice, config, device="cpu", dtype=dtype)
            tstate = core.from_numpy(initial_state(lattice, config, np.random.default_rng(0), batch))
            gains = torch.tensor(GAINS, dtype=dtype).reshape(1, 1, 3)
            with torch.no_grad():
                row = table.add("reference", f"torch backend on CPU ({str(dtype).split('.')[-1]}, 1 thread)", 100,
                                batch, *timer(lambda: core.step(tstate, gains)), 100 * batch)
            out[f"torch_{batch}_{dtype}"] = row["robot_steps_per_s"]
    return out


def vmas_flocking(table: Table, repeats: int, mode: str) -> dict[str, float]:
    try:
        import torch
        import vmas
    except ImportError:
        print("VMAS not importable: its comparison is skipped (pip install vmas to include it)")
        return {}
    print(f"VMAS {vmas.__version__} flocking, N = 100 (few steps: each takes about a second)", flush=True)
    out: dict[str, float] = {}
    for batch in sizes(mode, (1,), (1, 32), (1, 256)):
        env = vmas.make_env("flocking", num_envs=batch, n_agents=100, device="cpu", continuous_actions=True,
                            seed=0)
        env.reset()
        actions = [torch.zeros(batch, 2) for _ in range(100)]
        env.step(actions)
        samples = []
        for _ in range(max(2, repeats // 2)):
            start = time.perf_counter()
            env.step(actions)
            samples.append(time.perf_counter() - start)
        median = statistics.median(samples)
        row = table.add("reference", "VMAS flocking scenario", 100, batch, median, min(samples), 100 * batch)
        out[f"vmas_{batch}"] = row["robot_steps_per_s"]
    return out


def training_rows(table: Table, mode: str) -> None:
    """Hook: training environment steps/s of each baseline, from ``benchmarks/training_speed.py``.

    That script belongs to the baselines; when it exists and defines ``benchmark_rows(quick: bool)``
    returning dicts with "case", "steps_per_s" (and optionally "n_robots", "batch", "note"), its rows
    join this table. Until then a row says that the figure is missing.
    """
    path = ROOT / "benchmarks" / "training_speed.py"
    if mode == "smoke":
        print("training speed: not in a smoke run (benchmarks/training_speed.py has its own)")
        table.rows.append({"section": "training", "case": "baselines' training env-steps/s", "n_robots": 100,
                           "batch": "", "us_per_call": "", "best_us_per_call": "", "calls_per_s": "",
                           "robot_steps_per_s": "", "ns_per_robot_step": "", "note": "not measured: --smoke",
                           "version": table.meta["swarm_marl"], "commit": table.meta["commit"]})
        return
    if not path.exists():
        print("training speed: benchmarks/training_speed.py does not exist yet; no training rows")
        table.rows.append({"section": "training", "case": "baselines' training env-steps/s", "n_robots": 100,
                           "batch": "", "us_per_call": "", "best_us_per_call": "", "calls_per_s": "",
                           "robot_steps_per_s": "", "ns_per_robot_step": "",
                           "note": "not measured: benchmarks/training_speed.py missing",
                           "version": table.meta["swarm_marl"], "commit": table.meta["commit"]})
        return
    spec = importlib.util.spec_from_file_location("training_speed", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up while the file executes
    spec.loader.exec_module(module)
    if not hasattr(module, "benchmark_rows"):
        print("training speed: benchmarks/training_speed.py has no benchmark_rows(quick); run it on its own")
        return
    print("training speed (benchmarks/training_speed.py)", flush=True)
    for item in module.benchmark_rows(quick=mode == "quick"):
        rate = float(item["steps_per_s"])
        table.add("training", str(item["case"]), item.get("n_robots", 100), item.get("batch", 1), 1.0 / rate,
                  1.0 / rate, None, note=str(item.get("note", "")))


def before_after(table: Table, baseline: Path, rounds: int, repeats: int, block_s: float) -> list[tuple]:
    """COMPARE_FORMS timed by worker processes of ``baseline`` and of this tree, alternating; rows and targets."""
    print(f"before/after: this tree vs {baseline} (worker processes alternating, {rounds} round(s))", flush=True)
    samples = alternate_trees(HERE, ["--compare-worker", str(repeats), str(block_s)], ROOT, baseline, rounds,
                              COMPARE_FORMS)
    summary = []
    for form in COMPARE_FORMS:
        ratios = [a / b for a, b in zip(samples["this"][form], samples["baseline"][form])]
        ratio = statistics.median(ratios)
        case, _, batch = form.partition(" B=")
        this_us = statistics.median(samples["this"][form]) * 1e-6
        baseline_us = statistics.median(samples["baseline"][form])
        table.add("before-after", case, 100, int(batch or 1), this_us, min(samples["this"][form]) * 1e-6,
                  100 * int(batch or 1), note=(f"thread CPU time; baseline {baseline_us:.1f} us; ratio {ratio:.3f} "
                                               f"(median of rounds: {' '.join(f'{r:.3f}' for r in ratios)})"))
        summary.append((f"{form} within 5% of the baseline", f"{ratio:.3f}x", "yes" if ratio <= 1.05 else "no", ""))
    return summary


# ------------------------------------------------------------------------------ output
def write(table: Table, summary: list[tuple[str, str, str, str]], out_dir: Path, stem: str = "speed") -> None:
    out_dir.mkdir(parents=True, exist_ok=True)
    fields = list(table.rows[0].keys())
    with open(out_dir / f"{stem}.csv", "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=fields)
        writer.writeheader()
        writer.writerows(table.rows)

    def fmt(value: Any, digits: int = 1) -> str:
        return f"{value:,.{digits}f}" if isinstance(value, float) else str(value)

    lines = ["# swarm_marl simulation speed", "",
             f"Command: `{table.meta['command']}` (from the repository root).", "",
             "| machine | |", "|---|---|"]
    lines += [f"| {k} | {v} |" for k, v in table.meta.items() if k != "command"]
    lines += ["", ("Every figure is the median of timed blocks; the machine may be shared with other work, "
                   "see the load averages."), "", "## Targets", "", "| target | measured | met |", "|---|---|---|"]
    lines += [f"| {a} | {b} | {c} |" + (f" {d}" if d else "") for a, b, c, d in summary]
    lines += ["", "## All rows", "",
              "| section | case | N | B | us/call | robot-steps/s | ns/robot-step | note |",
              "|---|---|---:|---:|---:|---:|---:|---|"]
    for row in table.rows:
        rate = row["robot_steps_per_s"]
        lines.append(f"| {row['section']} | {row['case']} | {row['n_robots']} | {row['batch']} | "
                     f"{fmt(row['us_per_call'])} | {fmt(rate / 1e6, 2) + ' M' if isinstance(rate, float) else ''} | "
                     f"{fmt(row['ns_per_robot_step'])} | {row['note']} |")
    (out_dir / f"{stem}.md").write_text("\n".join(lines) + "\n")
    print(f"wrote {out_dir / f'{stem}.csv'} and {out_dir / f'{stem}.md'}")


def main(argv: list[str] | None = None) -> None:
    argv = sys.argv[1:] if argv is None else argv
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="fewer cases, short blocks")
    parser.add_argument("--smoke", action="store_true",
                        help="every section once with the fewest cases and tiny blocks (seconds); needs --out")
    parser.add_argument("--repeats", type=int, default=None, help="timed blocks per figure (median reported)")
    parser.add_argument("--block-seconds", type=float, default=None, help="length of one timed block")
    parser.add_argument("--no-vmas", action="store_true", help="skip VMAS even when installed")
    parser.add_argument("--threading-layer", choices=("default", "omp", "workqueue", "tbb"), default="default",
                        help="numba threading layer (set before any threaded kernel runs)")
    parser.add_argument("--out", type=Path, default=None, help="output folder (default results/performance)")
    parser.add_argument("--failures-only", action="store_true",
                        help="only the robot-failure rows, written to OUT/speed_failures.{csv,md}")
    parser.add_argument("--baseline-root", type=Path, default=None,
                        help="a checkout of an older commit: time the env steps there and here, alternately")
    parser.add_argument("--rounds", type=int, default=None, help="worker runs per tree for --baseline-root (default 5)")
    parser.add_argument("--compare-only", action="store_true",
                        help="only the before/after rows (needs --baseline-root), written to OUT/speed_compare.{csv,md}")
    args = parser.parse_args(argv)
    if args.smoke and args.out is None:
        parser.error("--smoke needs --out DIR (a smoke run must not replace the committed tables)")
    if args.compare_only and args.baseline_root is None and not args.smoke:
        parser.error("--compare-only needs --baseline-root")
    out = ROOT / "results" / "performance" if args.out is None else args.out
    mode = "smoke" if args.smoke else "quick" if args.quick else "full"
    if args.threading_layer != "default":
        import numba

        numba.config.THREADING_LAYER = args.threading_layer
    repeats = args.repeats or {"smoke": 1, "quick": 3, "full": 5}[mode]
    block_s = args.block_seconds or {"smoke": 0.002, "quick": 0.05, "full": 0.25}[mode]
    timer = Timer(repeats, block_s)
    table = Table(machine_meta(["benchmarks/speed.py"] + argv))
    print("machine:", {k: table.meta[k] for k in ("cpu", "cpu_count", "numba_threads", "load_average_start")})
    # A smoke run without a baseline compares this tree with itself, so that the section runs.
    baseline = args.baseline_root or (ROOT if args.smoke else None)
    rounds = args.rounds or (1 if args.smoke else 5)
    compare_repeats, compare_block = (1, 0.002) if args.smoke else (repeats, min(block_s, 0.05))

    if args.failures_only:
        failure_steps(table, timer, mode)
        table.meta["load_average_end"] = load_average()
        write(table, [], out, stem="speed_failures")
        return
    if args.compare_only:
        summary = before_after(table, baseline.resolve(), rounds, compare_repeats, compare_block)
        table.meta["load_average_end"] = load_average()
        write(table, summary, out, stem="speed_compare")
        return
    envs = env_steps(table, timer)
    vector_envs(table, timer, mode)
    failure_steps(table, timer, mode)
    core = batched_core(table, timer, mode)
    swarm = single_swarm(table, timer, mode)
    profile(table, timer, mode)
    crossover = threshold_sweep(table, timer, mode)
    refs = references(table, timer, mode)
    vmas_rates = {} if args.no_vmas else vmas_flocking(table, repeats, mode)
    training_rows(table, mode)
    compared = [] if baseline is None else before_after(table, baseline.resolve(), rounds, compare_repeats,
                                                        compare_block)
    table.meta["load_average_end"] = load_average()
    try:
        import numba

        table.meta["numba_threading_layer"] = numba.threading_layer()
    except ValueError:
        pass
    write(table, targets(envs, core, swarm, refs, vmas_rates, crossover) + compared, out)


def targets(envs: dict[str, float], core: dict[int, float], swarm: dict[int, float], refs: dict[str, float],
            vmas_rates: dict[str, float], crossover: int | None) -> list[tuple[str, str, str, str]]:
    """The summary table's rows (the N = 10,000 rows only when that size was run)."""
    best_batch = max(core, key=core.get)
    best = core[best_batch]
    summary = [("batched core at N = 100 >= 50 M robot-steps/s", f"{best / 1e6:.1f} M (B = {best_batch})",
                "yes" if best >= 50e6 else "no", "")]
    if 10_000 in swarm:
        ratio_10k = swarm[10_000] / swarm[1000]
        summary += [
            ("one swarm at N = 10,000 <= 5 ms/step", f"{swarm[10_000] * 1e4 / 1e6:.2f} ms",
             "yes" if swarm[10_000] * 1e4 <= 5e6 else "no", ""),
            ("ns/robot-step at N = 10,000 within 1.5x of N = 1,000", f"{ratio_10k:.2f}x",
             "yes" if ratio_10k <= 1.5 else "no", ""),
        ]
    summary += [
        ("centralised env step <= 30 us", f"{envs['central_us']:.1f} us", "yes" if envs["central_us"] <= 30 else "no",
         ""),
        ("ParallelEnv step <= 150 us", f"{envs['parallel_us']:.1f} us", "yes" if envs["parallel_us"] <= 150 else "no",
         ""),
    ]
    if 100_000 in swarm:
        summary.append(("one swarm at N = 100,000 works", f"{swarm[100_000] * 1e5 / 1e6:.2f} ms/step", "yes", ""))
    numpy_best = max(v for k, v in refs.items() if k.startswith("numpy_100_"))
    summary.append(("ratio to plain numpy (N = 100, best B each)", f"{best / numpy_best:.1f}x", "", ""))
    torch_rates = [v for k, v in refs.items() if k.startswith("torch_")]
    if torch_rates:
        summary.append(("ratio to the torch backend on CPU (best)", f"{best / max(torch_rates):.1f}x", "", ""))
    if vmas_rates:
        summary.append(("ratio to VMAS flocking (best B each)", f"{best / max(vmas_rates.values()):,.0f}x", "", ""))
    summary.append(("serial/thread crossover (threads >= 1.25x faster from)",
                    f"B x N = {crossover}" if crossover else "not within the B swept",
                    f"PARALLEL_THRESHOLD = {_kernels.PARALLEL_THRESHOLD}", ""))
    print("\nsummary")
    for a, b, c, _ in summary:
        print(f"  {a:58s} {b:28s} {c}")
    return summary


if __name__ == "__main__":
    main()

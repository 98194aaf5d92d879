"""Robot-steps/s of the torch backend, batched on a GPU (or on CPU with --cpu, to validate the script).

    python benchmarks/gpu_speed.py                    # CUDA, float32, B up to 65536 at N = 100
    python benchmarks/gpu_speed.py --cpu --quick      # validation run on a CPU (small B)
    python benchmarks/gpu_speed.py --smoke --out DIR  # a check of the script: CUDA if present, else the CPU path

Finishes in well under 3 minutes: each batch size is timed for ``--seconds`` after a warm-up, and
a size that does not fit in memory is reported and skipped. Also checks, before timing, that one
float32 step on the device agrees with the float64 numba core (positions within 1e-4).
Writes results/performance/gpu_speed.{csv,md} (machine, versions and the exact command included).
``--compile`` adds torch.compile'd timings (first call compiles, about a minute).

``--smoke`` is ``--quick --seconds 0.05`` on CUDA when a device is present, and otherwise on the
CPU (it says so, and writes the CPU validation files, never a GPU figure); it leaves out
``--compile``, whose compilation alone takes about a minute.
"""

from __future__ import annotations

import argparse
import csv
import datetime
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import swarm_marl
from benchmarks._options import add_output_options, parse_output_options
from swarm_marl.config import AESFlockConfig
from swarm_marl.core import build_lattice, dynamics, initial_state
from swarm_marl.core.torch_backend import TorchCore

GAINS = (1.0, 2.0, 0.05)


def synchronise(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def check_parity(core: TorchCore, config: AESFlockConfig) -> float:
    """Largest position difference after 3 steps against the float64 numba core (16 swarms)."""
    lattice = core.lattice
    state = initial_state(lattice, config, np.random.default_rng(0), 16)
    tstate = core.from_numpy(state)
    gains = np.array(GAINS).reshape(1, 1, 3)
    for _ in range(3):
        state = dynamics.step(state, gains, lattice, config, np.random.default_rng(0))
        tstate = core.step(tstate, torch.tensor(gains))
    return float(np.abs(tstate.positions.double().cpu().numpy() - state.positions).max())


def time_batch(core: TorchCore, batch: int, seconds: float, step_fn) -> tuple[float, int]:
    device = core.device
    generator = torch.Generator(device=device).manual_seed(0)
    state = core.initial_state(batch, generator)
    gains = torch.tensor(GAINS, device=device, dtype=core.dtype).reshape(1, 1, 3)
    for _ in range(3):  # warm-up (allocator, kernels, compilation)
        state = step_fn(state, gains)
    synchronise(device)
    steps, start = 0, time.perf_counter()
    while True:
        for _ in range(5):
            state = step_fn(state, gains)
        steps += 5
        synchronise(device)
        elapsed = time.perf_counter() - start
        if elapsed >= seconds:
            break
    assert torch.isfinite(state.positions).all()
    return elapsed / steps, steps


def main(argv: list[str] | None = None) -> None:
    argv = sys.argv[1:] if argv is None else argv
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--cpu", action="store_true", help="run on the CPU (validation where no GPU is present)")
    parser.add_argument("--quick", action="store_true", help="small batches only")
    parser.add_argument("--dtype", choices=("float32", "float64"), default="float32")
    parser.add_argument("--n-robots", type=int, default=100)
    parser.add_argument("--seconds", type=float, default=2.0, help="timed seconds per batch size")
    parser.add_argument("--compile", action="store_true", help="also time a torch.compile'd step")
    add_output_options(parser, "results/performance",
                       "--quick --seconds 0.05, on the CPU where no CUDA device is present")
    args = parse_output_options(parser, argv, ROOT / "results" / "performance")
    if args.smoke:
        if args.compile:
            parser.error("--smoke leaves out --compile (its compilation alone takes about a minute)")
        args.quick, args.seconds = True, 0.05
        if not args.cpu and not torch.cuda.is_available():
            print("no CUDA device: the smoke run checks the CPU path (gpu_speed_cpu_validation.*), no GPU figure")
            args.cpu = True

    if args.cpu:
        device = torch.device("cpu")
        torch.set_num_threads(1)  # validation only; spinning OpenMP threads on a shared CPU distort timings
    elif torch.cuda.is_available():
        device = torch.device("cuda")
    else:
        raise SystemExit("no CUDA device: run with --cpu to validate the script on a CPU")
    dtype = getattr(torch, args.dtype)
    config = AESFlockConfig(n_robots=args.n_robots)
    core = TorchCore(build_lattice(config), config, device=device, dtype=dtype)
    if args.quick:
        batches = [1, 64, 1024]
    elif device.type == "cpu":
        batches = [1, 256, 4096]
    else:
        batches = [1, 256, 4096, 16384, 65536]
    name = torch.cuda.get_device_name(device) if device.type == "cuda" else (platform.processor() or "cpu")
    meta = {
        "command": " ".join(["python", "benchmarks/gpu_speed.py"] + argv),
        "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "device": f"{device.type}: {name}", "cpu_count": str(os.cpu_count()), "torch": torch.__version__,
        "cuda": str(torch.version.cuda), "dtype": args.dtype, "n_robots": str(args.n_robots),
        "swarm_marl": swarm_marl.__version__,
    }
    print(meta, flush=True)
    error = check_parity(core, config)
    tolerance = 1e-4 if dtype == torch.float32 else 1e-9
    print(f"parity with the float64 numba core after 3 steps: max |dx| = {error:.2e} (tolerance {tolerance:g})")
    assert error < tolerance, error

    variants = {"eager": lambda state, gains: core.step(state, gains)}
    if args.compile:
        compiled = torch.compile(core.step, dynamic=False)
        variants["torch.compile"] = lambda state, gains: compiled(state, gains)
    rows = []
    with torch.no_grad():
        for variant, step_fn in variants.items():
            for batch in batches:
                try:
                    seconds, steps = time_batch(core, batch, args.seconds, step_fn)
                except torch.OutOfMemoryError:
                    print(f"  {variant:14s} B={batch:6d}: out of device memory, skipped")
                    torch.cuda.empty_cache()
                    continue
                rate = batch * args.n_robots / seconds
                rows.append({"variant": variant, "batch": batch, "n_robots": args.n_robots,
                             "ms_per_step": seconds * 1e3, "robot_steps_per_s": rate, "timed_steps": steps,
                             "device": meta["device"], "dtype": args.dtype})
                print(f"  {variant:14s} B={batch:6d}: {seconds * 1e3:9.3f} ms/step  {rate / 1e9:8.3f} G robot-steps/s",
                      flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    stem = "gpu_speed" if device.type == "cuda" else "gpu_speed_cpu_validation"
    with open(args.out / f"{stem}.csv", "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    lines = ["# Torch backend, batched", "", f"Command: `{meta['command']}`", "", "| | |", "|---|---|"]
    lines += [f"| {k} | {v} |" for k, v in meta.items() if k != "command"]
    lines += [f"| parity (3 steps, max abs dx vs float64 numba) | {error:.2e} |", "",
              "| variant | B | ms/step | robot-steps/s |", "|---|---:|---:|---:|"]
    lines += [f"| {r['variant']} | {r['batch']} | {r['ms_per_step']:.3f} | {r['robot_steps_per_s'] / 1e6:,.1f} M |"
              for r in rows]
    (args.out / f"{stem}.md").write_text("\n".join(lines) + "\n")
    print(f"wrote {args.out / stem}.csv and .md")


if __name__ == "__main__":
    main()

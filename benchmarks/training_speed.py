"""Training speed of the learning baselines, in environment steps per second, on the paper's task.

    python benchmarks/training_speed.py                    # every learner, default measurement
    python benchmarks/training_speed.py --learners ddpg trpo --repeats 3
    python benchmarks/training_speed.py --variants         # also the cadence / head variants below
    python benchmarks/training_speed.py --seed-batching    # seed groups S = 1, 2, 5, 10 vs SB3 -> results/performance/
    python benchmarks/training_speed.py --update-variants  # one DDPG update: gather+bmm vs vmap vs grouped conv -> .md

Each row trains one learner through the public API (``get_algorithm(name).train``) on the paper's
configuration (N = 100, 1000-step episodes; "ddpg" preset for DDPG and the decentralised learners,
"trpo" for TRPO) for a short run and times the steady state: from the first progress report after
``--skip`` steps (past DDPG's random warm-up and the first TRPO batch) to the end. The rate is
extrapolated to the learner's default budget (DDPG, PPO, TD3: 100 episodes; TRPO: 270). Wall-clock
and CPU (process) time are both reported: on a shared machine the wall rate falls with other
people's load while the CPU rate mostly does not, so the load average is printed too. With
``--repeats`` the best repeat is kept (the least disturbed one).

``--seed-batching`` times the seed-batched learners (``ddpg_batched``, ``td3_shared_batched``)
for groups of S = 1, 2, 5 and 10 seeds beside their SB3 counterparts (``ddpg``, ``td3_shared``,
one seed per process as the harness runs them), interleaved in one run so that the ratios see the
same load, the best of ``--repeats`` kept per row. Every row trains ``--batched-steps`` env steps
per seed with a 200-step warm-up (``learning_starts``; the per-step cost after it does not depend
on its length) and times steps 1000 to the end. It writes ``training_speed_raw.csv`` (every
repeat), ``training_speed.csv`` (the kept rows) and ``training_speed.md`` to ``--out``.

The ``bounds`` column is the fraction of action components the learner sent to the env that lay
exactly on 0 or 1 during the run (clipped Gaussian samples, or saturated tanh plus noise). The
``trpo_sb3_head`` variant is sb3-contrib's own Gaussian head (linear mean, log-std 0) for
comparison with the sigmoid mean and log-std log(0.2) that ``trpo`` uses.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import platform
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import torch

import swarm_marl
from swarm_marl import aes_flock_v0
from swarm_marl.algorithms import TrainingCallback, get_algorithm


@dataclass(frozen=True)
class Case:
    """One row: a learner, its hyperparameters and the measurement."""

    label: str
    name: str
    hyperparameters: dict
    preset: str
    steps: int
    skip: int


CASES = {
    "ddpg": Case("ddpg", "ddpg", {}, "ddpg", 4000, 1500),
    "trpo": Case("trpo", "trpo", {}, "trpo", 8192, 1024),
    "ppo_shared": Case("ppo_shared", "ppo_shared", {}, "ddpg", 2048, 256),
    "td3_shared": Case("td3_shared", "td3_shared", {}, "ddpg", 3200, 1200),
}
VARIANTS = {
    "ddpg_n_envs4": Case(
        "ddpg n_envs=4 gradient_steps=4", "ddpg", {"n_envs": 4, "gradient_steps": 4}, "ddpg", 3000, 1500
    ),
    "ddpg_train_freq4": Case(
        "ddpg train_freq=4 gradient_steps=4", "ddpg", {"train_freq": 4, "gradient_steps": 4}, "ddpg", 3000, 1500
    ),
    "ddpg_batch_norm": Case("ddpg batch_norm", "ddpg", {"batch_norm": True}, "ddpg", 3000, 1500),
    "ddpg_2threads": Case(
        "ddpg torch_threads=2", "ddpg", {"torch_threads": 2, "learning_starts": 900}, "ddpg", 1200, 1000
    ),
    "trpo_n_envs8": Case("trpo n_envs=8", "trpo", {"n_envs": 8}, "trpo", 12288, 2048),
    "trpo_sb3_head": Case(
        "trpo_sb3_head (linear mean, log-std 0)",
        "trpo",
        {"sigmoid_mean": False, "log_std_init": 0.0},
        "trpo",
        12288,
        2048,
    ),
}


class Timer(TrainingCallback):
    """Wall and CPU time at every progress report."""

    def __init__(self) -> None:
        self.marks: list[tuple[int, float, float]] = []

    def on_progress(self, env_steps: int, total_steps: int) -> None:
        self.marks.append((env_steps, time.perf_counter(), time.process_time()))

    def on_end(self, env_steps: int) -> None:
        self.marks.append((env_steps, time.perf_counter(), time.process_time()))

    def rates(self, skip: int) -> tuple[int, float, float]:
        start = next(mark for mark in self.marks if mark[0] >= skip)
        end = self.marks[-1]
        if end[0] <= start[0]:
            raise ValueError(f"nothing timed after {skip} steps: progress marks at {[m[0] for m in self.marks]}")
        steps = end[0] - start[0]
        return steps, steps / (end[1] - start[1]), steps / (end[2] - start[2])


def measure(case: Case) -> dict:
    algorithm = get_algorithm(case.name, **case.hyperparameters)
    options = {"n_robots": 100, "max_cycles": 1000, "preset": case.preset}
    if algorithm.setting == "centralised":
        factory = lambda: swarm_marl.AESFlockCentralisedEnv(**options)
    else:
        factory = lambda: aes_flock_v0.parallel_env(**options)
    timer = Timer()
    policy = algorithm.train(factory, case.steps, seed=0, callback=timer)
    steps, wall, cpu = timer.rates(case.skip)
    recorder = policy.model.env  # the EpisodeRecorder the learner trained through
    budget = type(algorithm).default_total_steps
    return {
        "learner": case.label,
        "setting": algorithm.setting,
        "measured_steps": steps,
        "wall_rate": wall,
        "cpu_rate": cpu,
        "budget": budget,
        "budget_minutes": budget / wall / 60,
        "bounds": recorder.bound_components / max(recorder.action_components, 1),
    }


def benchmark_rows(quick: bool = False) -> list[dict]:
    """Rows for ``benchmarks/speed.py``'s table: each learner's training env steps/s at N = 100.

    ``quick`` times a quarter of the usual steps (the warm-up skipped is unchanged).
    """
    rows = []
    for case in CASES.values():
        if quick:
            case = dataclasses.replace(case, steps=case.skip + max(256, (case.steps - case.skip) // 4))
        row = measure(case)
        rows.append({
            "case": f"training {row['learner']} ({row['setting']}) env steps/s",
            "steps_per_s": row["wall_rate"],
            "n_robots": 100,
            "batch": 1,
            "note": f"default budget {row['budget']} steps: {row['budget_minutes']:.1f} min at this rate",
        })
    return rows


# ------------------------------------------------------------------------- seed batching
OUT = Path(__file__).resolve().parent.parent / "results" / "performance"
#: (batched learner, its SB3 counterpart, preset)
BATCHED = {"ddpg": ("ddpg_batched", "ddpg", "ddpg"), "td3_shared": ("td3_shared_batched", "td3_shared", "ddpg")}
GROUP_SIZES = (1, 2, 5, 10)


def measure_group(name: str, preset: str, seeds: int, steps: int, skip: int = 1000) -> dict:
    """One row: ``name`` trained on ``seeds`` seeds at once (train_seeds) or, for seeds == 0, its SB3 ``train``."""
    options = {"n_robots": 100, "max_cycles": 1000, "preset": preset}
    if name.startswith("ddpg"):
        factory = lambda: swarm_marl.AESFlockCentralisedEnv(**options)
    else:
        factory = lambda: aes_flock_v0.parallel_env(**options)
    algorithm = get_algorithm(name, learning_starts=200)
    timer = Timer()
    start = (time.perf_counter(), time.process_time())
    if seeds == 0:
        algorithm.train(factory, steps, seed=0, callback=timer)
    else:
        algorithm.train_seeds(factory, steps, list(range(seeds)), [timer] + [None] * (seeds - 1))
    total = time.perf_counter() - start[0]
    timed, wall, cpu = timer.rates(skip)
    group = max(seeds, 1)
    return {
        "learner": name, "implementation": "sb3" if seeds == 0 else "seed-batched", "group_size": group,
        "steps_per_seed": steps, "timed_steps": timed,
        "group_ms_per_step_wall": 1e3 / wall, "group_ms_per_step_cpu": 1e3 / cpu,
        "seed_steps_per_s_wall": wall * group, "seed_steps_per_s_cpu": cpu * group,
        "run_seconds_wall": total, "load_1min": os.getloadavg()[0],
    }


def seed_batching(repeats: int, steps: int, learners: list[str], out: Path) -> pd.DataFrame:
    rows = []
    for repeat in range(repeats):
        for learner in learners:
            batched, sb3, preset = BATCHED[learner]
            for seeds in (0, *GROUP_SIZES):  # interleaved: every config of a learner under the same load
                row = measure_group(sb3 if seeds == 0 else batched, preset, seeds, steps)
                row["repeat"] = repeat
                rows.append(row)
                print(f"  {row['learner']:>20} S={row['group_size']:>2} ({row['implementation']}): "
                      f"{row['group_ms_per_step_wall']:.2f} ms per group step, "
                      f"{row['seed_steps_per_s_wall']:.0f} seed steps/s, load {row['load_1min']:.2f}", flush=True)
    raw = pd.DataFrame(rows)
    out.mkdir(parents=True, exist_ok=True)
    raw.to_csv(out / "training_speed_raw.csv", index=False)
    return summarise(raw, out)


def summarise(raw: pd.DataFrame, out: Path) -> pd.DataFrame:
    """The kept rows (best repeat per learner and S) with the derived columns; writes training_speed.csv."""
    best = (raw.sort_values("group_ms_per_step_wall").groupby(["learner", "group_size"], sort=False).head(1)
            .sort_values(["learner", "group_size"]).reset_index(drop=True))
    family = {v[0]: k for k, v in BATCHED.items()} | {v[1]: k for k, v in BATCHED.items()}
    best["family"] = best["learner"].map(family)
    one = best[(best.implementation == "seed-batched") & (best.group_size == 1)].set_index("family")
    ref = best[best.implementation == "sb3"].set_index("family")
    best["wall_vs_one_seed"] = best["group_ms_per_step_wall"] / best["family"].map(one["group_ms_per_step_wall"])
    best["per_seed_speedup_vs_sb3"] = best["seed_steps_per_s_wall"] / best["family"].map(ref["seed_steps_per_s_wall"])
    # a 5-seed sweep: SB3 as 5 runs in turn, batched as ceil(5 / S) groups (S > 5 would train extra seeds)
    groups = np.where(best["implementation"] == "sb3", 5, np.ceil(5 / best["group_size"]))
    best["five_seed_paper_sweep_min"] = np.where(best["group_size"] <= 5,
                                                 groups * 100_000 * best["group_ms_per_step_wall"] / 6e4, np.nan)
    best.to_csv(out / "training_speed.csv", index=False)
    return best


def write_markdown(best: pd.DataFrame, out: Path, header: list[str]) -> None:
    lines = ["# Training speed of seed groups (`python benchmarks/training_speed.py --seed-batching`)", "", *header, "",
             ("| learner | implementation | seeds S | ms per group step | seed steps/s | vs 1 seed (wall) | "
              "per-seed speed-up vs SB3 | 5-seed paper sweep (min) |"),
             "|---|---|---:|---:|---:|---:|---:|---:|"]
    for r in best.itertuples():
        lines.append(f"| {r.learner} | {r.implementation} | {r.group_size} | {r.group_ms_per_step_wall:.2f} | "
                     f"{r.seed_steps_per_s_wall:.0f} | {r.wall_vs_one_seed:.2f}x | {r.per_seed_speedup_vs_sb3:.2f}x | "
                     f"{'-' if np.isnan(r.five_seed_paper_sweep_min) else f'{r.five_seed_paper_sweep_min:.0f}'} |")
    lines += ["", ("ms per group step: wall-clock of one env step of all S seeds (env, action selection, one "
                   "gradient step per seed), learning phase. 5-seed paper sweep: 100k steps per seed, SB3 as 5 runs "
                   "one after the other, seed-batched as ceil(5 / S) groups, training only, at these rates."), ""]
    (out / "training_speed.md").write_text("\n".join(lines))


def update_variants(repeats: int = 200) -> list[str]:
    """One DDPG update of S seeds (paper networks, batch 32): the package's gather + bmm, torch.func.vmap
    over functional_call of nn modules, grouped convolutions + bmm. Returns Markdown lines."""
    from torch import nn
    from torch.func import functional_call, stack_module_state, vmap

    from swarm_marl.algorithms.ddpg.batched import BatchedDDPG

    torch.set_num_threads(1)
    learner = BatchedDDPG()

    def batch(seeds: int) -> dict:
        g = torch.Generator().manual_seed(0)
        return {"obs": torch.randn(seeds, 32, 300, generator=g), "next_obs": torch.randn(seeds, 32, 300, generator=g),
                "action": torch.rand(seeds, 32, 3, generator=g) * 2 - 1, "reward": torch.randn(seeds, 32, 1, generator=g),
                "terminated": torch.zeros(seeds, 32, 1)}

    def timed(update) -> float:
        """CPU ms per update (process time: less disturbed by other jobs than wall-clock), best of 3."""
        for _ in range(10):
            update()
        best = float("inf")
        for _ in range(3):
            start = time.process_time()
            for _ in range(repeats // 3):
                update()
            best = min(best, 1e3 * (time.process_time() - start) / (repeats // 3))
        return best

    def module_update(seeds: int, grouped: bool):
        cnn = lambda: nn.Sequential(nn.Conv2d(3, 8, 3), nn.ReLU(), nn.Conv2d(8, 8, 2), nn.ReLU(), nn.Flatten())
        head = lambda extra, out: nn.Sequential(nn.Linear(392 + extra, 200), nn.ReLU(), nn.Linear(200, 200), nn.ReLU(),
                                                nn.Linear(200, out))

        class Net(nn.Module):
            def __init__(self, extra: int, out: int) -> None:
                super().__init__()
                self.cnn, self.mlp = cnn(), head(extra, out)

            def forward(self, x, a=None):
                h = self.cnn(x)
                return self.mlp(h if a is None else torch.cat([h, a], -1))

        actors, critics = [Net(0, 3) for _ in range(seeds)], [Net(3, 1) for _ in range(seeds)]
        ap, _ = stack_module_state(actors)
        cp, _ = stack_module_state(critics)
        atp = {k: v.detach().clone() for k, v in ap.items()}
        ctp = {k: v.detach().clone() for k, v in cp.items()}
        base_a, base_c = Net(0, 3).to("meta"), Net(3, 1).to("meta")
        if grouped:  # seeds as convolution groups, Linear layers as bmm
            def net(p, x, a=None):
                s, n = x.shape[:2]
                h = x.transpose(0, 1).reshape(n, s * 3, 10, 10)
                h = torch.relu(torch.conv2d(h, p["cnn.0.weight"].reshape(s * 8, 3, 3, 3), p["cnn.0.bias"].reshape(-1), groups=s))
                h = torch.relu(torch.conv2d(h, p["cnn.2.weight"].reshape(s * 8, 8, 2, 2), p["cnn.2.bias"].reshape(-1), groups=s))
                h = h.reshape(n, s, 392).transpose(0, 1)
                if a is not None:
                    h = torch.cat([h, a], -1)
                for k in (0, 2, 4):
                    h = torch.baddbmm(p[f"mlp.{k}.bias"].unsqueeze(1), h, p[f"mlp.{k}.weight"].transpose(1, 2))
                    h = torch.relu(h) if k < 4 else h
                return h
            fa = lambda p, x: torch.tanh(net(p, x))
            fc = net
        else:
            fa = vmap(lambda p, x: torch.tanh(functional_call(base_a, p, (x,))))
            fc = vmap(lambda p, x, a: functional_call(base_c, p, (x, a)))
        aopt = torch.optim.SGD(list(ap.values()), lr=1e-3, momentum=0.5, foreach=True)
        copt = torch.optim.SGD(list(cp.values()), lr=1e-3, momentum=0.5, foreach=True)
        b = batch(seeds)
        obs, nobs = b["obs"].view(seeds, 32, 3, 10, 10), b["next_obs"].view(seeds, 32, 3, 10, 10)

        def update():
            with torch.no_grad():
                tq = b["reward"] + 0.99 * fc(ctp, nobs, fa(atp, nobs))
            loss = ((fc(cp, obs, b["action"]) - tq) ** 2).mean(dim=(1, 2)).sum()
            copt.zero_grad()
            loss.backward()
            copt.step()
            aloss = -fc({k: v.detach() for k, v in cp.items()}, obs, fa(ap, obs)).mean(dim=(1, 2)).sum()
            aopt.zero_grad()
            aloss.backward()
            aopt.step()
            with torch.no_grad():
                torch._foreach_lerp_(list(ctp.values()), list(cp.values()), 0.001)
                torch._foreach_lerp_(list(atp.values()), list(ap.values()), 0.001)
        return update

    lines = ["| seeds S | gather + bmm (ddpg_batched), CPU ms | vmap(functional_call), CPU ms | grouped conv + bmm, CPU ms |",
             "|---:|---:|---:|---:|"]
    for seeds in (1, 5, 10):
        state = learner.init_state(learner.nets((3, 10, 10)), list(range(seeds)))
        b = batch(seeds)
        ours = timed(lambda state=state, b=b: learner.update(state, b))
        vm, gr = timed(module_update(seeds, False)), timed(module_update(seeds, True))
        lines.append(f"| {seeds} | {ours:.2f} | {vm:.2f} | {gr:.2f} |")
        print(lines[-1], flush=True)
    return lines


def _uptime() -> str:
    try:
        return subprocess.run(["uptime"], capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "uptime unavailable"


def _commit() -> str:
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=True,
                              cwd=Path(__file__).parent).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--learners", nargs="+", default=list(CASES), choices=list(CASES) + list(VARIANTS))
    parser.add_argument(
        "--variants", action="store_true", help="also measure the variants (cadence, batch norm, threads, TRPO head)"
    )
    parser.add_argument("--repeats", type=int, default=1, help="keep the best of this many runs per row")
    parser.add_argument("--seed-batching", action="store_true",
                        help="time seed groups S = 1, 2, 5, 10 of the batched learners beside SB3; write to --out")
    parser.add_argument("--batched-learners", nargs="+", default=list(BATCHED), choices=list(BATCHED))
    parser.add_argument("--batched-steps", type=int, default=2000, help="env steps per seed of each --seed-batching row")
    parser.add_argument("--update-variants", action="store_true",
                        help="time one DDPG update three ways (gather + bmm, vmap, grouped conv); with --seed-batching "
                             "the table goes into training_speed.md")
    parser.add_argument("--out", type=Path, default=OUT)
    parser.add_argument("--summarise", type=Path, metavar="RAW_CSV",
                        help="rebuild training_speed.csv and .md in --out from a training_speed_raw.csv (header from "
                             "the existing .md), measuring nothing")
    args = parser.parse_args()
    if args.summarise:
        old = (args.out / "training_speed.md").read_text().split("\n| learner |")[0].splitlines()[2:]
        write_markdown(summarise(pd.read_csv(args.summarise), args.out), args.out, [line for line in old])
        print((args.out / "training_speed.md").read_text())
        return
    if args.seed_batching or args.update_variants:
        torch.set_num_threads(1)
        header = [(f"Machine: {platform.processor() or platform.machine()}, {os.cpu_count()} logical CPUs (shared "
                   f"with other jobs), torch {torch.__version__} on 1 thread, swarm_marl {swarm_marl.__version__} "
                   f"(commit {_commit()}); N = 100, 1000-step episodes, \"ddpg\" preset."),
                  f"Load at start: `{_uptime()}`."]
        print("\n".join(header), flush=True)
        variants = update_variants() if args.update_variants else []
        if variants and not args.seed_batching:
            args.out.mkdir(parents=True, exist_ok=True)
            (args.out / "training_speed_update_variants.md").write_text("\n".join([
                "# One DDPG update of S seeds, three ways (`python benchmarks/training_speed.py --update-variants`)",
                "", *header, "", "Paper networks, batch 32, one torch thread; CPU ms per update, best of 3 blocks.",
                "", *variants, ""]))
        if args.seed_batching:
            best = seed_batching(args.repeats, args.batched_steps, args.batched_learners, args.out)
            header.append(f"Load at end: `{_uptime()}`. Best of {args.repeats} repeat(s) per row, repeats interleaved; "
                          f"`--batched-steps {args.batched_steps}`.")
            if variants:
                header += ["", "One DDPG update of S seeds (paper networks, batch 32, `--update-variants`):", "",
                           *variants]
            write_markdown(best, args.out, header)
            print((args.out / "training_speed.md").read_text())
        return
    names = list(args.learners) + (list(VARIANTS) if args.variants else [])
    load_before = os.getloadavg()
    print(
        f"# machine: {platform.processor() or platform.machine()}, {os.cpu_count()} logical CPUs, torch {torch.__version__}"
    )
    print(
        f"# load average at start: {load_before[0]:.2f} (1 min), {load_before[1]:.2f} (5 min); the machine is shared\n"
    )
    header = "| learner | setting | steps timed | steps/s (wall) | steps/s (CPU) | default budget | minutes at wall rate | on bounds |"
    print(header)
    print("|---|---|---:|---:|---:|---:|---:|---:|")
    for name in names:
        case = CASES.get(name) or VARIANTS[name]
        rows = [measure(case) for _ in range(max(1, args.repeats))]
        row = max(rows, key=lambda r: r["wall_rate"])
        print(
            f"| {row['learner']} | {row['setting']} | {row['measured_steps']} | {row['wall_rate']:.0f} | {row['cpu_rate']:.0f} | "
            f"{row['budget']} | {row['budget_minutes']:.1f} | {row['bounds']:.1%} |",
            flush=True,
        )
    load_after = os.getloadavg()
    print(f"\n# load average at end: {load_after[0]:.2f} (1 min), {load_after[1]:.2f} (5 min)")


if __name__ == "__main__":
    main()

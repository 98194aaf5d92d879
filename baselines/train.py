"""Train any registered algorithm on any task, as one readable script (CleanRL style).

    python baselines/train.py --algorithm ddpg                            # the paper's setup: task v0, N=100
    python baselines/train.py --algorithm td3_shared --task v1 --total-steps 2000 --n-robots 25 --max-cycles 200
    python baselines/train.py --algorithm trpo --env sensing_noise=0.1    # any env option
    python baselines/train.py --algorithm ppo_shared --help               # every flag, with the algorithm's own

Flow: find the algorithm by name in the registry (an entry-point name, "package.module:Name" or
"file.py:Name", as everywhere in swarm_marl) -> build the env factory of its setting for the task ->
train through the plug-in API, which is what the benchmark harness does too -> evaluate the
deterministic policy with :func:`swarm_marl.rollout.run_episode` on held-out initial states -> save
the policy, the learning curve and the evaluation under ``--output-dir``.

Flags: this script's ``Args`` below, then every field of the algorithm's hyperparameter dataclass
(``--momentum``, ``--batch-norm/--no-batch-norm``, ``--hidden 64 64``, ...), each field's docstring
as its help (tyro does this in CleanRL; it is not a dependency here).

Seeds: ``--seed`` seeds the learner (torch, numpy and Python's ``random`` for the SB3 learners) and,
through ``swarm_marl.seeding.training_seeds``, the training envs (all >= 2**31). The evaluation
seeds ``--eval-seed + k`` lie below 2**31, so they are never training states.
"""

from __future__ import annotations

import argparse
import ast
import csv
import dataclasses
import inspect
import itertools
import json
import sys
import time
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, get_args, get_origin

from swarm_marl.algorithms import (
    EpisodeRecord,
    TrainingCallback,
    get_algorithm,
    policy_env_options,
    resolve_algorithm_class,
)
from swarm_marl.rollout import make_env, run_episode
from swarm_marl.tasks import TASKS


@dataclass
class Args:
    algorithm: str = "ddpg"
    """the algorithm: a registered name (swarm_marl.algorithms.list_algorithms()) or "package.module:Name\""""
    task: str = "v0"
    """the task version (swarm_marl.tasks.TASKS)"""
    seed: int = 0
    """seed of the run (the learner, and the training envs' seeds derived from it)"""
    total_steps: int | None = None
    """training budget in environment steps (control steps of the swarm); None: the algorithm's own"""
    n_robots: int = 100
    """number of robots N"""
    max_cycles: int = 1000
    """control steps per episode"""
    preset: str | None = None
    """action bounds and reward weights, one of the task's presets; None: the task's own"""
    env: list[str] = field(default_factory=list)
    """further env options as KEY=VALUE (Python literals, else strings), e.g. --env sensing_noise=0.1"""
    eval_seed: int = 1_000_000
    """first held-out evaluation seed (below 2**31, so never a training seed)"""
    eval_episodes: int = 3
    """evaluation episodes, seeds eval_seed, eval_seed + 1, ..."""
    output_dir: str | None = None
    """where the policy, learning_curve.csv and evaluation.json are written; None: runs/baselines/<algorithm>_<task>"""
    print_every: int = 1
    """print every n-th training episode"""


def main(argv: list[str] | None = None) -> dict[str, Any]:
    args, hyperparameters = parse_args(argv)
    algorithm = get_algorithm(args.algorithm, **hyperparameters)
    env_options = {"task": args.task, "n_robots": args.n_robots, "max_cycles": args.max_cycles,
                   **({} if args.preset is None else {"preset": args.preset}), **env_assignments(args.env)}

    # 1. The env factory: the learners build their (vectorised) training envs from its options.
    def make_training_env() -> Any:
        return make_env(algorithm.setting, env_options)

    # 2. Train through the plug-in API.
    total_steps = args.total_steps if args.total_steps is not None else algorithm_budget(algorithm)
    callback = PrintingCallback(args.print_every)
    policy = algorithm.train(make_training_env, total_steps, args.seed, callback)

    # 3. Evaluate the deterministic policy on held-out initial states, in the env it acts in
    #    (the training env's options, plus the env overrides a policy at model level declares).
    eval_options = policy_env_options(policy, env_options)
    results = [run_episode(policy, eval_options, seed=args.eval_seed + k).metrics for k in range(args.eval_episodes)]
    for k, metrics in enumerate(results):
        print(f"eval seed {args.eval_seed + k}: return {metrics['return']:.3f}  final psi {metrics['final_polarisation']:.3f}  "
              f"final F {metrics['final_mean_force']:.4f}  F(k=1) {metrics['final_mean_force_unit']:.4f}", flush=True)

    # 4. Save: the policy (policy.json + its own files, no pickle), the curve, the evaluation.
    output = Path(args.output_dir or f"runs/baselines/{args.algorithm.replace(':', '_')}_{args.task}")
    policy.save(output / "policy")
    write_learning_curve(callback.records, output / "learning_curve.csv")
    summary = {
        "command": " ".join([Path(sys.executable).name, *sys.argv]),
        "args": dataclasses.asdict(args),
        "total_steps": total_steps,
        "hyperparameters": dataclasses.asdict(algorithm) if dataclasses.is_dataclass(algorithm) else hyperparameters,
        "env_options": env_options,
        "evaluation": results,
    }
    (output / "evaluation.json").write_text(json.dumps(summary, indent=2, default=float) + "\n")
    print(f"saved to {output}", flush=True)
    return summary


def algorithm_budget(algorithm: Any) -> int:
    """The algorithm's own default budget (``default_total_steps``); a script run needs one."""
    budget = getattr(algorithm, "default_total_steps", None)
    if budget is None:
        raise SystemExit(f"{type(algorithm).__name__} has no default_total_steps: give --total-steps")
    return int(budget)


# ------------------------------------------------------------------------------- flags
def parse_args(argv: list[str] | None = None) -> tuple[Args, dict[str, Any]]:
    """This script's ``Args`` and the algorithm's hyperparameters (only those given on the command line)."""
    argv = sys.argv[1:] if argv is None else list(argv)
    # The algorithm decides which hyperparameter flags exist, so it is read first.
    first = argparse.ArgumentParser(add_help=False)
    first.add_argument("--algorithm", default=Args.algorithm)
    spec = first.parse_known_args(argv)[0].algorithm
    algorithm_class = resolve_algorithm_class(spec)

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0],
                                     formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    script = parser.add_argument_group("script (Args)")
    for item in dataclasses.fields(Args):
        add_field(script, item, typing.get_type_hints(Args)[item.name], field_docs(Args).get(item.name, ""),
                  choices=tuple(TASKS) if item.name == "task" else None)
    own: list[str] = []
    if dataclasses.is_dataclass(algorithm_class):
        group = parser.add_argument_group(f"algorithm hyperparameters ({algorithm_class.__name__})")
        hints, docs = typing.get_type_hints(algorithm_class), field_docs(algorithm_class)
        for item in dataclasses.fields(algorithm_class):
            add_field(group, item, hints[item.name], docs.get(item.name, ""), suppress_default=True)
            own.append(item.name)
    values = vars(parser.parse_args(argv))
    args = Args(**{item.name: values[item.name] for item in dataclasses.fields(Args)})
    # Only the flags given: the algorithm's own defaults stay its own (and its policy.json says them).
    return args, {name: values[name] for name in own if name in values}


def field_docs(cls: type) -> dict[str, str]:
    """The docstring written under each field of a dataclass and of its dataclass bases (CleanRL's ``Args``
    convention)."""
    docs: dict[str, str] = {}
    for klass in reversed([k for k in cls.__mro__ if dataclasses.is_dataclass(k)]):
        try:
            tree = ast.parse(inspect.getsource(klass).lstrip())
        except (OSError, TypeError):
            continue
        body = tree.body[0].body if tree.body and isinstance(tree.body[0], ast.ClassDef) else []
        for node, following in itertools.pairwise(body):
            if (isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name)
                    and isinstance(following, ast.Expr) and isinstance(following.value, ast.Constant)
                    and isinstance(following.value.value, str)):
                docs[node.target.id] = " ".join(following.value.value.split())
    return docs


def add_field(parser: Any, item: dataclasses.Field, annotation: Any, help_text: str, suppress_default: bool = False,
              choices: tuple[str, ...] | None = None) -> None:
    """One flag for a dataclass field: booleans as --x/--no-x, tuples as lists, lists as a repeatable flag,
    Literals (or ``choices``) as choices."""
    flag = "--" + item.name.replace("_", "-")
    default: Any = argparse.SUPPRESS if suppress_default else item.default
    if suppress_default and item.default is not dataclasses.MISSING:
        help_text = f"{help_text} (default: {item.default!r})"
    origin, options = get_origin(annotation), get_args(annotation)
    if origin in (typing.Union, getattr(__import__("types"), "UnionType", None)):
        annotation = next(a for a in options if a is not type(None))
        origin, options = get_origin(annotation), get_args(annotation)
    if annotation is bool:
        parser.add_argument(flag, dest=item.name, action=argparse.BooleanOptionalAction, default=default, help=help_text)
    elif origin is list:  # a repeatable flag
        parser.add_argument(flag, dest=item.name, type=options[0], action="append", help=help_text,
                            default=argparse.SUPPRESS if suppress_default else [])
    elif origin is tuple:
        parser.add_argument(flag, dest=item.name, type=options[0], nargs="+", default=default, help=help_text)
    elif origin is Literal:
        parser.add_argument(flag, dest=item.name, type=type(options[0]), choices=options, default=default, help=help_text)
    else:
        parser.add_argument(flag, dest=item.name, type=annotation, choices=choices, default=default, help=help_text)


def env_assignments(values: list[str]) -> dict[str, Any]:
    """``KEY=VALUE`` flags as env options: the value as a Python literal, else as a string."""
    options: dict[str, Any] = {}
    for text in values:
        key, sep, value = text.partition("=")
        if not sep or not key:
            raise SystemExit(f"--env {text!r} is invalid: expected KEY=VALUE")
        try:
            options[key] = ast.literal_eval(value)
        except (ValueError, SyntaxError):
            options[key] = value
    return options


# ----------------------------------------------------------------------- output
class PrintingCallback(TrainingCallback):
    """Prints one line per finished training episode and keeps the records for the CSV."""

    def __init__(self, every: int = 1) -> None:
        self.every = max(1, int(every))
        self.records: list[EpisodeRecord] = []
        self.start = time.monotonic()

    def on_start(self, total_steps: int) -> None:
        print(f"training for {total_steps} environment steps", flush=True)
        self.start = time.monotonic()

    def on_episode(self, record: EpisodeRecord) -> None:
        self.records.append(record)
        if record.episode % self.every == 0:
            rate = record.env_steps / max(time.monotonic() - self.start, 1e-9)
            print(f"episode {record.episode:4d}  steps {record.env_steps:8d}  return {record.episode_return:9.3f}  "
                  f"mean F {record.mean_force:7.4f}  final psi {record.final_polarisation:5.3f}  ({rate:.0f} steps/s)",
                  flush=True)

    def on_end(self, env_steps: int) -> None:
        elapsed = time.monotonic() - self.start
        print(f"trained {env_steps} environment steps in {elapsed:.1f} s ({env_steps / max(elapsed, 1e-9):.0f} steps/s)",
              flush=True)


def write_learning_curve(records: list[EpisodeRecord], file: Path) -> None:
    """The training episodes as a CSV, one row per episode (the EpisodeRecord fields)."""
    file.parent.mkdir(parents=True, exist_ok=True)
    columns = [item.name for item in dataclasses.fields(EpisodeRecord)]
    with open(file, "w", newline="") as stream:
        writer = csv.writer(stream)
        writer.writerow(columns)
        for record in records:
            writer.writerow([getattr(record, column) for column in columns])


if __name__ == "__main__":
    main()

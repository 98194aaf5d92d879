"""The small shared part of the baseline scripts: flags from dataclass fields, a printing callback.

``parse_args(Args, PaperDDPG)`` builds one ``argparse`` parser from the fields of the script's own
``Args`` dataclass and of the algorithm's hyperparameter dataclass (``--total-steps``,
``--momentum``, ``--batch-norm/--no-batch-norm``, ``--channels 8 8``, ...), with each field's
docstring as its help, and returns an ``Args`` instance and the algorithm built from the rest.
(tyro does this in CleanRL; it is not a dependency here.)
"""

from __future__ import annotations

import argparse
import ast
import csv
import dataclasses
import inspect
import itertools
import sys
import time
import typing
from pathlib import Path
from typing import Any, Literal, TypeVar, get_args, get_origin

from swarm_marl.algorithms import EpisodeRecord, TrainingCallback

T = TypeVar("T")
A = TypeVar("A")


def field_docs(cls: type) -> dict[str, str]:
    """The docstring written under each field of a dataclass (the CleanRL ``Args`` convention)."""
    try:
        tree = ast.parse(inspect.getsource(cls).lstrip())
    except (OSError, TypeError):
        return {}
    docs: dict[str, str] = {}
    body = tree.body[0].body if tree.body and isinstance(tree.body[0], ast.ClassDef) else []
    for node, following in itertools.pairwise(body):
        is_field = isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name)
        is_doc = isinstance(following, ast.Expr) and isinstance(following.value, ast.Constant)
        if is_field and is_doc and isinstance(following.value.value, str):
            docs[node.target.id] = " ".join(following.value.value.split())
    return docs


def _add_field(parser: argparse.ArgumentParser, field: dataclasses.Field, annotation: Any, help_text: str) -> None:
    flag = "--" + field.name.replace("_", "-")
    default = field.default
    origin = get_origin(annotation)
    text = help_text
    if annotation is bool:
        parser.add_argument(flag, dest=field.name, action=argparse.BooleanOptionalAction, default=default, help=text)
    elif origin is tuple:
        element = get_args(annotation)[0]
        parser.add_argument(flag, dest=field.name, type=element, nargs="+", default=default, help=text)
    elif origin is Literal:
        choices = get_args(annotation)
        parser.add_argument(flag, dest=field.name, type=type(choices[0]), choices=choices, default=default, help=text)
    elif origin in (typing.Union, getattr(__import__("types"), "UnionType", None)):
        inner = next(a for a in get_args(annotation) if a is not type(None))
        parser.add_argument(flag, dest=field.name, type=inner, default=default, help=text)
    else:
        parser.add_argument(flag, dest=field.name, type=annotation, default=default, help=text)


def parse_args(
    args_class: type[T], algorithm_class: type[A], argv: list[str] | None = None, description: str = ""
) -> tuple[T, A]:
    """Parse the script's flags into (``args_class`` instance, ``algorithm_class`` instance)."""
    parser = argparse.ArgumentParser(description=description, formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    groups = {"script": args_class, "algorithm hyperparameters": algorithm_class}
    names: dict[type, list[str]] = {}
    for title, cls in groups.items():
        group = parser.add_argument_group(f"{title} ({cls.__name__})")
        hints = typing.get_type_hints(cls)
        docs = field_docs(cls)
        names[cls] = []
        for field in dataclasses.fields(cls):
            _add_field(group, field, hints[field.name], docs.get(field.name, ""))
            names[cls].append(field.name)
    values = vars(parser.parse_args(argv))
    script = args_class(**{name: values[name] for name in names[args_class]})
    algorithm = algorithm_class(**{name: values[name] for name in names[algorithm_class]})
    return script, algorithm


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
            print(
                f"episode {record.episode:4d}  steps {record.env_steps:8d}  return {record.episode_return:9.3f}  "
                f"mean F {record.mean_force:7.4f}  final psi {record.final_polarisation:5.3f}  ({rate:.0f} steps/s)",
                flush=True,
            )

    def on_end(self, env_steps: int) -> None:
        elapsed = time.monotonic() - self.start
        print(
            f"trained {env_steps} environment steps in {elapsed:.1f} s ({env_steps / max(elapsed, 1e-9):.0f} steps/s)",
            flush=True,
        )


def write_learning_curve(records: list[EpisodeRecord], file: Path) -> None:
    """The training episodes as a CSV, one row per episode (the EpisodeRecord fields)."""
    file.parent.mkdir(parents=True, exist_ok=True)
    columns = [field.name for field in dataclasses.fields(EpisodeRecord)]
    with open(file, "w", newline="") as stream:
        writer = csv.writer(stream)
        writer.writerow(columns)
        for record in records:
            writer.writerow([getattr(record, column) for column in columns])


def command_line() -> str:
    """The command that ran this script, for the run's record."""
    return " ".join([Path(sys.executable).name, *sys.argv])


def evaluate_and_save(policy: Any, algorithm: Any, args: Any, env_options: dict[str, Any], records: list[EpisodeRecord]) -> dict:
    """Steps 3 and 4 of every baseline script: evaluate on held-out seeds, print, save everything.

    The deterministic policy runs ``args.eval_episodes`` episodes from ``reset(seed=args.eval_seed + k)``
    with :func:`swarm_marl.rollout.run_episode`; then ``args.output_dir`` receives the policy
    (policy.json + weights.pt, no pickle), learning_curve.csv and evaluation.json (the command, the
    args, the hyperparameters, the env options and the evaluation metrics).
    """
    import json

    from swarm_marl.rollout import run_episode

    output = Path(args.output_dir)
    results = [run_episode(policy, env_options, seed=args.eval_seed + k).metrics for k in range(args.eval_episodes)]
    for k, metrics in enumerate(results):
        print(
            f"eval seed {args.eval_seed + k}: return {metrics['return']:.3f}  final psi {metrics['final_polarisation']:.3f}  "
            f"final F {metrics['final_mean_force']:.4f}  F(k=1) {metrics['final_mean_force_unit']:.4f}",
            flush=True,
        )
    policy.save(output / "policy")
    write_learning_curve(records, output / "learning_curve.csv")
    summary = {
        "command": command_line(),
        "args": dataclasses.asdict(args),
        "hyperparameters": dataclasses.asdict(algorithm),
        "env_options": env_options,
        "evaluation": results,
    }
    (output / "evaluation.json").write_text(json.dumps(summary, indent=2, default=float) + "\n")
    print(f"saved to {output}", flush=True)
    return summary

"""The ``swarm-marl`` command line (also ``python -m swarm_marl``).

Subcommands:

* ``bench SUITE``: run a built-in suite (``bench --list``) or a suite file, resumably,
  into ``runs/<suite>/`` (``--results DIR``: ``DIR/<suite>/``; the committed reference results are
  ``--results results``), then write its tables and plots and print where they are.
* ``eval POLICY_DIR``: evaluate a saved policy on the held-out protocol.
* ``report TARGET``: rebuild the tables and plots of a results folder from its finished runs.
* ``compare FOLDER``: a results folder's numbers beside the committed ones (``results/<suite>``),
  with a verdict per row: exact, within the committed interval, or outside (see
  :mod:`swarm_marl.benchmark.compare`).
* ``render``: write a GIF or MP4 of one episode of a saved policy or of an algorithm's policy
  (fixed gains by default).

Exit status: 0 on success (``compare``: whatever its verdicts); 1 when a run failed (the others are kept; rerun to retry), when
``report`` found damaged runs (it then writes nothing), or for a file system error (disk full, a
read-only folder); 2 for a usage or configuration error. Errors are one line naming the file or
option (``SWARM_MARL_TRACEBACK=1`` shows the traceback).

Trust: ``eval`` and ``render`` import the algorithm a saved policy's ``policy.json`` names, and
``bench`` (``--dry-run`` included) the algorithms a suite file names and those of the policies
lent by ``reuse_training_from``, only when it is a registered entry point or bundled with
swarm_marl; other code needs ``--trust-code`` (see :func:`swarm_marl.algorithms.load_policy` and
:func:`swarm_marl.benchmark.suites.load_suite`).
"""

from __future__ import annotations

import argparse
import functools
import os
import pickle
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

EXAMPLES = """
examples:
  swarm-marl bench quick --jobs 2                 # a few minutes; writes runs/quick/
  swarm-marl compare runs/quick                   # your numbers beside the committed results/quick/
  swarm-marl bench quick --results results        # regenerate the committed reference results
  swarm-marl bench paper --jobs 2 --max-runs 4    # a long suite, a piece at a time (rerun to resume)
  swarm-marl bench paper --only seed=0 --only algorithm=ddpg,trpo
  swarm-marl bench my_suite.toml --set eval_episodes=3 --set env.max_cycles=200
  swarm-marl bench quick --executor ray --jobs 2  # the same sweep as Ray tasks
  swarm-marl report runs/quick
  swarm-marl eval results/quick/runs/ppo_shared/n16/seed_0/policy --env n_robots=36
  swarm-marl render --algorithm fixed_gains -o hand_tuned.gif
"""


TRUST_HELP = (
    "import the algorithm the policy's policy.json names even when it is neither a registered entry point "
    "nor bundled with swarm_marl (that runs its code: only for policies from a source you trust)"
)


def _assignments(values: Sequence[str] | None) -> list[tuple[str, Any]]:
    from swarm_marl.benchmark.suites import parse_assignment

    return [parse_assignment(value) for value in values or ()]


def _only(values: Sequence[str] | None) -> dict[str, list[str]]:
    only: dict[str, list[str]] = {}
    for text in values or ():
        key, sep, value = text.partition("=")
        if not sep or not key or not value:
            raise ValueError(f"--only {text!r} is invalid: expected KEY=VALUE[,VALUE...], e.g. seed=0,1")
        only.setdefault(key.strip(), []).extend(v.strip() for v in value.split(",") if v.strip())
    return only


def _int_list(text: str) -> list[int]:
    parts = [part.strip() for part in text.split(",")]
    try:
        if not all(parts):
            raise ValueError(text)
        return [int(part) for part in parts]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r} is invalid: expected comma-separated integers, e.g. 0,1,2"
        ) from None


def _int_at_least(low: int) -> Any:
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = low - 1
        if value < low:
            raise argparse.ArgumentTypeError(f"{text!r} is invalid: expected an integer >= {low}")
        return value

    return parse


# ----------------------------------------------------------------------------- bench
#: Flags of ``bench`` passed to :func:`~swarm_marl.benchmark.sweep.run_sweep` under the same name.
SWEEP_FLAGS = ("name", "jobs", "executor", "ray_address", "force", "seeds", "max_runs", "quiet")


def _bench(args: argparse.Namespace) -> int:
    from swarm_marl.benchmark.suites import BUILTIN_SUITES, load_suite
    from swarm_marl.benchmark.sweep import run_sweep

    if args.list:
        for name, data in BUILTIN_SUITES.items():
            print(f"{name}: {data.get('description', '')}\n")
        return 0
    if args.suite is None:
        raise ValueError("bench needs a SUITE: a built-in name (quick, paper, generalisation) or a .toml/.yaml file")
    overrides = _assignments(args.set)
    if args.eval_episodes is not None:
        overrides.append(("eval_episodes", args.eval_episodes))
    suite = load_suite(args.suite, overrides, trust_code=args.trust_code)
    if args.dry_run:
        _dry_run(args, suite)
        return 0
    result = run_sweep(
        suite,
        args.results,
        **{flag: getattr(args, flag) for flag in SWEEP_FLAGS},
        only=_only(args.only),
        group_seeds=not args.no_seed_groups,
        report=not args.no_report,
        command=["swarm-marl", *sys.argv[1:]] if args.command is None else args.command,
        trust_code=args.trust_code,
    )
    if not args.quiet:
        print(
            f"{result.root}: {len(result.executed)} run(s) executed, {result.skipped} skipped as finished, "
            f"{len(result.failed)} failed; {result.planned} in the suite",
            file=sys.stderr,
        )
        if not args.no_report:
            _print_outputs(result.root, suite.name)
    return 1 if result.failed else 0


def _dry_run(args: argparse.Namespace, suite: Any) -> None:
    """Print every run of the suite with its state in the results folder; run nothing."""
    from swarm_marl.benchmark.plan import plan_runs
    from swarm_marl.benchmark.store import find_trained_runs, run_status
    from swarm_marl.benchmark.sweep import folder_suite, results_folder, selected_runs

    root = results_folder(args.results, suite, args.name)
    suite = folder_suite(root, suite, args.seeds)
    plan = plan_runs(suite)
    selected = {spec.run_id for spec in selected_runs(plan, _only(args.only), args.seeds)}
    lent = find_trained_runs(Path(args.results), suite.reuse_training_from, exclude=root)
    for spec in plan:
        state = run_status(root, spec)
        mark = "" if spec.run_id in selected else "  (not selected)"
        if state == "damaged":
            mark += "  (bench moves it aside and runs it again)"
        if state != "finished" and spec.training_key in lent:
            mark += f"  (trained policy from {lent[spec.training_key]})"
        print(f"{state:8s} {spec.run_id:48s} {spec.setting:13s} {spec.total_steps:>9d} env steps{mark}")


def _print_outputs(root: Path, suite_name: str) -> None:
    """Where a sweep's tables and plots are, and how to set them beside the committed results."""
    from swarm_marl.benchmark.compare import REFERENCE_ROOT

    print(f"tables: {root / 'summary.md'} (and {root / 'summary.csv'}, {root / 'raw.csv'})", file=sys.stderr)
    print(f"plots:  {root / 'plots'}{os.sep}", file=sys.stderr)
    reference = REFERENCE_ROOT / suite_name
    if reference.is_dir() and reference.resolve() != root.resolve():
        print(f"beside the committed results in {reference}: swarm-marl compare {root}", file=sys.stderr)


# ----------------------------------------------------------------------------- eval
def _eval(args: argparse.Namespace) -> int:
    import pandas as pd

    from swarm_marl.algorithms import load_policy, read_policy_metadata
    from swarm_marl.benchmark.io import atomic_write_csv
    from swarm_marl.benchmark.protocol import EVAL_EPISODES, applicability, evaluate_policy
    from swarm_marl.benchmark.rows import episode_rows
    from swarm_marl.benchmark.store import RUN_FILE, read_run_file
    from swarm_marl.benchmark.suites import load_suite
    from swarm_marl.seeding import EVAL_SEED_BASE, check_seeds_disjoint, evaluation_seeds

    policy_dir = Path(args.policy)
    metadata = read_policy_metadata(policy_dir)
    loader = functools.partial(load_policy, policy_dir, trust_code=args.trust_code)
    policy = loader()
    train_options = {**metadata.env_options, **dict(_assignments(args.train_env))}
    scenarios: list[tuple[str, dict[str, Any]]]
    episodes, base = args.episodes, args.eval_seed_base
    if args.suite is not None:
        suite = load_suite(args.suite, trust_code=True)  # only its scenarios are read: its specs are not imported
        scenarios = [(s.name, {**train_options, **s.env}) for s in suite.scenarios]
        episodes = suite.eval_episodes if episodes is None else episodes
        base = suite.eval_seed_base if base is None else base
    else:
        scenarios = [("eval", dict(train_options))]
    env = dict(_assignments(args.env))
    scenarios = [(name, {**options, **env}) for name, options in scenarios]
    episodes = EVAL_EPISODES if episodes is None else episodes
    base = EVAL_SEED_BASE if base is None else base
    seeds = evaluation_seeds(base, episodes)
    record = read_run_file(policy_dir.parent) if (policy_dir.parent / RUN_FILE).is_file() else None
    if record is not None:
        check_seeds_disjoint([record["run"]["seed"]], seeds)
    rows: list[tuple[Any, ...]] = []
    for name, options in scenarios:
        reason = applicability(policy.setting, train_options, options)
        if reason is not None:
            print(f"{name}: {reason}", file=sys.stderr)
            continue
        evaluation = evaluate_policy(loader, options, seeds)
        rows.extend((metadata.algorithm, policy.setting, name, *row) for row in episode_rows(evaluation))
    raw = pd.DataFrame(rows, columns=["algorithm", "setting", "scenario", "episode", "eval_seed", "metric", "value"])
    if args.out:
        atomic_write_csv(args.out, raw)
        print(f"wrote {args.out}", file=sys.stderr)
    print(
        f"policy {policy_dir} ({metadata.algorithm}, {policy.setting}); {episodes} episodes per scenario, "
        f"seeds {seeds[0]}..{seeds[-1]}"
    )
    _print_episode_means(raw)
    return 0


def _print_episode_means(raw: Any) -> None:
    """Per scenario, the mean of each episode metric across episodes with its t-interval."""
    from swarm_marl.benchmark.stats import mean_ci
    from swarm_marl.rollout import EPISODE_METRICS

    print("mean across episodes [95% t-interval]\n")
    print("| scenario | " + " | ".join(EPISODE_METRICS) + " |")
    print("|---" * (len(EPISODE_METRICS) + 1) + "|")
    for name, group in raw.groupby("scenario", sort=False):
        cells = []
        for metric in EPISODE_METRICS:
            mean, low, high = mean_ci(group.loc[group["metric"] == metric, "value"].to_numpy(dtype=float))
            cells.append(f"{mean:.4g} [{low:.4g}, {high:.4g}]")
        print(f"| {name} | " + " | ".join(cells) + " |")


# ----------------------------------------------------------------------------- report
def _report(args: argparse.Namespace) -> int:
    from swarm_marl.benchmark.report import DamagedRunsError, build_report

    target = Path(args.target)
    root = target if (target / "manifest.json").is_file() else Path(args.results) / args.target
    try:
        build_report(root, quiet=args.quiet, plots=not args.no_plots, lock=True)
    except DamagedRunsError as error:
        print(f"swarm-marl report: error: {error}", file=sys.stderr)
        return 1
    return 0


# ----------------------------------------------------------------------------- compare
def _compare(args: argparse.Namespace) -> int:
    from swarm_marl.benchmark.compare import COMPARE_CSV, COMPARE_MD, compare_folders, summary_line

    folder = Path(args.folder)
    comparison, markdown, reference = compare_folders(folder, args.reference)
    if not args.quiet:
        print(markdown)
    print(f"{folder} beside {reference}: {summary_line(comparison)}")
    print(f"wrote {folder / COMPARE_CSV}, {folder / COMPARE_MD}", file=sys.stderr)
    return 0


# ----------------------------------------------------------------------------- render
def _render(args: argparse.Namespace) -> int:
    from swarm_marl.algorithms import get_algorithm, load_policy, read_policy_metadata
    from swarm_marl.benchmark.render import episode_frames, write_video
    from swarm_marl.rollout import make_env

    env = dict(_assignments(args.env))
    if args.policy is not None:
        if args.algorithm is not None:
            raise ValueError("render takes a POLICY_DIR or --algorithm, not both")
        policy = load_policy(args.policy, trust_code=args.trust_code)
        options = {**read_policy_metadata(args.policy).env_options, **env}
        what = str(args.policy)
    else:
        spec = args.algorithm or "fixed_gains"
        algorithm = get_algorithm(spec, **dict(_assignments(args.hp)))
        options = env

        def factory() -> Any:
            return make_env(algorithm.setting, options)

        policy = algorithm.train(factory, args.train_steps, args.train_seed)
        what = f"{spec} after {args.train_steps} training steps"
    frames, result = episode_frames(policy, options, args.seed, every=args.every)
    path = write_video(frames, args.out, fps=args.fps)
    if not args.quiet:
        print(
            f"wrote {path}: {len(frames)} frames of {what}, seed {args.seed}; final polarisation "
            f"{result.metrics['final_polarisation']:.3f}, return {result.metrics['return']:.2f}",
            file=sys.stderr,
        )
    return 0


# ----------------------------------------------------------------------------- parser
#: Where ``bench`` writes and ``report`` looks by default: the user's folder (ignored by git), apart
#: from the committed reference results under ``results/`` (written only with ``--results results``).
DEFAULT_RESULTS = "runs"


#: Each subcommand's one-line help (``swarm-marl --help``) and description (``swarm-marl COMMAND --help``).
SUBCOMMANDS = {
    "bench": (
        "run a benchmark suite (resumable) and write its tables and plots",
        (
            "Run every unfinished run of a suite (algorithms x training conditions x seeds), evaluate each "
            f"trained policy on the held-out protocol, and write {DEFAULT_RESULTS}/<suite>/ (raw.csv, "
            "learning_curves.csv, runtime.csv, summary.csv, summary.md, marl_eval.json, plots/, manifest.json). "
            "Finished runs are skipped on a rerun; a killed sweep resumes where it stopped."
        ),
    ),
    "eval": (
        "evaluate a saved policy on the held-out protocol",
        (
            "Evaluate a saved policy directory (policy.json + weights) on held-out seeds: by default in the env it "
            "was trained in (policy.json's env_options), or on every scenario of --suite, with --env overrides. "
            "Prints the mean of each episode metric with a 95% t-interval across episodes."
        ),
    ),
    "report": (
        "rebuild tables and plots from the finished runs of a results folder",
        (
            "Rebuild raw.csv, learning_curves.csv, runtime.csv, summary.csv/.md, marl_eval.json and plots/ "
            "from the finished runs under runs/."
        ),
    ),
    "compare": (
        "set a results folder's numbers beside the committed reference results",
        (
            "Per summary.csv row (algorithm, setting, train, scenario, metric): this folder's mean across seeds, "
            "the reference's mean with its t-interval across seeds, and a verdict: exact (the same number), "
            "within (inside the reference's interval) or outside. Learned policies differ across CPUs, static "
            "ones reproduce exactly. Writes compare.csv and compare.md into FOLDER; exits 0 whatever the verdicts."
        ),
    ),
    "render": (
        "write a GIF or MP4 of one episode",
        (
            "Render one episode from reset(seed) of a saved policy (POLICY_DIR, in its training env unless --env "
            "says otherwise) or of an algorithm's policy (--algorithm SPEC, default fixed_gains: the lab's "
            "hand-tuned gains) to a GIF (Pillow) or MP4 (imageio-ffmpeg). Needs pygame (swarm_marl[render])."
        ),
    ),
}


def _subcommand(commands: Any, name: str, **options: Any) -> argparse.ArgumentParser:
    help, description = SUBCOMMANDS[name]
    parser: argparse.ArgumentParser = commands.add_parser(name, help=help, description=description, **options)
    return parser


def _add_results_option(parser: argparse.ArgumentParser, what: str) -> None:
    parser.add_argument(
        "--results",
        metavar="DIR",
        default=DEFAULT_RESULTS,
        help=f"folder of all results (default: {DEFAULT_RESULTS}; the committed reference results are "
        f"results){what}",
    )


def _add_env_option(parser: argparse.ArgumentParser, help: str) -> None:
    parser.add_argument("--env", action="append", metavar="KEY=VALUE", help=help)


def _add_bench_parser(commands: Any) -> None:
    from swarm_marl.benchmark.executors import EXECUTORS
    from swarm_marl.benchmark.plan import FILTER_KEYS

    bench = _subcommand(commands, "bench", epilog=EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    bench.add_argument("suite", nargs="?", help="a built-in suite (see --list) or a .toml/.yaml suite file")
    bench.add_argument("--list", action="store_true", help="list the built-in suites and exit")
    _add_results_option(bench, "; the suite writes <results>/<name>/")
    bench.add_argument(
        "--name", help="output folder name under --results (default: the suite's name; one folder, not a path)"
    )
    bench.add_argument(
        "--set",
        action="append",
        metavar="KEY=VALUE",
        help="override a suite key (dotted path, TOML value): eval_episodes=3, env.max_cycles=200, "
        "algorithms.ddpg.episodes=5, scenarios.noisy.env.sensing_noise=0.1; repeatable",
    )
    bench.add_argument(
        "--seeds",
        type=_int_list,
        help="execute only these training seeds, e.g. 0,1,2 (added to the suite's where it lacks them); "
        "the report still covers every finished run",
    )
    bench.add_argument(
        "--eval-episodes", type=_int_at_least(1), help="evaluation episodes per policy and scenario"
    )
    bench.add_argument(
        "--only",
        action="append",
        metavar="KEY=V[,V]",
        help=f"execute only matching runs (keys: {', '.join(FILTER_KEYS)}); repeatable, all must match; "
        "the report still covers every finished run",
    )
    bench.add_argument(
        "--max-runs",
        type=_int_at_least(0),
        help="execute at most this many unfinished runs, then stop (resume later)",
    )
    _add_bench_execution_options(bench, EXECUTORS)
    bench.set_defaults(handler=_bench, command=None)


def _add_bench_execution_options(bench: argparse.ArgumentParser, executors: Sequence[str]) -> None:
    bench.add_argument("--jobs", "-j", type=_int_at_least(1), default=1, help="runs in parallel (processes or Ray CPUs; default 1)")
    bench.add_argument("--executor", choices=executors, default="local", help="local processes (default) or Ray tasks")
    bench.add_argument("--ray-address", help="address of a running Ray cluster (default: start a local Ray)")
    bench.add_argument("--force", action="store_true", help="rerun selected runs even if they finished")
    bench.add_argument(
        "--no-seed-groups",
        action="store_true",
        help="train one seed at a time even where the algorithm trains seed groups (train_seeds)",
    )
    bench.add_argument(
        "--trust-code",
        action="store_true",
        help="import the algorithms the suite file names (and that lent policies name) even when they are neither "
        "registered entry points nor bundled with swarm_marl (that runs their code: only for suites from a "
        "source you trust)",
    )
    bench.add_argument("--quiet", "-q", action="store_true", help="no progress bars or messages (for logs and CI)")
    bench.add_argument("--no-report", action="store_true", help="do not rebuild tables and plots after the runs")
    bench.add_argument(
        "--dry-run",
        action="store_true",
        help="print the runs and their status (finished, pending, stale, damaged), run nothing",
    )


def _add_eval_parser(commands: Any) -> None:
    from swarm_marl.benchmark.protocol import EVAL_EPISODES
    from swarm_marl.seeding import EVAL_SEED_BASE

    evaluate = _subcommand(commands, "eval")
    evaluate.add_argument("policy", help="saved policy directory")
    evaluate.add_argument("--suite", help="evaluate on this suite's scenarios, episodes and seeds")
    _add_env_option(evaluate, "env option of every evaluation env, e.g. n_robots=400")
    evaluate.add_argument(
        "--train-env",
        action="append",
        metavar="KEY=VALUE",
        help="correct the recorded training env options (used for the applicability check)",
    )
    evaluate.add_argument(
        "--episodes", type=_int_at_least(1), help=f"evaluation episodes per scenario (default {EVAL_EPISODES}, or the suite's)"
    )
    evaluate.add_argument(
        "--eval-seed-base", type=_int_at_least(0), help=f"first evaluation seed (default {EVAL_SEED_BASE}, or the suite's)"
    )
    evaluate.add_argument("--out", help="write the per-episode rows (long CSV) here")
    evaluate.add_argument("--trust-code", action="store_true", help=TRUST_HELP)
    evaluate.set_defaults(handler=_eval)


def _add_report_parser(commands: Any) -> None:
    report = _subcommand(commands, "report")
    report.add_argument("target", help="a results folder (holding manifest.json) or a suite name under --results")
    _add_results_option(report, "")
    report.add_argument("--no-plots", action="store_true", help="tables only")
    report.add_argument("--quiet", "-q", action="store_true")
    report.set_defaults(handler=_report)


def _add_compare_parser(commands: Any) -> None:
    compare = _subcommand(commands, "compare")
    compare.add_argument("folder", metavar="FOLDER", help=f"your results folder, e.g. {DEFAULT_RESULTS}/quick")
    compare.add_argument(
        "--reference", metavar="DIR", help="the results folder to compare with (default: results/<suite name of FOLDER>)"
    )
    compare.add_argument("--quiet", "-q", action="store_true", help="print only the summary line")
    compare.set_defaults(handler=_compare)


def _add_render_parser(commands: Any) -> None:
    from swarm_marl.seeding import EVAL_SEED_BASE

    render = _subcommand(commands, "render")
    render.add_argument("policy", nargs="?", help="saved policy directory (omit to use --algorithm)")
    render.add_argument("--algorithm", help="algorithm spec whose policy to render (default fixed_gains)")
    render.add_argument("--trust-code", action="store_true", help=TRUST_HELP)
    render.add_argument(
        "--hp", action="append", metavar="KEY=VALUE", help='hyperparameter of --algorithm, e.g. setting="decentralised"'
    )
    render.add_argument(
        "--train-steps", type=_int_at_least(0), default=0, help="train --algorithm for this many env steps first (default 0)"
    )
    render.add_argument("--train-seed", type=_int_at_least(0), default=0, help="seed of that training (default 0)")
    _add_env_option(render, "env option, e.g. n_robots=25 or max_cycles=500")
    render.add_argument(
        "--seed",
        type=_int_at_least(0),
        default=EVAL_SEED_BASE,
        help=f"reset seed of the episode (default {EVAL_SEED_BASE}, the first evaluation seed)",
    )
    render.add_argument("--every", type=_int_at_least(1), default=5, help="draw one frame every this many steps (default 5)")
    render.add_argument("--fps", type=_int_at_least(1), default=20, help="frames per second (default 20)")
    render.add_argument("--out", "-o", default="episode.gif", help="output .gif or .mp4 (default episode.gif)")
    render.add_argument("--quiet", "-q", action="store_true")
    render.set_defaults(handler=_render)


def build_parser() -> argparse.ArgumentParser:
    from swarm_marl import __version__

    parser = argparse.ArgumentParser(
        prog="swarm-marl",
        description="AES robot-swarm flocking as a MARL benchmark: run suites, evaluate, report, compare, render.",
        epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"swarm_marl {__version__}")
    commands = parser.add_subparsers(dest="command_name", metavar="COMMAND", required=True)
    for add in (_add_bench_parser, _add_eval_parser, _add_report_parser, _add_compare_parser, _add_render_parser):
        add(commands)
    return parser


def _one_line_error(command: str, error: BaseException, status: int) -> int:
    if os.environ.get("SWARM_MARL_TRACEBACK"):
        raise error
    text = " ".join(str(error).split()) or type(error).__name__
    print(f"swarm-marl {command}: error: {text}", file=sys.stderr)
    print("(set SWARM_MARL_TRACEBACK=1 for the traceback)", file=sys.stderr)
    return status


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``swarm-marl``; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command_name == "bench" and argv is not None:
        args.command = ["swarm-marl", *argv]
    from swarm_marl.benchmark.execute import single_thread

    try:
        # torch on one thread, as in the sweep's runs: several times faster for these small nets.
        with single_thread():
            return int(args.handler(args))
    except (
        ValueError,
        TypeError,
        LookupError,
        FileNotFoundError,
        ImportError,
        RuntimeError,
        pickle.UnpicklingError,
    ) as error:
        # Configuration mistakes (unknown suite key, bad option, unknown algorithm, busy folder,
        # unreadable policy files) read best as one line; SWARM_MARL_TRACEBACK=1 shows where they came from.
        return _one_line_error(args.command_name, error, 2)
    except OSError as error:
        # The file system refused (disk full, read-only folder): strerror and file name say it all.
        return _one_line_error(args.command_name, error, 1)
    except KeyboardInterrupt:
        print("swarm-marl: interrupted; finished runs are kept, rerun to resume", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())

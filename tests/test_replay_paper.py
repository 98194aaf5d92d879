"""Task v0 is the paper's setup: policies committed in results/paper/ replay their held-out numbers exactly.

Each replay loads a saved policy, runs the benchmark's own held-out protocol
(``benchmark.protocol.evaluate_policy``, seeds from the run record) and compares every episode
metric with the run's committed ``eval.csv`` (the CSV holds float64 reprs).

The physics, the protocol and a policy without a network replay bit for bit on both CPUs the project
has run on, an Intel Xeon and an AMD EPYC (numba compiles without fast-math). A torch network's
forward pass does not: its CPU matrix kernels are chosen by instruction set, so the committed runs
(written on an Intel Xeon) and a replay on an AVX2-only AMD EPYC differ in an action's last bits,
and the episode's float metrics by up to 6e-9 relative (measured on ddpg and trpo seed 0; trpo's
final force at the applied k, about 5e-5, by 2e-10 absolute). So a learned policy's replay is held
to its counts exactly and to its floats within 1e-6 relative or 1e-9 absolute: far below any
difference between methods, far above what the CPUs disagree on.
"""

from __future__ import annotations

import functools
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from swarm_marl.algorithms import load_policy
from swarm_marl.benchmark.protocol import evaluate_policy
from swarm_marl.rollout import EPISODE_METRICS

RUNS = Path(__file__).resolve().parents[1] / "results" / "paper" / "runs"


# Episode metrics that are counts or flags: equal on every CPU, for every policy.
DISCRETE = ("length", "time_to_order", "diverged", "largest_component_fraction")


@pytest.mark.parametrize(("run", "bitwise"), [("fixed_gains/n100/seed_0", True), ("ddpg/n100/seed_0", False)])
def test_committed_paper_policy_replays_its_held_out_numbers(run: str, bitwise: bool) -> None:
    import torch

    torch.set_num_threads(1)
    directory = RUNS / run
    record = json.loads((directory / "run.json").read_text())["run"]
    committed = pd.read_csv(directory / "eval.csv")
    (scenario,) = record["scenarios"]
    evaluation = evaluate_policy(functools.partial(load_policy, directory / "policy"), scenario["options"],
                                 record["eval_seeds"])
    assert list(evaluation.eval_seeds) == record["eval_seeds"]
    for episode, metrics in enumerate(evaluation.metrics):
        rows = committed[(committed["scenario"] == scenario["name"]) & (committed["episode"] == episode)]
        expected = dict(zip(rows["metric"], rows["value"]))
        assert set(expected) == set(EPISODE_METRICS)
        for name in EPISODE_METRICS:
            message = f"{run} episode {episode} {name}"
            if bitwise or name in DISCRETE:
                np.testing.assert_array_equal(metrics[name], expected[name], err_msg=message)
            else:
                np.testing.assert_allclose(metrics[name], expected[name], rtol=1e-6, atol=1e-9, err_msg=message)

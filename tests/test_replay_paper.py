"""Task v0 is the paper's setup: policies committed in results/paper/ replay their held-out numbers exactly.

Each replay loads a saved policy, runs the benchmark's own held-out protocol
(``benchmark.protocol.evaluate_policy``, seeds from the run record) and compares every episode
metric with the run's committed ``eval.csv``, bit for bit (the CSV holds float64 reprs).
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


@pytest.mark.parametrize("run", ["ddpg/n100/seed_0", "fixed_gains/n100/seed_0"])
def test_committed_paper_policy_replays_its_held_out_numbers_exactly(run: str) -> None:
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
            np.testing.assert_array_equal(metrics[name], expected[name], err_msg=f"{run} episode {episode} {name}")

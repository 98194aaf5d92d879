"""Every CleanRL-style script in baselines/ runs end to end on a tiny budget and writes what it says."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from swarm_marl.algorithms import load_policy

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = ["ddpg_centralised", "trpo_centralised", "ppo_shared", "td3_shared"]


@pytest.mark.parametrize("script", SCRIPTS)
def test_baseline_script_trains_evaluates_and_saves(script, tmp_path):
    output = tmp_path / script
    command = [
        sys.executable, str(ROOT / "baselines" / f"{script}.py"),
        "--total-steps", "120", "--n-robots", "16", "--max-cycles", "40",
        "--eval-episodes", "1", "--output-dir", str(output), "--seed", "3",
    ]
    subprocess.run(command, check=True, capture_output=True, text=True, timeout=300, cwd=tmp_path)
    summary = json.loads((output / "evaluation.json").read_text())
    assert summary["args"]["total_steps"] == 120 and summary["env_options"]["n_robots"] == 16
    (metrics,) = summary["evaluation"]
    assert metrics["length"] == 40 and np.isfinite(metrics["return"])
    curve = (output / "learning_curve.csv").read_text().splitlines()
    assert len(curve) == 1 + 3  # header + 120 steps / 40-step episodes
    policy = load_policy(output / "policy")
    observations = np.zeros((2,) + ((3, 4, 4) if policy.setting == "centralised" else (50,)), dtype=np.float32)
    actions = policy.act(observations)
    assert actions.shape == (2, 3) and ((actions >= 0) & (actions <= 1)).all()

"""baselines/train.py trains any registered algorithm on any task on a tiny budget and writes what it says."""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from swarm_marl.algorithms import load_policy, read_policy_metadata

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "baselines" / "train.py"


def _script():
    """The script as a module (registered before it runs: its dataclass looks its module up)."""
    if "_baselines_train" not in sys.modules:
        spec = importlib.util.spec_from_file_location("_baselines_train", SCRIPT)
        assert spec is not None and spec.loader is not None
        sys.modules["_baselines_train"] = module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
    return sys.modules["_baselines_train"]


# (algorithm, task, a hyperparameter flag and its value): centralised and decentralised, SB3 and
# seed-batched, both tasks.
CASES = [
    ("ddpg", "v0", "gamma", 0.9),
    ("trpo", "v1", "gae_lambda", 0.9),
    ("ppo_shared", "v0", "n_steps", 20),
    ("td3_shared_batched", "v1", "batch_size", 64),
]


@pytest.mark.parametrize(("algorithm", "task", "name", "value"), CASES)
def test_train_script_trains_evaluates_and_saves_a_loadable_policy(algorithm, task, name, value, tmp_path):
    output = tmp_path / algorithm
    # the off-policy learners' warm-up shortened, so that they update within the budget
    warm_up = ["--learning-starts", "20"] if algorithm in ("ddpg", "td3_shared_batched") else []
    command = [
        sys.executable, str(SCRIPT), "--algorithm", algorithm, "--task", task, *warm_up,
        "--total-steps", "120", "--n-robots", "16", "--max-cycles", "40", f"--{name.replace('_', '-')}", str(value),
        "--eval-episodes", "1", "--output-dir", str(output), "--seed", "3",
    ]
    subprocess.run(command, check=True, capture_output=True, text=True, timeout=300, cwd=tmp_path)
    summary = json.loads((output / "evaluation.json").read_text())
    assert summary["args"]["total_steps"] == 120 and summary["env_options"]["n_robots"] == 16
    assert summary["env_options"]["task"] == task and summary["hyperparameters"][name] == value
    (metrics,) = summary["evaluation"]
    assert metrics["length"] == 40 and np.isfinite(metrics["return"])
    curve = (output / "learning_curve.csv").read_text().splitlines()
    assert len(curve) == 1 + 3  # header + 120 steps / 40-step episodes
    metadata = read_policy_metadata(output / "policy")
    assert metadata.algorithm == algorithm and metadata.env_options["task"] == task
    assert metadata.hyperparameters[name] == value
    policy = load_policy(output / "policy")
    observations = np.zeros((2,) + ((3, 4, 4) if policy.setting == "centralised" else (50,)), dtype=np.float32)
    actions = policy.act(observations)
    assert actions.shape == (2, 3) and ((actions >= 0) & (actions <= 1)).all()


def test_train_script_runs_a_reference_in_the_setting_its_flags_choose(tmp_path):
    summary = _script().main([
        "--algorithm", "constant", "--setting", "decentralised", "--action", "0.2", "0.3", "0.4",
        "--total-steps", "40", "--n-robots", "12", "--max-cycles", "20", "--env", "sensing_noise=0.05",
        "--eval-episodes", "1", "--output-dir", str(tmp_path / "out"), "--print-every", "5",
    ])
    assert summary["env_options"] == {"task": "v0", "n_robots": 12, "max_cycles": 20, "sensing_noise": 0.05}
    policy = load_policy(tmp_path / "out" / "policy")
    assert policy.setting == "decentralised"
    np.testing.assert_array_equal(policy.act(np.zeros((3, 50), dtype=np.float32)),
                                  np.tile(np.float32([0.2, 0.3, 0.4]), (3, 1)))


def test_train_script_offers_exactly_the_chosen_algorithms_hyperparameters(capsys):
    script = _script()
    args, hyperparameters = script.parse_args(["--algorithm", "td3_shared", "--policy-delay", "3", "--hidden", "32", "32"])
    assert args.algorithm == "td3_shared" and args.total_steps is None
    assert hyperparameters == {"policy_delay": 3, "hidden": [32, 32]}  # only what was given
    with pytest.raises(SystemExit):
        script.parse_args(["--algorithm", "td3_shared", "--momentum", "0.3"])  # DDPG's, not TD3's
    assert "--momentum" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        script.parse_args(["--algorithm", "ddpg", "--task", "v9"])

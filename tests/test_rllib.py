"""RLlib trains one shared PPO policy on the per-robot env (own venv: scripts/test_rllib.sh)."""

from __future__ import annotations

import os

import numpy as np
import pytest

pytestmark = pytest.mark.rllib


def test_rllib_snippet_trains_one_ppo_iteration_with_one_shared_policy():
    from readme_snippets import DOCS, run_snippet

    os.environ.setdefault("RAY_DISABLE_USAGE_STATS", "1")
    namespace = run_snippet("rllib", DOCS / "integrations.md")
    result = namespace["result"]
    assert result["training_iteration"] == 1
    assert set(result["learners"]) - {"__all_modules__"} == {"shared"}  # one module for all 25 robots
    agent_steps = result["env_runners"]["num_agent_steps_sampled_lifetime"]
    assert set(agent_steps) == {f"robot_{i}" for i in range(25)} and sum(agent_steps.values()) >= 500
    assert np.isfinite(result["learners"]["shared"]["policy_loss"])

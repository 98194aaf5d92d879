"""AgileRL's IPPO and MATD3 train on the per-robot ParallelEnv (own venv: scripts/test_agilerl.sh)."""

from __future__ import annotations

import numpy as np
import pytest

pytestmark = pytest.mark.agilerl


def test_agilerl_snippet_trains_ippo_and_matd3(tmp_path, monkeypatch):
    import torch
    from readme_snippets import DOCS, run_snippet

    monkeypatch.chdir(tmp_path)
    torch.set_num_threads(1)
    namespace = run_snippet("agilerl", DOCS / "integrations.md")
    for name in ("ippo", "matd3"):
        (agent,) = namespace[name]
        assert agent.steps >= 200, name   # trained for the whole budget
        assert len(namespace[f"{name}_fitness"]) == 1 and np.isfinite(namespace[f"{name}_fitness"]).all(), name

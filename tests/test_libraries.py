"""The README's "Use it from your library" snippets (and docs/integrations.md's SuperSuit snippet and CleanRL-style
loop) run as written and do what the documents say."""

from __future__ import annotations

import re

import numpy as np
import pytest
import supersuit as ss
import torch
from gymnasium.error import ResetNeeded
from readme_snippets import DOCS, README, markdown_table, readme_snippet, run_snippet

from swarm_marl import aes_flock_v0

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def test_every_library_named_in_the_section_has_a_snippet_or_a_test_of_its_own():
    section = README.read_text().split("## Use it from your library")[1].split("\n## ")[0]
    names = re.findall(r"<!-- snippet: (\w+) -->", section)
    assert names == ["sb3", "torchrl", "benchmarl"]
    # The CleanRL-style loop is a whole training step, and SuperSuit, RLlib and AgileRL are for fewer users (the last
    # two in venvs of their own), so they live in the integrations notes, and the README points there.
    assert "docs/integrations.md#cleanrl-style-loops" in section and "(docs/integrations.md)" in section
    notes = re.findall(r"<!-- snippet: (\w+) -->", (DOCS / "integrations.md").read_text())
    assert notes == ["supersuit", "cleanrl", "rllib", "agilerl"]
    table = markdown_table(section, "| library | install |")
    for library in ("SuperSuit", "RLlib", "AgileRL"):
        assert any(library in row.split("|")[1] for row in table[2:]), library  # the README's table still names it


def test_sb3_snippet_trains_both_tasks():
    namespace = run_snippet("sb3")
    assert namespace["robots"].num_envs == 50


def test_supersuit_snippet_trains_a_shared_policy_over_both_copies():
    namespace = run_snippet("supersuit", DOCS / "integrations.md")
    assert namespace["venv"].num_envs == 50


def test_supersuit_black_death_never_ends_an_episode_as_the_integration_notes_say():
    # SuperSuit 3.11 requires terminated AND truncated for every agent; the env sets one of them.
    env = ss.black_death_v3(aes_flock_v0.parallel_env(n_robots=4, max_cycles=3))
    env.reset(seed=0)
    for _ in range(3):
        _, _, terminations, truncations, _ = env.step({agent: np.full(3, 0.5) for agent in env.agents})
        assert not any(terminations.values()) and not any(truncations.values())
    assert env.agents  # the wrapper still lists every robot after the episode's last step
    with pytest.raises(ResetNeeded):
        env.step({agent: np.full(3, 0.5) for agent in env.agents})


def test_torchrl_snippet_rolls_out_both_envs_with_the_shapes_it_states():
    namespace = run_snippet("torchrl")
    assert "(100, 25, 50)" in readme_snippet("torchrl") and "(100, 75)" in readme_snippet("torchrl")
    env = namespace["env"]
    rollout = env.rollout(100)
    assert rollout["robot", "observation"].shape == (100, 25, 50) and rollout["state"].shape == (100, 75)
    assert "polarisation" in rollout["next", "robot", "info"]
    assert namespace["rollout"]["next", "truncated"][-1].item()


def test_cleanrl_snippet_masks_the_reset_steps_and_takes_a_gradient_step():
    torch.manual_seed(0)
    namespace = run_snippet("cleanrl", DOCS / "integrations.md")
    mask = namespace["mask"]
    # 120 steps of 50-step episodes: steps 50 and 101 (0-based) only reset the swarms.
    assert mask.shape == (120, 8)
    assert (~mask).nonzero()[:, 0].unique().tolist() == [50, 101]
    assert np.isfinite(namespace["loss"].item()) and namespace["log_std"].grad is not None

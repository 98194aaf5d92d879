"""The README's own snippets (quick start, plug-in, failures), the core example of docs/envs.md, the README's list of
built-in suites, the layout of docs/architecture.md, and every relative link and anchor of the Markdown documents.
The findings' tables under results/ are held by tests/test_results_readmes.py."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from pettingzoo import AECEnv
from readme_snippets import DOCS, README, RESULTS, ROOT, run_snippet

from swarm_marl.benchmark.suites import BUILTIN_SUITES
from swarm_marl.vector import AESFlockVectorEnv

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def test_quickstart_pettingzoo_snippet_plays_a_whole_episode():
    namespace = run_snippet("quickstart_pettingzoo")
    assert namespace["env"].agents == []  # the loop ran until the episode ended for every robot
    last = namespace["infos"]["robot_0"]
    assert last["step"] == 1000 or last["diverged"]
    assert isinstance(namespace["aec"], AECEnv) and len(namespace["aec"].possible_agents) == 100


def test_quickstart_gymnasium_snippet_gives_the_shapes_it_states():
    namespace = run_snippet("quickstart_gymnasium")
    assert namespace["observation"].shape == (3, 10, 10) and namespace["observation"].dtype == np.float32
    assert namespace["env"].spec.id == "swarm_marl/AESFlock-v1"
    assert isinstance(namespace["vec"], AESFlockVectorEnv) and namespace["vec"].num_envs == 16


def test_plugin_snippet_trains_saves_reloads_and_evaluates(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    namespace = run_snippet("plugin")
    assert (tmp_path / "runs" / "static_trpo" / "policy.json").is_file()
    assert namespace["policy"].setting == "centralised"
    metrics = namespace["metrics"]
    assert metrics["length"] == 100 and np.isfinite(metrics["return"]) and 0 <= metrics["final_polarisation"] <= 1


def test_failures_snippet_fails_the_robots_it_says():
    namespace = run_snippet("failures")
    env = namespace["env"]
    assert env.unwrapped.alive.shape == (100,) and env.unwrapped.alive.all()
    for _ in range(3):  # the exact schedule of the snippet's last reset: robots 5 and 17 fail at step 3
        env.step({agent: np.full(3, 0.5) for agent in env.agents})
    assert sorted(np.flatnonzero(~env.unwrapped.alive)) == [5, 17]
    assert "robot_5" not in env.agents and "robot_17" not in env.agents and len(env.agents) == 98
    env.reset(seed=0)  # the configured draw: 30 robots at step 300
    for _ in range(300):
        env.step({agent: np.full(3, 0.5) for agent in env.agents})
    assert int(env.unwrapped.alive.sum()) == 70 and len(env.agents) == 70


def test_core_snippet_of_the_env_reference_steps_64_swarms():
    namespace = run_snippet("core", DOCS / "envs.md")
    assert namespace["state"].headings.shape == (64, 100)
    assert namespace["metrics"].polarisation(namespace["state"].headings).shape == (64,)


def test_the_readme_lists_every_built_in_suite():
    section = README.read_text().split("## The benchmark CLI")[1].split("\n## ")[0]
    listed = set(re.findall(r"^- `(\w+)`(?:, `(\w+)`)?:", section, re.MULTILINE))
    assert {name for pair in listed for name in pair if name} == set(BUILTIN_SUITES)


MARKDOWN = [README, RESULTS / "README.md", *sorted(RESULTS.glob("*/README.md")), *sorted(DOCS.glob("*.md"))]


def github_anchor(heading: str) -> str:
    """GitHub's id for a Markdown heading: lower case, punctuation but '-' and '_' dropped, spaces to '-'."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def anchors(path: Path) -> set[str]:
    text = re.sub(r"```.*?```", "", path.read_text(), flags=re.DOTALL)
    return {github_anchor(heading) for heading in re.findall(r"^#+ (.+)$", text, re.MULTILINE)}


def test_github_anchor_follows_githubs_rule():
    assert github_anchor("Seed batching (`ddpg_batched`, `td3_shared_batched`)") == "seed-batching-ddpg_batched-td3_shared_batched"
    assert github_anchor("The benchmark: `swarm-marl` reference") == "the-benchmark-swarm-marl-reference"


@pytest.mark.parametrize("document", MARKDOWN, ids=lambda path: str(path.relative_to(ROOT)))
def test_every_relative_link_and_anchor_resolves(document: Path):
    text = re.sub(r"```.*?```", "", document.read_text(), flags=re.DOTALL)
    links = re.findall(r"\]\(([^)\s]+)\)", text)
    if document == README:
        assert len(links) > 10, "the README's links were not found; is the pattern still right?"
    for link in links:
        if re.match(r"[a-z]+://", link):
            continue
        target, _, anchor = link.partition("#")
        path = (document.parent / target).resolve() if target else document
        assert path.exists(), f"{document.relative_to(ROOT)}: {link} points to a missing file"
        if anchor:
            assert anchor in anchors(path), f"{document.relative_to(ROOT)}: {link}: no heading with that anchor"


def test_the_layout_section_has_one_line_per_package_and_names_only_what_exists():
    block = (DOCS / "architecture.md").read_text().split("## Layout")[1].split("```")[1]
    named = re.findall(r"^(\S+/)\s", block, re.MULTILINE)
    for path in named:
        assert (ROOT / path).is_dir(), f"the layout of docs/architecture.md names {path}, which does not exist"
    packages = {f"{init.parent.relative_to(ROOT).as_posix()}/" for init in (ROOT / "swarm_marl").rglob("__init__.py")}
    assert packages <= set(named), f"packages missing from docs/architecture.md's layout: {sorted(packages - set(named))}"
    folders = {"baselines/", "benchmarks/", "constraints/", "docs/", "examples/", "results/", "scripts/", "tests/"}
    assert folders <= set(named), f"folders missing from docs/architecture.md's layout: {sorted(folders - set(named))}"


def test_the_readme_stays_a_manual_of_at_most_300_lines():
    assert len(README.read_text().splitlines()) <= 300


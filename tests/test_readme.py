"""The README's own snippets (quick start, plug-in, failures), the core example of docs/envs.md, the README's list of
built-in suites, and every relative link and anchor of the Markdown documents."""

from __future__ import annotations

import csv
import re
from pathlib import Path

import numpy as np
import pytest
from pettingzoo import AECEnv
from readme_snippets import DOCS, README, ROOT, run_snippet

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
    section = README.read_text().split("## Run a benchmark")[1].split("\n## ")[0]
    listed = set(re.findall(r"^- `(\w+)`(?:, `(\w+)`)?:", section, re.MULTILINE))
    assert {name for pair in listed for name in pair if name} == set(BUILTIN_SUITES)


MARKDOWN = [README, ROOT / "results" / "README.md", ROOT / "results" / "performance" / "README.md", *sorted(DOCS.glob("*.md"))]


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
    block = README.read_text().split("## Layout")[1].split("```")[1]
    named = re.findall(r"^(\S+/)\s", block, re.MULTILINE)
    for path in named:
        assert (ROOT / path).is_dir(), f"the README's layout names {path}, which does not exist"
    packages = {f"{init.parent.relative_to(ROOT).as_posix()}/" for init in (ROOT / "swarm_marl").rglob("__init__.py")}
    assert packages <= set(named), f"packages missing from the README's layout: {sorted(packages - set(named))}"
    folders = {"baselines/", "benchmarks/", "constraints/", "docs/", "examples/", "results/", "scripts/", "tests/"}
    assert folders <= set(named), f"folders missing from the README's layout: {sorted(folders - set(named))}"


def markdown_table(text: str, header: str) -> list[str]:
    """The rows of the one table whose header line starts with ``header``."""
    lines = text.splitlines()
    starts = [i for i, line in enumerate(lines) if line.startswith(header)]
    assert len(starts) == 1, f"expected one table starting {header!r}, found {len(starts)}"
    rows = []
    for line in lines[starts[0]:]:
        if not line.startswith("|"):
            break
        rows.append(line)
    return rows


def readme_subsection(heading: str) -> str:
    """The text of the README's ``### heading...`` subsection, up to the next heading."""
    return re.split(r"\n##+ ", README.read_text().split(f"\n### {heading}")[1])[0]


@pytest.mark.parametrize(("subsection", "header", "written_by_script"), [
    ("Reproducing the paper", "| method (preset) |", "results/paper/claims.md"),  # benchmarks/paper_claims.py
    ("Generalisation", "| algorithm | setting | trained in |",
     "results/generalisation/matrix_final_polarisation.md"),  # benchmarks/scenario_matrix.py
    ("Task v1 reproduction", "| method (preset) |", "results/paper_v1/claims.md"),  # paper_claims.py
    ("Task v1 reproduction", "| algorithm | seeds whose training flocks |", "results/paper_v1/claims.md"),
    ("Generalisation on v1", "| algorithm | setting | trained in |",
     "results/generalisation_v1/matrix_final_polarisation.md"),  # benchmarks/scenario_matrix.py
    ("Robot failures: what", "| algorithm | mode |", "results/failures_v1/failures.md"),  # failures_table.py
])
def test_the_readme_result_tables_are_the_committed_script_output(subsection: str, header: str, written_by_script: str):
    source = (ROOT / written_by_script).read_text()
    assert markdown_table(readme_subsection(subsection), header) == markdown_table(source, header)


def test_the_performance_readme_failure_ratios_are_the_committed_run():
    """The ratio table of results/performance/README.md's Robot failures section is failure_speed.csv's."""
    readme = (ROOT / "results" / "performance" / "README.md").read_text()
    section = readme.split("\n## Robot failures\n")[1].split("\n## ")[0]
    with open(ROOT / "results" / "performance" / "failure_speed.csv", newline="") as handle:
        ratios = {(row["form"], row["case"]): f"{float(row['ratio']):.3f}" for row in csv.DictReader(handle)
                  if row["measurement"] == "failed vs intact"}
    table = markdown_table(section, "| env form | vanish | freeze |")[2:]
    written = {}
    for line in table:
        form, vanish, freeze = (cell.strip() for cell in line.strip("|").split("|"))
        form = form.replace("`", "").replace(" B = ", " B=")
        written[(form, "30% vanish")], written[(form, "30% freeze")] = vanish, freeze
    assert written == {key: value for key, value in ratios.items() if key[1] != "intact"}

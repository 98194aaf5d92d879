"""The findings beside the committed results: every table of a ``results/<suite>/README.md`` is the file a script
wrote (hand-copied tables drift), and the index ``results/README.md`` and the README's "Committed results" name
every results folder."""

from __future__ import annotations

import csv
import re

import pytest
from readme_snippets import README, RESULTS, markdown_table, table_headers

#: (findings README, the header its table starts with, the file the script wrote the table into).
FINDINGS_TABLES = [
    ("paper", "| method (preset) |", "paper/claims.md"),  # benchmarks/paper_claims.py
    ("generalisation", "| algorithm | setting | trained in |",
     "generalisation/matrix_final_polarisation.md"),  # benchmarks/scenario_matrix.py
    ("paper_v1", "| method (preset) |", "paper_v1/claims.md"),  # paper_claims.py
    ("paper_v1", "| algorithm | seeds whose training flocks |", "paper_v1/claims.md"),
    ("generalisation_v1", "| algorithm | setting | trained in |",
     "generalisation_v1/matrix_final_polarisation.md"),  # benchmarks/scenario_matrix.py
    ("failures_v1", "| algorithm | mode |", "failures_v1/failures.md"),  # benchmarks/failures_table.py
]
FINDINGS = sorted({suite for suite, _, _ in FINDINGS_TABLES})


@pytest.mark.parametrize(("suite", "header", "written_by_script"), FINDINGS_TABLES,
                         ids=[f"{suite}:{written}" for suite, _, written in FINDINGS_TABLES])
def test_a_findings_table_is_the_committed_script_output(suite: str, header: str, written_by_script: str):
    findings = (RESULTS / suite / "README.md").read_text()
    assert markdown_table(findings, header) == markdown_table((RESULTS / written_by_script).read_text(), header)


@pytest.mark.parametrize("suite", FINDINGS)
def test_every_table_of_the_findings_is_held_to_a_script_output(suite: str):
    held = {header for name, header, _ in FINDINGS_TABLES if name == suite}
    headers = table_headers((RESULTS / suite / "README.md").read_text())
    assert headers, f"results/{suite}/README.md has no table; is the pattern still right?"
    for line in headers:
        assert any(line.startswith(header) for header in held), f"results/{suite}/README.md: no test holds {line!r}"


def test_the_results_index_and_the_readme_name_every_results_folder():
    folders = sorted(path.name for path in RESULTS.iterdir() if path.is_dir())
    assert set(FINDINGS) <= set(folders)
    index = (RESULTS / "README.md").read_text().split("\n## Index\n")[1].split("\n## ")[0]
    committed = README.read_text().split("\n## Committed results\n")[1].split("\n## ")[0]
    for folder in folders:
        assert re.search(rf"^\| `{folder}/` \|", index, re.MULTILINE), f"results/README.md's index misses {folder}/"
        assert f"[`results/{folder}/`](results/{folder}/" in committed, f"the README's Committed results miss {folder}/"
    for path in RESULTS.glob("*/README.md"):
        assert f"]({path.parent.name}/README.md)" in index, f"results/README.md's index does not link {path}"


def test_the_performance_readme_failure_ratios_are_the_committed_run():
    """The ratio table of results/performance/README.md's Robot failures section is failure_speed.csv's."""
    readme = (RESULTS / "performance" / "README.md").read_text()
    section = readme.split("\n## Robot failures\n")[1].split("\n## ")[0]
    with open(RESULTS / "performance" / "failure_speed.csv", newline="") as handle:
        ratios = {(row["form"], row["case"]): f"{float(row['ratio']):.3f}" for row in csv.DictReader(handle)
                  if row["measurement"] == "failed vs intact"}
    table = markdown_table(section, "| env form | vanish | freeze |")[2:]
    written = {}
    for line in table:
        form, vanish, freeze = (cell.strip() for cell in line.strip("|").split("|"))
        form = form.replace("`", "").replace(" B = ", " B=")
        written[(form, "30% vanish")], written[(form, "30% freeze")] = vanish, freeze
    assert written == {key: value for key, value in ratios.items() if key[1] != "intact"}

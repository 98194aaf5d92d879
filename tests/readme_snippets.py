"""The documentation's snippets and tables, read from the documents themselves so that the tested code is the
documented code and the tested table the published one."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
DOCS = ROOT / "docs"
RESULTS = ROOT / "results"


def readme_snippet(name: str, document: Path = README) -> str:
    """The ```python block that follows ``<!-- snippet: name -->`` in ``document`` (README.md by default)."""
    blocks = re.findall(rf"<!-- snippet: {re.escape(name)} -->\n```python\n(.*?)```", document.read_text(), re.DOTALL)
    assert len(blocks) == 1, f"{document.name} must hold exactly one snippet {name!r}, found {len(blocks)}"
    return blocks[0]


def run_snippet(name: str, document: Path = README) -> dict:
    """Execute the snippet in a fresh namespace and return that namespace."""
    namespace: dict = {"__name__": f"readme_{name}"}
    exec(compile(readme_snippet(name, document), f"{document.name}:{name}", "exec"), namespace)  # noqa: S102 - the project's own docs
    return namespace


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


def table_headers(text: str) -> list[str]:
    """The header line of every Markdown table in ``text`` outside code blocks."""
    lines = re.sub(r"```.*?```", "", text, flags=re.DOTALL).splitlines()
    return [line for i, line in enumerate(lines) if line.startswith("|") and not (i and lines[i - 1].startswith("|"))]

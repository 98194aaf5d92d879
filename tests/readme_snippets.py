"""The documentation's snippets, read from the documents themselves so that the tested code is the documented code."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
DOCS = ROOT / "docs"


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

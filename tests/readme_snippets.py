"""The README's library snippets, read from the README itself so that the tested code is the documented code."""

from __future__ import annotations

import re
from pathlib import Path

README = Path(__file__).resolve().parent.parent / "README.md"


def readme_snippet(name: str) -> str:
    """The ```python block that follows ``<!-- snippet: name -->`` in README.md."""
    blocks = re.findall(rf"<!-- snippet: {re.escape(name)} -->\n```python\n(.*?)```", README.read_text(), re.DOTALL)
    assert len(blocks) == 1, f"README.md must hold exactly one snippet {name!r}, found {len(blocks)}"
    return blocks[0]


def run_snippet(name: str) -> dict:
    """Execute the snippet in a fresh namespace and return that namespace."""
    namespace: dict = {"__name__": f"readme_{name}"}
    exec(compile(readme_snippet(name), f"README.md:{name}", "exec"), namespace)  # noqa: S102 - the project's own docs
    return namespace

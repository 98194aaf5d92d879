"""The package's layers (``docs/architecture.md``): no import cycle and no import up the layers.

Read from the source with ``ast``. Every import counts: those inside functions, and those under
``if TYPE_CHECKING:`` too (an import only a type checker runs still ties the two modules together,
and hides a cycle that a later runtime import would close). A package's ``__init__`` importing its
modules counts (importing the package runs it); a module importing its own package (or the root)
does not: the package is always imported before its modules, so that is how packages are built.
The layers are packages (and module-name patterns), so sub-packages made under any of them, or
modules moved between them, keep their layer without an edit here.
"""

from __future__ import annotations

import ast
import fnmatch
from pathlib import Path

import swarm_marl

PACKAGE = Path(swarm_marl.__file__).parent
#: The layers from the bottom up: a module imports only from its own layer and the ones below.
#: Each entry is a package or module (with everything under it) or an fnmatch pattern.
LAYERS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("rules", ("swarm_marl.api", "swarm_marl.seeding", "swarm_marl._atomic")),
    ("core", ("swarm_marl.core",)),
    ("tasks", ("swarm_marl.tasks",)),
    ("config", ("swarm_marl.config",)),
    ("engine", ("swarm_marl.engine",)),
    ("envs", ("swarm_marl.envs", "swarm_marl.vector", "swarm_marl._publish", "swarm_marl.aes_flock_v*",
              "swarm_marl")),
    ("rollout", ("swarm_marl.rollout",)),
    ("integrations", ("swarm_marl.integrations",)),
    ("algorithms", ("swarm_marl.algorithms",)),
    ("benchmark", ("swarm_marl.benchmark", "swarm_marl.__main__")),
)


def _modules() -> dict[str, Path]:
    modules = {}
    for file in sorted(PACKAGE.rglob("*.py")):
        parts = ("swarm_marl", *file.relative_to(PACKAGE).with_suffix("").parts)
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        modules[name] = file
    return modules


def _imported(name: str, file: Path, tree: ast.Module) -> set[str]:
    """Every module name an import statement of ``tree`` names (absolute and relative, anywhere)."""
    package = name if file.name == "__init__.py" else name.rpartition(".")[0]
    targets: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            targets.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                module = ".".join([*base, node.module] if node.module else base)
            else:
                module = node.module or ""
            targets.add(module)
            targets.update(f"{module}.{alias.name}" for alias in node.names)
    return targets


def _import_graph(sources: dict[str, str] | None = None) -> dict[str, set[str]]:
    """module -> the package's modules it imports; ``sources`` replaces files' text (the tests' own checks)."""
    modules = _modules()

    def resolve(target: str) -> str | None:
        while target and target not in modules:  # ``from package import name`` of a non-module
            target = target.rpartition(".")[0]
        return target or None

    graph: dict[str, set[str]] = {}
    for name, file in modules.items():
        text = (sources or {}).get(name) or file.read_text(encoding="utf-8")
        targets = _imported(name, file, ast.parse(text))
        resolved = {resolve(t) for t in targets if t == "swarm_marl" or t.startswith("swarm_marl.")}
        graph[name] = {t for t in resolved if t and t != name and not name.startswith(t + ".")}
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    found: list[list[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        for other in sorted(graph[node]):
            if other not in index:
                visit(other)
                low[node] = min(low[node], low[other])
            elif other in stack:
                low[node] = min(low[node], index[other])
        if low[node] == index[node]:
            component = []
            while True:
                member = stack.pop()
                component.append(member)
                if member == node:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return found


def _matches(name: str, entry: str) -> bool:
    if any(c in entry for c in "*?["):
        return fnmatch.fnmatchcase(name, entry)
    if entry == "swarm_marl":  # the root package alone, not everything under it
        return name == entry
    return name == entry or name.startswith(entry + ".")


def layer_of(name: str) -> int | None:
    """The index in LAYERS of the most specific entry that holds ``name`` (None: no layer)."""
    best: tuple[int, int] | None = None
    for level, (_, entries) in enumerate(LAYERS):
        for entry in entries:
            if _matches(name, entry) and (best is None or len(entry) > best[1]):
                best = (level, len(entry))
    return None if best is None else best[0]


def _upward(graph: dict[str, set[str]]) -> list[tuple[str, str, str, str]]:
    found = []
    for name, targets in graph.items():
        for target in targets:
            level, other = layer_of(name), layer_of(target)
            if level is not None and other is not None and other > level:
                found.append((name, LAYERS[level][0], target, LAYERS[other][0]))
    return sorted(found)


def test_every_module_has_a_layer() -> None:
    assert [name for name in _modules() if layer_of(name) is None] == []


def test_no_import_cycles() -> None:
    graph = _import_graph()
    assert "swarm_marl.core" in graph["swarm_marl.tasks.base"]  # read it (imports of the package's API)
    assert _cycles(graph) == []


def test_no_upward_imports() -> None:
    graph = _import_graph()
    assert "swarm_marl.engine" in graph["swarm_marl.vector"]  # read it
    assert _upward(graph) == []


def test_the_checks_see_hidden_and_late_imports() -> None:
    """The two rules catch what the old ones let through: a ``TYPE_CHECKING`` import of the engine
    from a task (the old circle config <-> engine <-> tasks), a function-level import up the layers,
    and a relative one."""
    base = (PACKAGE / "tasks" / "base.py").read_text(encoding="utf-8")
    typing_only = base + "\nfrom typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from swarm_marl.engine import BatchedSwarms\n"
    graph = _import_graph({"swarm_marl.tasks.base": typing_only})
    assert ("swarm_marl.tasks.base", "tasks", "swarm_marl.engine", "engine") in _upward(graph)
    assert any("swarm_marl.tasks.base" in cycle and "swarm_marl.engine.batched" in cycle for cycle in _cycles(graph))
    params = (PACKAGE / "core" / "params.py").read_text(encoding="utf-8")
    late = params + "\ndef _late():\n    from ..config import AESFlockConfig\n    return AESFlockConfig\n"
    assert ("swarm_marl.core.params", "core", "swarm_marl.config", "config") in _upward(
        _import_graph({"swarm_marl.core.params": late}))


def test_tasks_build_on_the_public_core_only() -> None:
    """A task version imports the core's API (``swarm_marl.core`` and its public modules), never its
    compiled internals (``_kernels``, ``backends``) nor anything above the tasks."""
    graph = _import_graph()
    reached = sorted({(name, target) for name, targets in graph.items() if name.startswith("swarm_marl.tasks")
                      for target in targets if target.startswith("swarm_marl.core.")
                      and any(part.startswith("_") or part == "backends" for part in target.split(".")[2:])})
    assert reached == []


def test_the_layers_documented_are_the_tested_ones() -> None:
    doc = (PACKAGE.parent / "docs" / "architecture.md").read_text(encoding="utf-8")
    section = doc.split("## Layers", 1)[1].split("\n## ", 1)[0]
    listed = [line.split("|")[1].strip() for line in section.splitlines()
              if line.startswith("| ") and not line.startswith("| layer") and not line.startswith("|--")]
    assert listed == [name for name, _ in reversed(LAYERS)]


def test_report_keeps_the_names_split_out_of_it() -> None:
    # benchmark/report.py held these before it was split by concern; users may import them from there.
    from swarm_marl.benchmark import collect, markdown, marl_eval, report, scores

    moved = {
        collect: ["MANIFEST_FILE", "RUNTIME_COLUMNS", "Collected", "DamagedRunsError", "collect", "read_manifest",
                  "suite_of"],
        scores: ["AGGREGATE_COLUMNS", "GROUP_KEYS", "SUMMARY_COLUMNS", "aggregate_over_scenarios", "seed_scores",
                 "summarise"],
        markdown: ["HEADLINE_METRICS", "summary_markdown"],
        marl_eval: ["marl_eval_environment", "marl_eval_export", "marl_eval_left_out"],
    }
    for module, names in moved.items():
        for name in names:
            assert getattr(report, name) is getattr(module, name), f"report.{name}"
    assert sorted(report.__all__) == sorted([*(name for names in moved.values() for name in names), "build_report"])

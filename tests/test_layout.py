"""The package's import graph: no import cycles, and no import from the lower layers up into the
algorithms or the benchmark (the rules both sides share live below both: swarm_marl.api,
swarm_marl.seeding); within the lower layers, the physics, the task and the config below the episode
engine, and the engine below the adapters over it. Read from the source with ``ast``, every runtime
import counted, those inside functions too; imports under ``if TYPE_CHECKING:`` never run and are
left out."""

from __future__ import annotations

import ast
from pathlib import Path

import swarm_marl

PACKAGE = Path(swarm_marl.__file__).parent
#: Modules and packages that the algorithms, the benchmark and the integrations build on.
LOWER = ("swarm_marl.api", "swarm_marl.seeding", "swarm_marl.config", "swarm_marl.rollout", "swarm_marl.core",
         "swarm_marl.tasks", "swarm_marl.engine", "swarm_marl.envs", "swarm_marl.vector")
UPPER = ("swarm_marl.algorithms", "swarm_marl.benchmark", "swarm_marl.integrations")
#: The lower layers from the bottom up: a module imports from its own layer or the ones below it.
#: ``core.torch_backend`` reads the config, so the config shares the bottom layer with what it holds.
ENGINE_LAYERS = (("swarm_marl.core", "swarm_marl.tasks", "swarm_marl.config"), ("swarm_marl.engine",),
                 ("swarm_marl.envs", "swarm_marl.vector"))


def _modules() -> dict[str, Path]:
    modules = {}
    for file in sorted(PACKAGE.rglob("*.py")):
        parts = ("swarm_marl", *file.relative_to(PACKAGE).with_suffix("").parts)
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        modules[name] = file
    return modules


def _import_graph() -> dict[str, set[str]]:
    modules = _modules()

    def resolve(target: str) -> str | None:
        while target and target not in modules:  # ``from package import name`` of a non-module
            target = target.rpartition(".")[0]
        return target or None

    graph: dict[str, set[str]] = {}
    for name, file in modules.items():
        tree = ast.parse(file.read_text(encoding="utf-8"))
        typing_only = {
            id(inner)
            for node in ast.walk(tree)
            if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test)
            for statement in node.body
            for inner in ast.walk(statement)
        }
        targets: set[str] = set()
        for node in ast.walk(tree):
            if id(node) in typing_only:
                continue
            if isinstance(node, ast.Import):
                targets.update(alias.name for alias in node.names)
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                targets.add(node.module)
                targets.update(f"{node.module}.{alias.name}" for alias in node.names)
        resolved = {resolve(t) for t in targets if t.startswith("swarm_marl")}
        # a package importing its own modules (or a module its package) is how packages are built
        graph[name] = {t for t in resolved if t and t != name and not t.startswith(name + ".")
                       and not name.startswith(t + ".")}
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


def _within(name: str, prefixes: tuple[str, ...]) -> bool:
    return any(name == prefix or name.startswith(prefix + ".") for prefix in prefixes)


def test_no_import_cycles() -> None:
    graph = _import_graph()
    assert "swarm_marl.algorithms.registry" in graph.get("swarm_marl.algorithms.policy_io", set())  # read it
    assert _cycles(graph) == []


def test_no_upward_imports() -> None:
    upward = sorted((name, target) for name, targets in _import_graph().items() if _within(name, LOWER)
                    for target in targets if _within(target, UPPER))
    assert upward == []


def _layer(name: str) -> int | None:
    return next((level for level, layer in enumerate(ENGINE_LAYERS) if _within(name, layer)), None)


def test_engine_between_physics_and_adapters() -> None:
    graph = _import_graph()
    assert "swarm_marl.engine" in graph.get("swarm_marl.vector", set())  # read it
    upward = sorted((name, target) for name, targets in graph.items() if (level := _layer(name)) is not None
                    for target in targets if (other := _layer(target)) is not None and other > level)
    assert upward == []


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

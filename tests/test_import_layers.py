"""The packages' layers, checked over the import graph (every module's imports parsed with `ast`,
the imports inside functions included, since they run as surely as the top-level ones).

From the bottom up: schemas <- stages <- catalog, reports <- pipeline <- cli (pipeline/cli.py and
pipeline/commands/). A module imports only its own layer and the layers below it:
- schemas imports nothing of ours but schemas;
- stages never imports pipeline, catalog or reports (the domain knows nothing of the engine);
- catalog and reports read results (Parquet files, the catalog, a ledger they are handed) and
  import only schemas and stages (reports also the catalog): never pipeline, hence never its
  engine or steps;
- inside pipeline: the engine imports nothing else of pipeline; sources (what a workspace reads)
  sits below the steps, the steps below the workspace, and nothing but the command line imports
  pipeline.cli or pipeline.commands.
Inside stages the subpackages are layered too (STAGES_LAYERS): a subpackage imports the
top-level stages modules (session, errors, segments, ...) and the subpackages of lower layers,
never a sibling above it. No two of our modules import each other, directly or round a cycle.
"""

from __future__ import annotations

import ast
from functools import cache
from pathlib import Path

import pytest

from pipeline.steps import PIPELINE

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("schemas", "stages", "catalog", "reports", "pipeline")
CLI = ("pipeline.cli", "pipeline.commands", "pipeline.demo")

# What each top-level package may import of ours (besides itself).
ALLOWED = {
    "schemas": set(),
    "stages": {"schemas"},
    "catalog": {"schemas", "stages"},
    "reports": {"schemas", "stages", "catalog"},
    "pipeline": {"schemas", "stages", "catalog", "reports"},
}

# stages/ subpackages from the bottom up; one may import those of earlier layers only. The
# top-level stages modules (stages/*.py) are below them all and import no subpackage.
STAGES_LAYERS = (
    {"crf", "baselines", "evaluation", "ingest"},
    {"features"},
    {"activity"},  # describes a session by its labels and segment features
    {"detection"},
    {"segmentation"},
    {"anticipation"},
    {"response"},
    {"export"},
)

# pipeline modules below the steps (and the steps below everything else that is not the engine).
PIPELINE_ORDER = ("pipeline.engine", "pipeline.sources", "pipeline.steps", "pipeline.workspace")


def module_files() -> dict[str, Path]:
    modules = {}
    for package in PACKAGES:
        for path in (ROOT / package).rglob("*.py"):
            parts = path.relative_to(ROOT).with_suffix("").parts
            modules[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return modules


MODULES = module_files()


def imported(name: str, modules: dict[str, Path]) -> str | None:
    """The module of ours that `name` (a module, or a name inside one) is, or None."""
    while name and name not in modules:
        name = name.rpartition(".")[0]
    return name or None


def imports_of(source: str, module: str, is_package: bool, modules: dict[str, Path]) -> set[str]:
    """Our modules that `source` (the text of `module`) imports, wherever the import statement is."""
    found = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                package = module.split(".")[: len(module.split(".")) - node.level + is_package]
                base = ".".join([*package, *([base] if base else [])])
            names = [f"{base}.{alias.name}" for alias in node.names]
        else:
            continue
        found.update(m for m in (imported(n, modules) for n in names) if m is not None and m != module)
    return found


@cache
def graph() -> dict[str, frozenset[str]]:
    return {
        module: frozenset(imports_of(path.read_text(), module, path.name == "__init__.py", MODULES))
        for module, path in MODULES.items()
    }


def layer_violations(edges: dict[str, frozenset[str]]) -> list[str]:
    """Every import that breaks a rule of the module docstring, as 'importer -> imported: why'."""
    bad = []
    for module, targets in edges.items():
        top = module.split(".")[0]
        for target in targets:
            other = target.split(".")[0]
            why = None
            if other != top and other not in ALLOWED[top]:
                why = f"{top} must not import {other}"
            elif top == "stages" == other:
                why = stages_violation(module, target)
            elif top == "pipeline" == other:
                why = pipeline_violation(module, target)
            if why:
                bad.append(f"{module} -> {target}: {why}")
    return sorted(bad)


def stages_layer(module: str) -> int | None:
    """The layer of a stages module's subpackage (None for a top-level stages module)."""
    parts = module.split(".")
    if len(parts) < 2 or parts[1] not in {p for layer in STAGES_LAYERS for p in layer}:
        if len(parts) > 2:
            raise AssertionError(f"stages.{parts[1]} is in no layer: add it to STAGES_LAYERS")
        return None
    return next(i for i, layer in enumerate(STAGES_LAYERS) if parts[1] in layer)


def stages_violation(module: str, target: str) -> str | None:
    if module.split(".")[:2] == target.split(".")[:2]:
        return None
    mine, theirs = stages_layer(module), stages_layer(target)
    if theirs is None:
        return None
    if mine is None:
        return "a top-level stages module imports no subpackage"
    if theirs >= mine:
        return f"stages.{target.split('.')[1]} is not below stages.{module.split('.')[1]} (STAGES_LAYERS)"
    return None


def within(module: str, prefix: str) -> bool:
    return module == prefix or module.startswith(prefix + ".")


def pipeline_rank(module: str) -> int:
    """The index in PIPELINE_ORDER, or its length for the rest of pipeline (workflow, cli...)."""
    return next((i for i, p in enumerate(PIPELINE_ORDER) if within(module, p)), len(PIPELINE_ORDER))


def pipeline_violation(module: str, target: str) -> str | None:
    if any(within(target, c) for c in CLI) and not any(within(module, c) for c in CLI):
        return "only the command line imports the command line"
    if pipeline_rank(target) > pipeline_rank(module):
        return f"{target} sits above {module} ({' < '.join(PIPELINE_ORDER)} < the rest)"
    return None


def cycles(edges: dict[str, frozenset[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan's algorithm)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    found = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        for nxt in sorted(edges.get(node, ())):
            if nxt not in index:
                visit(nxt)
                low[node] = min(low[node], low[nxt])
            elif nxt in stack:
                low[node] = min(low[node], index[nxt])
        if low[node] == index[node]:
            component = []
            while True:
                member = stack.pop()
                component.append(member)
                if member == node:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for node in sorted(edges):
        if node not in index:
            visit(node)
    return found


def test_the_graph_sees_top_level_function_level_and_relative_imports() -> None:
    modules = {"pipeline": Path(), "pipeline.steps": Path(), "pipeline.steps.fit": Path(), "stages.errors": Path()}
    source = "import pipeline.steps.fit\ndef f():\n    from stages.errors import UsageError\n    from . import fit\n"
    assert imports_of(source, "pipeline.steps", True, modules) == {"pipeline.steps.fit", "stages.errors"}


def test_no_module_imports_a_layer_above_it() -> None:
    assert layer_violations(graph()) == []


@pytest.mark.parametrize(
    ("importer", "imported_module", "why"),
    [
        ("stages.detection.model", "pipeline.workspace", "stages must not import pipeline"),
        ("schemas.vocab", "stages.session", "schemas must not import stages"),
        ("reports.report", "pipeline.engine.ledger", "reports must not import pipeline"),
        ("stages.evaluation.metrics", "stages.segmentation.vote", "stages.segmentation is not below"),
        ("stages.segments", "stages.crf.graph", "a top-level stages module imports no subpackage"),
        ("pipeline.engine.graph", "pipeline.steps", "pipeline.steps sits above pipeline.engine.graph"),
        ("pipeline.steps.simulate", "pipeline.workspace", "pipeline.workspace sits above"),
        ("pipeline.workflow", "pipeline.commands.run", "only the command line imports the command line"),
    ],
)
def test_an_upward_import_is_named(importer: str, imported_module: str, why: str) -> None:
    edges = dict(graph())
    edges[importer] = edges[importer] | {imported_module}
    (violation,) = layer_violations(edges)
    assert violation.startswith(f"{importer} -> {imported_module}: ") and why in violation


def test_no_import_cycle() -> None:
    assert cycles(graph()) == []
    assert cycles({"a": frozenset({"b"}), "b": frozenset({"c"}), "c": frozenset({"a"}), "d": frozenset()}) == [
        ["a", "b", "c"]
    ]


def covered(module: str, code: tuple[str, ...]) -> bool:
    return any(within(module, c) for c in code)


@pytest.mark.parametrize("step", PIPELINE, ids=lambda s: s.name)
def test_a_step_declares_the_stages_code_it_runs(step) -> None:
    """`code` covers the step's module and every stages module it reaches, so that editing any of
    them makes `status` warn (stages.errors holds exception types only, stages.disk only names a
    full disk in an error, neither changes what a step writes; a schemas change bumps
    SCHEMA_VERSION, which is in every key)."""
    module = step.func.__module__
    reached, todo = set(), [module]
    while todo:
        current = todo.pop()
        if current not in reached:
            reached.add(current)
            todo.extend(t for t in graph()[current] if t.startswith("stages."))
    missing = sorted(m for m in reached - {"stages.errors", "stages.disk"} if not covered(m, step.code))
    assert covered(module, step.code) and missing == []

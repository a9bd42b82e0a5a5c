"""The package's layers: each module imports only from its own layer or the layers below it, and no import, at the
top of a module or inside a function, closes a circle. A new module is placed in a layer here, or this test fails."""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "acteach"

LAYERS = {
    "foundations": {"errors", "settings", "specs", "experiments", "envs", "cpu", "matmul", "progress", "record",
                    "results", "stats", "returns", "rules"},
    "agents": {"a2c", "networks", "collection", "lanes", "algorithms"},
    "running": {"cache", "store", "schedule", "cluster", "runner", "sweeps", "studies"},
    "analysis": {"evidence", "original", "reproduction", "report"},
    "exhibits": {"plots", "diagrams", "strategies", "variance", "provenance", "notebook"},
    "interface": {"cli", "__main__", "__init__"},
}
"""From the bottom up: what an experiment and a run are, and the math both agents share; the readable agent and the
engine; running experiments (the cache, the workers, Ray, sweeps); the analysis of runs against each other and the 2019
runs; what the book's pages show; the command line and the package's face."""

READABLE_AGENT = {"a2c"}
ENGINE = {"networks", "collection", "lanes", "algorithms"}


def imports(module: str) -> set[str]:
    """The acteach modules that ``module`` imports anywhere in its code."""
    found = set()
    for node in ast.walk(ast.parse((PACKAGE / f"{module}.py").read_text())):
        if isinstance(node, ast.ImportFrom) and node.level == 1:
            found.update([node.module.split(".")[0]] if node.module else [alias.name for alias in node.names])
        elif isinstance(node, ast.ImportFrom) and (node.module or "").startswith("acteach."):
            found.add(node.module.split(".")[1])
        elif isinstance(node, ast.Import):
            found.update(alias.name.split(".")[1] for alias in node.names if alias.name.startswith("acteach."))
    return found - {module}


MODULES = sorted(path.stem for path in PACKAGE.glob("*.py"))
LAYER_OF = {module: index for index, members in enumerate(LAYERS.values()) for module in members}


def test_every_module_has_one_layer():
    placed = [module for members in LAYERS.values() for module in members]
    assert sorted(placed) == MODULES


@pytest.mark.parametrize("module", MODULES)
def test_a_module_imports_only_its_own_layer_and_the_layers_below(module):
    above = {imported for imported in imports(module) if LAYER_OF[imported] > LAYER_OF[module]}
    assert not above, f"{module} ({list(LAYERS)[LAYER_OF[module]]}) imports from above: {sorted(above)}"


def test_the_readable_agent_and_the_engine_share_only_the_foundations():
    assert not imports("a2c") & ENGINE
    assert not set().union(*map(imports, ENGINE)) & READABLE_AGENT


def circle(graph: dict[str, set[str]]) -> list[str] | None:
    """A circle of imports in ``graph`` (module -> what it imports), as the modules around it, or None."""
    finished = set()

    def visit(module, path):
        if module in path:
            return path[path.index(module):] + [module]
        if module in finished:
            return None
        for imported in sorted(graph[module]):
            found = visit(imported, path + [module])
            if found:
                return found
        finished.add(module)
        return None

    return next((found for found in map(lambda module: visit(module, []), sorted(graph)) if found), None)


def test_no_import_closes_a_circle():
    found = circle({module: imports(module) for module in MODULES})
    assert found is None, f"import circle: {' -> '.join(found)}"


def test_a_circle_is_found_however_far_round_it_goes():
    assert circle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": set()}) == ["a", "b", "c", "a"]
    assert circle({"a": {"b"}, "b": set()}) is None

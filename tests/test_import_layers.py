"""The layers of the project, read from the source with ``ast`` (nothing is imported).

    pyutils            the ground floor: analytical solutions, correlations, I/O, OpenFOAM helpers
    parscale, liggghts  the two engines (intra-particle solver, DEM bed); neither imports the other
    coupling           the coupled bed: imports the three above
    stages             the ./Allrun stages: import everything, imported by nothing of the library

A module may import only from its own package and the layers below it (docs/ARCHITECTURE.md),
and no chain of imports between project modules may lead back to where it started.
"""
import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("pyutils", "parscale", "liggghts", "coupling", "stages")
#: package -> the project packages it may import (besides itself)
MAY_IMPORT = {
    "pyutils": set(),
    "parscale": {"pyutils"},
    "liggghts": {"pyutils"},
    "coupling": {"pyutils", "parscale", "liggghts"},
    "stages": {"pyutils", "parscale", "liggghts", "coupling"},
}


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _modules() -> dict[str, Path]:
    modules = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            if "build" not in path.relative_to(ROOT).parts:
                modules[_module_name(path)] = path
    return modules


def import_graph() -> dict[str, set[str]]:
    """module -> the project modules it imports (at the top or inside functions)."""
    modules = _modules()
    graph = {}
    for name, path in modules.items():
        targets = set()
        tree = ast.parse(path.read_text(), str(path))
        typing_only = {id(inner) for node in ast.walk(tree) if isinstance(node, ast.If)
                       and getattr(node.test, "id", None) == "TYPE_CHECKING"
                       for inner in ast.walk(node)}  # annotations: not imported at run time
        for node in ast.walk(tree):
            if id(node) in typing_only:
                continue
            if isinstance(node, ast.Import):
                candidates = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level:  # relative import: resolve against this module's package
                    base = name.split(".")[: -1 if path.name != "__init__.py" else None]
                    base = base[: len(base) - node.level + 1]
                    source = ".".join(base + ([node.module] if node.module else []))
                else:
                    source = node.module
                # "from package import submodule" needs the submodule, not the package's
                # __init__ (which Python has started before any of its submodules)
                candidates = [f"{source}.{alias.name}" if f"{source}.{alias.name}" in modules
                              else source for alias in node.names]
            else:
                continue
            for candidate in candidates:
                if candidate in modules and candidate != name:
                    targets.add(candidate)
        graph[name] = targets
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Every strongly connected component of more than one module (Tarjan)."""
    index, low, stack, on_stack, found = {}, {}, [], set(), []

    def visit(node):
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for target in graph[node]:
            if target not in index:
                visit(target)
                low[node] = min(low[node], low[target])
            elif target in on_stack:
                low[node] = min(low[node], index[target])
        if low[node] == index[node]:
            component = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.append(member)
                if member == node:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return found


def test_the_graph_sees_the_known_imports():
    graph = import_graph()
    assert "stages.allrun" in graph and "coupling.bed" in graph["stages.coupled_bed"]
    assert "liggghts.case" in graph["liggghts.rate_study"]
    assert _cycles({"a": {"b"}, "b": {"a"}, "c": {"a"}}) == [["a", "b"]]  # the check can fail


def test_no_import_cycles_between_project_modules():
    assert _cycles(import_graph()) == []


def test_every_package_imports_only_the_layers_below_it():
    wrong = sorted(f"{module} -> {target}" for module, targets in import_graph().items()
                   for target in targets
                   if target.split(".")[0] != module.split(".")[0]
                   and target.split(".")[0] not in MAY_IMPORT[module.split(".")[0]])
    assert wrong == []

"""The house's data flow, checked on the source: ``flow`` -> ``fiber`` -> ``transport`` ->
``validation``, no import back up and no import cycle between modules (function-level imports
count: they are the same dependency, only deferred)."""
import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
LAYERS = ("flow", "fiber", "transport", "validation")


def _modules() -> dict[str, Path]:
    out = {}
    for top in LAYERS:
        for p in (ROOT / top).rglob("*.py"):
            parts = list(p.relative_to(ROOT).with_suffix("").parts)
            out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = p
    return out


def _imports(mod: str, path: Path, mods: dict[str, Path]) -> set[str]:
    """Modules of this project that ``mod`` imports anywhere in its source."""
    package = mod.split(".") if path.name == "__init__.py" else mod.split(".")[:-1]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            prefix = ".".join(package[:len(package) - node.level + 1] + [node.module or ""]
                              ) if node.level else node.module
            prefix = prefix.rstrip(".")
            names = [prefix] + [f"{prefix}.{a.name}" for a in node.names]
        else:
            continue
        for name in names:
            while name and name not in mods:
                name = name.rpartition(".")[0]
            # a module's own package (and its ancestors) is imported implicitly anyway
            if name and name != mod and not mod.startswith(name + "."):
                found.add(name)
    return found


def _graph() -> dict[str, set[str]]:
    mods = _modules()
    return {m: _imports(m, p, mods) for m, p in mods.items()}


def test_no_import_goes_back_up_the_layers():
    rank = {top: i for i, top in enumerate(LAYERS)}
    upward = sorted(f"{m} -> {d}" for m, deps in _graph().items() for d in deps
                    if rank[d.split(".")[0]] > rank[m.split(".")[0]])
    assert upward == []


def test_no_import_cycles():
    graph = _graph()
    index, low, stack, on_stack, cycles = {}, {}, [], set(), []

    def visit(v):  # Tarjan's strongly connected components
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while not comp or comp[-1] != v:
                comp.append(stack.pop())
                on_stack.discard(comp[-1])
            if len(comp) > 1:
                cycles.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    assert cycles == []


def test_the_checker_sees_imports():
    """The graph is not empty by accident (relative, absolute and deferred imports found)."""
    graph = _graph()
    assert "flow.table" in graph["flow.table_store"]          # from .table import FORMAT
    assert "flow.version" in graph["fiber.output"]            # from flow.version import ...
    assert "fiber.run" in graph["validation.scenes"]          # deferred, inside a function

"""The package's layout: each stage imports only the stages below it, no module imports another
back up the chain or in a cycle (lazy imports inside functions included), nothing at run time
imports the numpy references, no module is above 400 lines, and ``import neuroavoid`` loads
neither scipy nor matplotlib.

Read from the source with ``ast`` (nothing is imported), so a broken module still gets a clear
verdict.  Run alone: ``python -m pytest tests/test_layers.py``.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "neuroavoid"

#: The stages, lowest first: a module may import its own stage and those before it.
LAYERS = (
    ("errors", "version"),
    ("geometry",),
    ("arm",),
    ("control",),
    ("sim",),
    ("reference",),  # the numpy references: may use every stage of the run, none uses them
    ("report",),
    ("campaign",),
    ("testing",),
    ("cli", "__main__"),
)
MAX_LINES = 400


def _rank(module: str) -> int:
    """The layer of a dotted module name under ``neuroavoid`` (the package itself: the top)."""
    parts = module.split(".")
    if len(parts) == 1:
        return len(LAYERS)  # neuroavoid/__init__.py: the public API, above everything
    if parts[1] == "examples":
        return len(LAYERS) + 1  # users of the public API; nothing imports them
    for rank, names in enumerate(LAYERS):
        if parts[1] in names:
            return rank
    raise AssertionError(f"module {module} is in no layer; add its stage to LAYERS")


def _modules() -> dict[str, Path]:
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE.parent).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def _imports(path: Path, modules: dict[str, Path]) -> set[str]:
    """The package modules ``path`` imports anywhere in its source (top level or lazily)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            # "from neuroavoid.sim import loop" imports the module neuroavoid.sim.loop; "from
            # neuroavoid.sim.loop import run_loop" the module itself.
            subs = [f"{node.module}.{a.name}" for a in node.names]
            names = [n for n in subs if n in modules] or [node.module]
        else:
            continue
        for name in names:
            if name in modules:
                found.add(name)
    return found


def _graph() -> dict[str, set[str]]:
    modules = _modules()
    graph = {}
    for name, path in modules.items():
        deps = _imports(path, modules)
        graph[name] = {d for d in deps if d != name}
    return graph


def test_no_import_goes_up_a_layer():
    bad = []
    for module, deps in _graph().items():
        for dep in deps:
            if dep.count(".") == 1 and (PACKAGE / dep.split(".")[1] / "__init__.py").exists():
                continue  # a package's __init__ (its docstring; subpackage __init__ import nothing)
            if _rank(dep) > _rank(module):
                bad.append(f"{module} imports {dep}")
    assert not bad, "imports back up the layers:\n" + "\n".join(sorted(bad))


def test_subpackage_inits_import_nothing_above_themselves():
    graph = _graph()
    for names in LAYERS:
        for name in names:
            package = f"neuroavoid.{name}"
            if package in graph:
                assert all(_rank(d) <= _rank(package) for d in graph[package]), package


def test_no_import_cycle():
    graph = _graph()
    state: dict[str, int] = {}
    stack: list[str] = []
    cycles = []

    def visit(node: str) -> None:
        state[node] = 1
        stack.append(node)
        for dep in sorted(graph.get(node, ())):
            if state.get(dep) == 1:
                cycles.append(stack[stack.index(dep) :] + [dep])
            elif dep not in state:
                visit(dep)
        stack.pop()
        state[node] = 2

    for node in sorted(graph):
        if node not in state:
            visit(node)
    assert not cycles, "import cycles:\n" + "\n".join(" -> ".join(c) for c in cycles)


def test_the_runtime_does_not_import_the_references():
    bad = [
        f"{module} imports {dep}"
        for module, deps in _graph().items()
        if not module.startswith("neuroavoid.reference")
        for dep in deps
        if dep.startswith("neuroavoid.reference")
    ]
    assert not bad, "\n".join(bad)


def test_no_module_above_400_lines():
    long = {
        str(path.relative_to(PACKAGE.parent)): n
        for path in PACKAGE.rglob("*.py")
        if (n := len(path.read_text().splitlines())) > MAX_LINES
    }
    assert not long, f"modules above {MAX_LINES} lines: {long}"


def test_import_neuroavoid_loads_neither_scipy_nor_matplotlib():
    code = (
        "import sys, neuroavoid; "
        "print(sorted(m for m in sys.modules if m.split('.')[0] in ('scipy', 'matplotlib')))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout

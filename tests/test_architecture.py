"""The shape of the code: no import cycle among the project's modules, and no module too long to read.

The import graph is read with :mod:`ast`, not by importing: every ``import`` and
``from … import`` of a project module counts, at the top of a file or inside a
function (a lazy import only postpones a cycle to the first call that takes it).
``from package import name`` is an edge to ``package.name`` when that is a
module, else to the package itself (its ``__init__``).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ("spacecapture_env", "baselines", "agents")
MAX_LINES = 500  # per module: beyond it a file has more than one job (split it along its seams)


def project_modules(root: Path = REPO) -> dict[str, Path]:
    """{dotted module name: file} of every ``.py`` file under the project's packages."""
    modules = {}
    for package in PACKAGES:
        for path in sorted((root / package).rglob("*.py")):
            parts = list(path.relative_to(root).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            modules[".".join(parts)] = path
    return modules


def _owner(name: str, modules: dict[str, Path]) -> str | None:
    """The longest prefix of the dotted ``name`` that is a project module, or None (a third-party import)."""
    parts = name.split(".")
    for end in range(len(parts), 0, -1):
        candidate = ".".join(parts[:end])
        if candidate in modules:
            return candidate
    return None


def imported_modules(module: str, path: Path, modules: dict[str, Path]) -> set[str]:
    """Project modules that ``module`` (the file ``path``) imports anywhere in its code."""
    found: set[str] = set()
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative: strip the module itself (not a package's __init__), then level − 1 parents
                base = module.split(".")
                if path.name != "__init__.py":
                    base = base[:-1]
                base = base[: len(base) - (node.level - 1)]
                prefix = ".".join([*base, *([node.module] if node.module else [])])
            else:
                prefix = node.module or ""
            names = [f"{prefix}.{a.name}" if f"{prefix}.{a.name}" in modules else prefix for a in node.names]
        else:
            continue
        for name in names:
            owner = _owner(name, modules)
            if owner is not None and owner != module:
                found.add(owner)
    return found


def import_graph(root: Path = REPO) -> dict[str, set[str]]:
    """{module: the project modules it imports}."""
    modules = project_modules(root)
    return {name: imported_modules(name, path, modules) for name, path in modules.items()}


def find_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """One cycle (as a path ``a → b → … → a``) per strongly connected component of more than one module."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components: list[set[str]] = []

    def visit(start: str) -> None:
        # Tarjan's algorithm, iterative: the graph is small, but recursion depth should not depend on it.
        work = [(start, iter(sorted(graph[start])))]
        index[start] = low[start] = len(index)
        stack.append(start)
        on_stack.add(start)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = len(index)
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph[child]))))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                component = set()
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.add(member)
                    if member == node:
                        break
                if len(component) > 1:
                    components.append(component)

    for name in sorted(graph):
        if name not in index:
            visit(name)
    return [_cycle_path(graph, component) for component in components]


def _cycle_path(graph: dict[str, set[str]], component: set[str]) -> list[str]:
    """A shortest cycle through the component's first module (breadth-first within the component)."""
    start = min(component)
    parents: dict[str, str | None] = {start: None}
    frontier = [start]
    while frontier:
        following = []
        for node in frontier:
            for child in sorted(graph[node] & component):
                if child == start:
                    path = [node]
                    while (parent := parents[path[-1]]) is not None:
                        path.append(parent)
                    return [*reversed(path), start]
                if child not in parents:
                    parents[child] = node
                    following.append(child)
        frontier = following
    raise AssertionError(f"no cycle in component {sorted(component)}")  # pragma: no cover


# --------------------------------------------------------------------------- the checker itself
def _write(root: Path, files: dict[str, str]) -> None:
    for name, text in files.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)


def test_the_checker_sees_lazy_relative_and_package_imports(tmp_path):
    _write(
        tmp_path,
        {
            "agents/__init__.py": "",
            "agents/a.py": "def f():\n    from .b import g\n",  # lazy, relative
            "agents/b.py": "import agents.c\n",  # absolute
            "agents/c.py": "from agents import a\n",  # a submodule through its package
            "agents/d.py": "from . import helper_name\nimport numpy\n",  # a name of the package, a library
            "baselines/__init__.py": "from .e import E\n",
            "baselines/e.py": "from spacecapture_env.f import F\n",
            "spacecapture_env/__init__.py": "",
            "spacecapture_env/f.py": "x = 1\n",
        },
    )
    graph = import_graph(tmp_path)
    assert graph["agents.a"] == {"agents.b"} and graph["agents.b"] == {"agents.c"}
    assert graph["agents.c"] == {"agents.a"} and graph["agents.d"] == {"agents"}
    assert graph["baselines"] == {"baselines.e"} and graph["baselines.e"] == {"spacecapture_env.f"}
    assert find_cycles(graph) == [["agents.a", "agents.b", "agents.c", "agents.a"]]
    (tmp_path / "agents/c.py").write_text("x = 1\n")
    assert find_cycles(import_graph(tmp_path)) == []


def test_a_package_importing_its_module_that_imports_the_package_is_a_cycle(tmp_path):
    _write(tmp_path, {"baselines/__init__.py": "from .p import P\n", "baselines/p.py": "from baselines import Q\n"})
    assert find_cycles(import_graph(tmp_path)) == [["baselines", "baselines.p", "baselines"]]


# --------------------------------------------------------------------------- the project
def test_no_import_cycle_among_the_project_modules():
    graph = import_graph()
    assert {"agents.evaluate", "agents.rollout", "spacecapture_env.env", "baselines.policies"} <= set(graph)
    cycles = find_cycles(graph)
    assert not cycles, "import cycles (lazy imports count): " + "; ".join(" → ".join(c) for c in cycles)


@pytest.mark.parametrize("package", PACKAGES)
def test_no_module_is_longer_than_500_lines(package):
    too_long = {
        str(path.relative_to(REPO)): n
        for path in sorted((REPO / package).rglob("*.py"))
        if (n := len(path.read_text(encoding="utf-8").splitlines())) > MAX_LINES
    }
    assert not too_long, f"modules over {MAX_LINES} lines (split each along its seams): {too_long}"

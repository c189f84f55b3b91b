"""The layers have one direction (docs/architecture.md): core <- simulation <- shells and tools.

The import graph is read with ``ast`` from the source, function-level imports included, so a
lazy import cannot hide a cycle or an upward edge.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("flexlink_control", "flexlink_sim")

CORE, SIMULATION, SHELL = 0, 1, 2
LAYER_NAMES = {CORE: "core", SIMULATION: "simulation", SHELL: "shells and tools"}
#: The path says the room: a module's layer is that of the longest of these prefixes naming it.
#: A module directly in flexlink_control/ (beside the subpackages) has none: the test says so.
LAYER_RULES = {
    "flexlink_control.core": CORE,  # model, design, law, guards, parameters: no ROS, no plant
    "flexlink_control.sim": SIMULATION,  # the plant, closed-loop runners, the one builder
    "flexlink_control.tools": SIMULATION,  # design by simulation, identification, comparison
    "flexlink_control.io": SHELL,  # bags, recordings, figures, animations
    "flexlink_control.cli": SHELL,  # the flexlink command
    "flexlink_control.nodes": SHELL,  # the ROS nodes
    "flexlink_sim": SHELL,  # the plant_sim node
}
#: the package itself (its __init__: the BLAS thread setting and the version)
PACKAGE_LAYER = {"flexlink_control": CORE}


def layer_of(name: str) -> int | None:
    if name in PACKAGE_LAYER:
        return PACKAGE_LAYER[name]
    best = max(
        (p for p in LAYER_RULES if name == p or name.startswith(p + ".")), key=len, default=None
    )
    return None if best is None else LAYER_RULES[best]


#: Third-party packages the core may import (ament_index_python: only to find config/;
#: control: python-control's system norms).
CORE_EXTERNAL = {"numpy", "scipy", "yaml", "ament_index_python", "control"}


def module_files() -> dict[str, Path]:
    out = {}
    for pkg in PACKAGES:
        for f in sorted((ROOT / pkg).rglob("*.py")):
            parts = list(f.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = f
    return out


#: Every module's layer, from the rules above.
LAYERS = {n: layer_of(n) for n in module_files()}


def imports_of(name: str, path: Path, known: set[str]) -> tuple[set[str], set[str]]:
    """(internal modules, external top-level packages) imported anywhere in the module."""
    is_pkg = path.name == "__init__.py"
    base = name.split(".") if is_pkg else name.split(".")[:-1]
    internal, external = set(), set()

    def add(target: str) -> None:
        top = target.split(".")[0]
        if top not in PACKAGES:
            external.add(top)
            return
        while target and target not in known:  # a name inside a module: the module
            target = target.rpartition(".")[0]
        if target and target != name:
            internal.add(target)

    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            for a in node.names:
                add(a.name)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                pkg = base[: len(base) - node.level + 1]
                mod = ".".join(pkg + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            for a in node.names:  # `from pkg import submodule` imports the submodule
                sub = f"{mod}.{a.name}"
                add(sub if sub in known else mod)
    return internal, external


@pytest.fixture(scope="module")
def graph():
    files = module_files()
    known = set(files)
    edges, ext = {}, {}
    for name, path in files.items():
        edges[name], ext[name] = imports_of(name, path, known)
    return edges, ext


def test_every_module_has_a_layer(graph):
    edges, _ = graph
    missing = sorted(n for n in edges if layer_of(n) is None)
    assert not missing, f"put these modules in a subpackage of LAYER_RULES: {missing}"
    assert set(LAYERS) == set(edges)


def test_no_upward_import(graph):
    edges, _ = graph
    up = [
        f"{a} ({LAYER_NAMES[LAYERS[a]]}) imports {b} ({LAYER_NAMES[LAYERS[b]]})"
        for a, targets in edges.items()
        for b in targets
        if LAYERS[b] > LAYERS[a]
    ]
    assert not up, "upward imports:\n" + "\n".join(sorted(up))


def test_core_package_never_imports_the_sim_package(graph):
    edges, _ = graph
    bad = [
        (a, b)
        for a, t in edges.items()
        for b in t
        if a.startswith("flexlink_control") and b.startswith("flexlink_sim")
    ]
    assert not bad, bad


def test_the_simulation_never_imports_the_tools(graph):
    """sim runs closed loops; tools (identification, tuning, comparison) use it, never the
    other way (issue 36: sim/simulate.py imported tools.identify for one function)."""
    edges, _ = graph
    bad = [
        (a, b)
        for a, t in edges.items()
        for b in t
        if a.startswith("flexlink_control.sim") and b.startswith("flexlink_control.tools")
    ]
    assert not bad, bad


def test_no_import_cycle(graph):
    edges, _ = graph
    # Tarjan's strongly connected components.
    index, low, on, stack, sccs, counter = {}, {}, set(), [], [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in edges[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                sccs.append(sorted(comp))

    for v in sorted(edges):
        if v not in index:
            visit(v)
    assert not sccs, f"import cycles: {sccs}"


def test_core_imports_no_ros_no_plotting(graph):
    _, ext = graph
    bad = {
        m: sorted(e - CORE_EXTERNAL - _stdlib())
        for m, e in ext.items()
        if LAYERS[m] == CORE and e - CORE_EXTERNAL - _stdlib()
    }
    assert not bad, f"core modules import outside numpy/scipy/yaml/control: {bad}"


def test_the_graph_sees_function_level_imports(tmp_path):
    """The reader itself: a lazy import inside a function is an edge."""
    f = tmp_path / "m.py"
    f.write_text("def f():\n    from flexlink_control.sim import plant\n    import rclpy\n")
    internal, external = imports_of(
        "flexlink_control.core.model", f, {"flexlink_control", "flexlink_control.sim.plant"}
    )
    assert internal == {"flexlink_control.sim.plant"} and external == {"rclpy"}


def _stdlib() -> set[str]:
    import sys

    return set(sys.stdlib_module_names) | {"__future__"}


def test_no_words_of_history_in_the_code():
    """The code says what it does, not which issue asked for it: no "issue N" in the packages'
    sources (the history is in the commits and the issues)."""
    import re

    hits = [
        f"{name}:{n}"
        for name, f in module_files().items()
        for n, line in enumerate(f.read_text().splitlines(), 1)
        if re.search(r"\bissue\s*#?\d+", line, re.IGNORECASE)
    ]
    assert not hits, hits


def _folder(name: str, path: Path) -> str:
    """The folder a module is in (a package's __init__: the package's own folder)."""
    parts = name.split(".")
    return ".".join(parts if path.name == "__init__.py" else parts[:-1])


def test_no_two_folders_import_each_other(graph):
    """Layers at the level of folders: of any two folders of the packages, at most one imports
    the other (today's core/ packages stack one above another; before, core/ and core/model/ and
    core/planning/ imported each other through the helpers in core/ itself)."""
    files = module_files()
    edges, _ = graph
    deps: dict[str, set[str]] = {}
    for a, targets in edges.items():
        fa = _folder(a, files[a])
        for b in targets:
            fb = _folder(b, files[b])
            if fa != fb:
                deps.setdefault(fa, set()).add(fb)
    both = sorted(
        {tuple(sorted((a, b))) for a, t in deps.items() for b in t if a in deps.get(b, ())}
    )
    assert not both, f"folders that import each other: {both}"


def test_the_core_is_a_handful_of_packages():
    """core/: at most 6 modules beside its packages (the base helpers), each package with a
    docstring that says what it holds."""
    core = ROOT / "flexlink_control" / "core"
    top = sorted(p.name for p in core.glob("*.py") if p.name != "__init__.py")
    assert len(top) <= 6, top
    for pkg in sorted(p for p in core.iterdir() if (p / "__init__.py").is_file()):
        doc = ast.get_docstring(ast.parse((pkg / "__init__.py").read_text()))
        assert doc and len(doc) > 80, pkg

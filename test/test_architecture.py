"""The layers have one direction (docs/architecture.md): core <- simulation <- shells and tools.

The import graph is read with ``ast`` from the source, function-level imports included, so a
lazy import cannot hide a cycle or an upward edge.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("flexlink_control", "flexlink_sim")

CORE, SIMULATION, SHELL = 0, 1, 2
LAYER_NAMES = {CORE: "core", SIMULATION: "simulation", SHELL: "shells and tools"}
#: Every module's layer. A new module must be placed here (the test says so).
LAYERS = {
    # core: the model, the design and its analysis, the control law and its guards; no ROS,
    # no simulator
    "flexlink_control": CORE,
    "flexlink_control.errors": CORE,
    "flexlink_control.validation": CORE,
    "flexlink_control.paper": CORE,
    "flexlink_control.jsonio": CORE,
    "flexlink_control.resources": CORE,
    "flexlink_control.actuator": CORE,
    "flexlink_control.model": CORE,
    "flexlink_control.params": CORE,
    "flexlink_control.schema": CORE,
    "flexlink_control.design": CORE,
    "flexlink_control.design.surface": CORE,
    "flexlink_control.design.observer": CORE,
    "flexlink_control.design.existence": CORE,
    "flexlink_control.design.analysis": CORE,
    "flexlink_control.controller": CORE,
    "flexlink_control.safety": CORE,
    "flexlink_control.monitor": CORE,
    "flexlink_control.reference": CORE,
    "flexlink_control.config": CORE,
    "flexlink_control.assembly": CORE,
    "flexlink_control.beam": CORE,
    "flexlink_control.excitation": CORE,
    "flexlink_control.baselines": CORE,
    "flexlink_control.planning": CORE,
    # simulation: the plant, closed-loop runners, design by simulation, the one builder, and
    # identification from recorded data (nfoursid imports matplotlib, which the core may not)
    "flexlink_control.identify": SIMULATION,
    "flexlink_control.plant": SIMULATION,
    "flexlink_control.simulate": SIMULATION,
    "flexlink_control.tuning": SIMULATION,
    "flexlink_control.loader": SIMULATION,
    "flexlink_control.montecarlo": SIMULATION,
    "flexlink_control.compare": SIMULATION,
    "flexlink_control.parallel": SIMULATION,
    # shells (ROS nodes) and tools (command line, bags, figures)
    "flexlink_control.plotting": SHELL,
    "flexlink_control.animation": SHELL,
    "flexlink_control.bagerrors": SHELL,
    "flexlink_control.bagrecord": SHELL,
    "flexlink_control.bagreport": SHELL,
    "flexlink_control.recordings": SHELL,
    "flexlink_control.cli": SHELL,
    "flexlink_control.nodes": SHELL,
    "flexlink_control.nodes.common": SHELL,
    "flexlink_control.nodes.fo_smc": SHELL,
    "flexlink_control.nodes.excite": SHELL,
    "flexlink_control.nodes.baseline": SHELL,
    "flexlink_sim": SHELL,
    "flexlink_sim.node": SHELL,
}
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
    missing = sorted(set(edges) - set(LAYERS))
    stale = sorted(set(LAYERS) - set(edges))
    assert not missing, f"place these modules in a layer (LAYERS): {missing}"
    assert not stale, f"LAYERS names modules that do not exist: {stale}"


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
    f.write_text("def f():\n    from flexlink_control import plant\n    import rclpy\n")
    internal, external = imports_of(
        "flexlink_control.model", f, {"flexlink_control", "flexlink_control.plant"}
    )
    assert internal == {"flexlink_control.plant"} and external == {"rclpy"}


def _stdlib() -> set[str]:
    import sys

    return set(sys.stdlib_module_names) | {"__future__"}

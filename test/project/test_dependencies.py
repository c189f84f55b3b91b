"""package.xml declares every ROS package and library the installed code imports (rosdep keys)."""

from __future__ import annotations

import ast
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
OWN = {"flexlink_control", "flexlink_sim"}
#: Python libraries by their rosdep keys (rosdistro's rosdep/python.yaml).
ROSDEP_KEYS = {
    "numpy": "python3-numpy",
    "scipy": "python3-scipy",
    "yaml": "python3-yaml",
    "matplotlib": "python3-matplotlib",
    "pandas": "python3-pandas",
}
#: Imported, but without a rosdep key: the README's ROS section gives the pip line.
NO_ROSDEP_KEY = {"rosbags", "control", "nfoursid", "dask", "distributed"}


def imported_packages() -> dict[str, set[str]]:
    """Top-level names imported anywhere in the installed packages (function-level imports too)."""
    found: dict[str, set[str]] = {}
    for pkg in OWN:
        for f in (ROOT / pkg).rglob("*.py"):
            for node in ast.walk(ast.parse(f.read_text())):
                names = []
                if isinstance(node, ast.Import):
                    names = [a.name for a in node.names]
                elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                    names = [node.module]
                for n in names:
                    top = n.split(".")[0]
                    if top not in sys.stdlib_module_names and top not in OWN:
                        found.setdefault(top, set()).add(str(f.relative_to(ROOT)))
    return found


def declared() -> set[str]:
    tree = ET.parse(ROOT / "package.xml")
    return {e.text.strip() for tag in ("depend", "exec_depend") for e in tree.getroot().iter(tag)}


def test_package_xml_declares_every_import():
    deps = declared()
    missing = {}
    for top, where in imported_packages().items():
        if top in NO_ROSDEP_KEY:
            continue
        key = ROSDEP_KEYS.get(top, top)  # a ROS package's key is its own name
        if key not in deps:
            missing[key] = sorted(where)
    assert not missing, f"package.xml lacks exec_depend for: {missing}"


def test_packages_without_rosdep_key_are_in_the_readme():
    readme = (ROOT / "README.md").read_text()
    pins = {
        ln.split("==")[0]: ln.strip()
        for ln in (ROOT / "requirements.txt").read_text().splitlines()
        if "==" in ln
    }
    for name in NO_ROSDEP_KEY:
        assert name in imported_packages(), (
            f"{name} is no longer imported: drop it from NO_ROSDEP_KEY"
        )
        lines = [ln for ln in readme.splitlines() if "pip install" in ln and pins[name] in ln]
        assert lines, f"README must say: pip install {pins[name]}"


def test_nothing_declared_that_is_not_used():
    used = {ROSDEP_KEYS.get(t, t) for t in imported_packages()}
    runtime_only = {"lifecycle_msgs"}  # the services of rclpy.lifecycle.LifecycleNode (fo_smc)
    unused = declared() - used - runtime_only
    assert not unused, f"package.xml declares what no module imports: {unused}"

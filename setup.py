"""flexlink_control: an ament_python package that also installs with pip."""

from pathlib import Path

from setuptools import find_packages, setup

package_name = "flexlink_control"


def _config_files() -> list[tuple[str, list[str]]]:
    """Every YAML file under config/, installed to share/<package>/config/ with its folder."""
    out: dict[str, list[str]] = {}
    for f in sorted(Path("config").rglob("*.yaml")):
        out.setdefault(str(Path("share", package_name, f.parent)), []).append(str(f))
    return sorted(out.items())


setup(
    name=package_name,
    version="0.1.0",
    # Found, not listed: a subpackage missing from a hand-written list is left out of every
    # non-editable install (colcon build without --symlink-install, pip install .).
    packages=find_packages(include=["flexlink_control", "flexlink_control.*", "flexlink_sim"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ]
    + _config_files(),
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="flexlink_control developers",
    maintainer_email="dev@flexlink.invalid",
    description="FO-SMC of a single-link flexible manipulator: numerical core, ROS 2 nodes, CLI.",
    license="Apache-2.0",
    python_requires=">=3.10",
    entry_points={
        "console_scripts": [
            "fo_smc = flexlink_control.nodes.fo_smc:main",
            "excite = flexlink_control.nodes.excite:main",
            "baseline = flexlink_control.nodes.baseline:main",
            "plant_sim = flexlink_sim.node:main",
            "flexlink = flexlink_control.cli:main",
        ],
    },
)

"""flexlink_control: an ament_python package that also installs with pip."""

from glob import glob

from setuptools import setup

package_name = "flexlink_control"

setup(
    name=package_name,
    version="0.1.0",
    packages=["flexlink_control", "flexlink_control.nodes", "flexlink_sim"],
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", sorted(glob("config/*.yaml"))),
        ("share/" + package_name + "/config/physical", sorted(glob("config/physical/*.yaml"))),
    ]
    + [
        ("share/" + package_name + "/config/" + arm, sorted(glob("config/" + arm + "/*.yaml")))
        for arm in ("practice_arm", "payload_arm", "stiff_arm")
    ],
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

"""The ament_python package as colcon builds it, resolved the way `ros2 run` does.

`ros2 run PKG EXE` finds the package prefix through the ament index and runs
<prefix>/lib/PKG/EXE (../shared/docs/ros-notes.md); this test does the same.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.ros  # node processes (make test-fast leaves them out)

from rosutil import new_domain_id, ros_env

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def install(tmp_path_factory):
    colcon = shutil.which("colcon") or str(Path(sys.executable).parent / "colcon")
    if not Path(colcon).exists():
        pytest.skip("colcon is not installed")
    ws = tmp_path_factory.mktemp("ws")
    r = subprocess.run(
        [
            colcon,
            "--log-base",
            str(ws / "log"),
            "build",
            "--base-paths",
            str(ROOT),
            "--build-base",
            str(ws / "build"),
            "--install-base",
            str(ws / "install"),
        ],
        cwd=ws,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    return ws / "install"


def _env(install: Path) -> dict:
    env = ros_env(new_domain_id())
    pfx = install / "flexlink_control"
    site = next((pfx / "lib").glob("python3*/site-packages"))
    env["AMENT_PREFIX_PATH"] = str(pfx)
    env["PYTHONPATH"] = str(site)  # not the checkout
    return env


def test_install_tree(install):
    pfx = install / "flexlink_control"
    assert (pfx / "share/ament_index/resource_index/packages/flexlink_control").is_file()
    assert (pfx / "share/flexlink_control/package.xml").is_file()
    for y in (
        "fo_smc.yaml",
        "plant_sim.yaml",
        "paper_as_printed.yaml",
        "excite.yaml",
        "baselines.yaml",
        "physical/fo_smc.yaml",
        "physical/baselines.yaml",
        "practice_arm/plant_sim.yaml",
        "practice_arm/fo_smc.yaml",
        "payload_arm/plant_sim.yaml",
        "payload_arm/fo_smc.yaml",
        "stiff_arm/plant_sim.yaml",
        "stiff_arm/fo_smc.yaml",
    ):
        assert (pfx / "share/flexlink_control/config" / y).is_file(), y
    for exe in ("fo_smc", "excite", "baseline", "plant_sim", "flexlink"):
        p = pfx / "lib/flexlink_control" / exe
        assert p.is_file() and os.access(p, os.X_OK), exe


def test_ros2_run_resolution_and_start(install, tmp_path):
    env = _env(install)
    code = (
        "from ament_index_python.packages import get_package_prefix; import flexlink_control; "
        "print(get_package_prefix('flexlink_control')); print(flexlink_control.__file__)"
    )
    r = subprocess.run(
        [sys.executable, "-c", code],
        env=env,
        cwd=tmp_path,
        capture_output=True,
        text=True,
        check=True,
    )
    prefix, modfile = r.stdout.split()
    assert Path(prefix) == install / "flexlink_control"
    assert str(install) in modfile  # the installed package, not the checkout
    exe = Path(prefix) / "lib" / "flexlink_control" / "fo_smc"
    params = Path(prefix) / "share" / "flexlink_control" / "config" / "fo_smc.yaml"
    log = open(tmp_path / "fo_smc.log", "w")
    p = subprocess.Popen(
        [str(exe), "--ros-args", "--params-file", str(params)],
        env=env,
        cwd=tmp_path,
        stdout=log,
        stderr=subprocess.STDOUT,
    )
    try:
        t_end = time.monotonic() + 60
        while (
            time.monotonic() < t_end
            and "design verified" not in (tmp_path / "fo_smc.log").read_text()
        ):
            assert p.poll() is None, (tmp_path / "fo_smc.log").read_text()
            time.sleep(0.1)
        assert "design verified" in (tmp_path / "fo_smc.log").read_text()
        p.send_signal(signal.SIGINT)
        assert p.wait(timeout=15) == 0
    finally:
        if p.poll() is None:
            p.kill()
        log.close()


def test_installed_cli_finds_installed_configs(install, tmp_path):
    env = _env(install)
    exe = install / "flexlink_control" / "lib" / "flexlink_control" / "flexlink"
    r = subprocess.run(
        [str(exe), "design", "--json"],
        env=env,
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr
    assert '"observer_order": 5' in r.stdout

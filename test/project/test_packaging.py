"""The package as users install it, run by an interpreter that cannot see the checkout.

Two installs: (a) ``colcon build`` without ``--symlink-install`` (what a ROS user does), resolved
the way ``ros2 run`` resolves it (the ament index, then ``<prefix>/lib/PKG/EXE``;
../shared/docs/ros-notes.md); (b) ``pip install .`` (a wheel that pip builds from a copy of the
sources in its isolated build environment, installed into a clean virtual environment).

The development venv holds an editable install whose import hook finds any module of the
checkout, even one that an install left out. So the interpreter here is a venv made for the
test: its site-packages has one ``.pth`` line naming the development venv's site-packages (the
dependencies). A directory named in a ``.pth`` line is put on ``sys.path`` but its own ``.pth``
files are not run, so the editable hook is never installed; the checkout is neither the working
directory nor on ``PYTHONPATH``.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import sysconfig
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.ros  # node processes (make test-fast leaves them out)

from rosutil import new_domain_id

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("flexlink_control", "flexlink_sim")
EXECUTABLES = ("fo_smc", "excite", "baseline", "plant_sim", "flexlink")
#: The line each node logs once it has configured from its installed parameters file.
READY = {
    "fo_smc": "design verified",
    "excite": "excitation:",
    "baseline": "law ",
}


def source_modules() -> list[str]:
    """Every module of both packages in the checkout, as dotted names."""
    out = []
    for pkg in PACKAGES:
        for f in sorted((ROOT / pkg).rglob("*.py")):
            parts = list(f.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out.append(".".join(parts))
    return out


def _sources_copy(dest: Path) -> Path:
    """The package's files as a fresh checkout has them (no venv, no build products)."""
    ignore = shutil.ignore_patterns(
        ".git", ".venv", "build", "install", "log", "out", "*.egg-info", "__pycache__"
    )
    shutil.copytree(ROOT, dest, ignore=ignore)
    return dest


def _isolated_venv(path: Path, with_pip: bool = False) -> Path:
    """A venv whose only view of the development environment is its dependencies."""
    base = getattr(sys, "_base_executable", sys.executable)
    args = [base, "-m", "venv", str(path)] + ([] if with_pip else ["--without-pip"])
    subprocess.run(args, check=True, capture_output=True, timeout=300)
    return path / "bin" / "python"


def _add_dependencies(venv_python: Path) -> None:
    """One .pth line: the development venv's site-packages, whose own .pth files stay unrun."""
    r = subprocess.run(
        [str(venv_python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
        check=True,
        capture_output=True,
        text=True,
    )
    site = Path(r.stdout.strip())
    (site / "dev_dependencies.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")


def _env(pythonpath: str = "", ament_prefix: str = "") -> dict:
    """The environment of an installed node: ROS isolation, no checkout, the ROS libraries.

    The ROS wheels find their shared libraries through ros_wheels_bootstrapper, which re-runs
    the interpreter with LD_LIBRARY_PATH set from *its own* prefix; the test venv is another
    prefix, so the same path is given here (and the bootstrap marked done).
    """
    dev_site = Path(sysconfig.get_paths()["purelib"])
    libs = [str(Path(sys.prefix) / "lib")] + [str(p) for p in sorted(dev_site.glob("ros_*.libs"))]
    env = {
        k: v
        for k, v in os.environ.items()
        if k not in ("PYTHONPATH", "AMENT_PREFIX_PATH", "VIRTUAL_ENV", "PYTHONSAFEPATH")
    }
    env.update(
        ROS_DOMAIN_ID=str(new_domain_id()),
        ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
        PYTHONUNBUFFERED="1",
        RCUTILS_COLORIZED_OUTPUT="0",
        LD_LIBRARY_PATH=os.pathsep.join(libs + [os.environ.get("LD_LIBRARY_PATH", "")]),
        _ROS_WHEELS_BOOTSTRAP_COMPLETE="1",
    )
    if pythonpath:
        env["PYTHONPATH"] = pythonpath
    if ament_prefix:
        env["AMENT_PREFIX_PATH"] = ament_prefix
    return env


class Install:
    """One install: its interpreter, its environment, where its files and executables are."""

    def __init__(self, kind, python, env, tree, exe_dir, share):
        self.kind, self.python, self.env = kind, python, env
        self.tree, self.exe_dir, self.share = Path(tree), Path(exe_dir), Path(share)

    def run(self, args, cwd, timeout=180):
        return subprocess.run(
            [str(self.python), *args],
            env=self.env,
            cwd=cwd,
            capture_output=True,
            text=True,
            timeout=timeout,
        )

    def start(self, exe, args, cwd, log: Path, domain_id: int | None = None):
        """Start an installed executable (its own ROS domain unless one is given)."""
        f = open(log, "w")
        domain = new_domain_id() if domain_id is None else domain_id
        p = subprocess.Popen(
            [str(self.python), str(self.exe_dir / exe), *args],
            env=dict(self.env, ROS_DOMAIN_ID=str(domain)),
            cwd=cwd,
            stdout=f,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
        p.log_file = f
        return p


def _colcon_install(tmp: Path) -> Install:
    colcon = shutil.which("colcon") or str(Path(sys.executable).parent / "colcon")
    if not Path(colcon).exists():
        pytest.skip("colcon is not installed")
    ws = tmp / "ws"
    src = _sources_copy(ws / "src" / "flexlink_control")
    r = subprocess.run(
        [colcon, "--log-base", str(ws / "log"), "build", "--base-paths", str(ws / "src")],
        cwd=ws,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    assert src.is_dir()
    pfx = ws / "install" / "flexlink_control"
    site = next((pfx / "lib").glob("python3*/site-packages"))
    py = _isolated_venv(tmp / "venv")
    _add_dependencies(py)
    return Install(
        "colcon",
        py,
        _env(pythonpath=str(site), ament_prefix=str(pfx)),
        tree=site,
        exe_dir=pfx / "lib" / "flexlink_control",
        share=pfx / "share" / "flexlink_control",
    )


def _pip_install(tmp: Path) -> Install:
    src = _sources_copy(tmp / "src")
    wheels = tmp / "wheels"
    r = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-w"] + [str(wheels), str(src)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    py = _isolated_venv(tmp / "venv", with_pip=True)
    whl = next(wheels.glob("flexlink_control-*.whl"))
    r = subprocess.run(
        [str(py), "-m", "pip", "install", "--no-deps", "--no-index", str(whl)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    _add_dependencies(py)  # after the install: pip must not see the editable checkout
    r = subprocess.run(
        [str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
        capture_output=True,
        text=True,
        check=True,
    )
    venv = tmp / "venv"
    return Install(
        "pip",
        py,
        _env(),
        tree=r.stdout.strip(),
        exe_dir=venv / "bin",
        share=venv / "share" / "flexlink_control",
    )


@pytest.fixture(scope="module", params=["colcon", "pip"])
def install(request, tmp_path_factory) -> Install:
    tmp = tmp_path_factory.mktemp(request.param)
    return _colcon_install(tmp) if request.param == "colcon" else _pip_install(tmp)


def test_install_tree(install):
    if install.kind == "colcon":
        pfx = install.share.parent.parent
        assert (pfx / "share/ament_index/resource_index/packages/flexlink_control").is_file()
    assert (install.share / "package.xml").is_file()
    shipped = sorted(p.relative_to(ROOT / "config") for p in (ROOT / "config").rglob("*.yaml"))
    assert len(shipped) >= 13
    for y in shipped:
        assert (install.share / "config" / y).is_file(), y
    for exe in EXECUTABLES:
        p = install.exe_dir / exe
        assert p.is_file() and os.access(p, os.X_OK), exe


def test_every_module_imports_from_the_install(install, tmp_path):
    """Every module of the checkout imports, and from the install tree (not the checkout)."""
    mods = source_modules()
    assert "flexlink_control.core.design.observer" in mods and "flexlink_sim.node" in mods
    code = (
        "import importlib, sys\n"
        "bad = []\n"
        "for m in sys.argv[1:]:\n"
        "    try:\n"
        "        f = importlib.import_module(m).__file__\n"
        "        if not f.startswith(%r):\n"
        "            bad.append(m + ' from ' + f)\n"
        "    except Exception as exc:\n"
        "        bad.append(m + ': ' + repr(exc))\n"
        "print('\\n'.join(bad) or 'ok')\n"
    ) % str(install.tree)
    r = install.run(["-c", code, *mods], cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "ok", r.stdout
    # and the interpreter cannot see the checkout at all
    r = install.run(["-c", "import sys; print('\\n'.join(sys.path))"], cwd=tmp_path)
    assert str(ROOT) not in [str(Path(p).resolve()) for p in r.stdout.split() if p]


def test_ament_index_resolution(install, tmp_path):
    if install.kind != "colcon":
        pytest.skip("the ament index is the colcon install's")
    code = (
        "from ament_index_python.packages import get_package_prefix; "
        "print(get_package_prefix('flexlink_control'))"
    )
    r = install.run(["-c", code], cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert Path(r.stdout.strip()) == install.share.parent.parent


def test_installed_cli_finds_installed_configs(install, tmp_path):
    r = install.run([str(install.exe_dir / "flexlink"), "design", "--json"], cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert '"observer_order": 5' in r.stdout


def test_installed_nodes_start(install, tmp_path):
    """fo_smc, excite and baseline configure from their installed files; SIGINT ends them 0."""
    files = {"fo_smc": "fo_smc.yaml", "excite": "excite.yaml", "baseline": "baselines.yaml"}
    procs = {}
    try:
        for exe, yml in files.items():
            args = ["--ros-args", "--params-file", str(install.share / "config" / yml)]
            procs[exe] = install.start(exe, args, tmp_path, tmp_path / f"{exe}.log")
        t_end = time.monotonic() + 90
        waiting = set(procs)
        while waiting and time.monotonic() < t_end:
            for exe in list(waiting):
                text = (tmp_path / f"{exe}.log").read_text()
                assert procs[exe].poll() is None, f"{exe} exited:\n{text}"
                if READY[exe] in text:
                    waiting.discard(exe)
            time.sleep(0.1)
        assert not waiting, {e: (tmp_path / f"{e}.log").read_text() for e in waiting}
        for exe, p in procs.items():
            p.send_signal(signal.SIGINT)
            assert p.wait(timeout=20) == 0, (tmp_path / f"{exe}.log").read_text()
    finally:
        for p in procs.values():
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGKILL)
            p.log_file.close()


def test_installed_closed_loop_runs(install, tmp_path):
    """plant_sim and fo_smc from the install close the loop in lockstep for 0.2 s."""
    domain = new_domain_id()
    plant_args = ["--ros-args", "--params-file", str(install.share / "config" / "plant_sim.yaml")]
    plant_args += ["-p", "timing:=lockstep", "-p", "duration:=0.2"]
    ctrl_args = ["--ros-args", "--params-file", str(install.share / "config" / "fo_smc.yaml")]
    procs = []
    try:
        for exe, args in (("fo_smc", ctrl_args), ("plant_sim", plant_args)):
            procs.append(install.start(exe, args, tmp_path, tmp_path / f"{exe}.log", domain))
        plant = procs[1]
        assert plant.wait(timeout=120) == 0, (tmp_path / "plant_sim.log").read_text()
        text = (tmp_path / "plant_sim.log").read_text()
        assert "201 measurements, 201 commands" in text, text
    finally:
        for p in procs:
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
                try:
                    p.wait(timeout=15)
                except subprocess.TimeoutExpired:
                    os.killpg(p.pid, signal.SIGKILL)
            p.log_file.close()

"""Helpers for tests that start the real nodes as separate processes.

Each test gets its own ROS_DOMAIN_ID and ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST;
children are always stopped (SIGINT, then SIGKILL after a timeout).
"""

from __future__ import annotations

import itertools
import math
import os
import signal
import subprocess
import sys
import time
from contextlib import contextmanager
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
CONFIG = ROOT / "config"
FLEXLINK = [sys.executable, "-m", "flexlink_control.cli"]
_ids = itertools.count()


_held = None  # the lock file of the domain this process uses now


def realtime_capable(period: float = 1e-3, seconds: float = 0.5, tries: int = 2) -> None:
    """Skip a test whose assertions need a 1 kHz loop in real time when this machine cannot
    hold one now: a sleeper at the nodes' scheduling (SCHED_FIFO 50 where allowed) wakes for
    ``seconds`` at every ``period``; p99 of its lateness beyond a period in each of ``tries``
    tries, 1 s apart, skips the test, naming the numbers. (A VM whose host is busy wakes a bare
    sleeper 2.6 ms late at p99: there every real-time loop misses, whatever the package does; a
    healthy machine wakes in ~0.1 ms. One try is not enough: the check often runs while the
    test's first nodes import, and one such try read 2.58 ms where the next four read ~0.1.)"""
    import pytest

    seen = []
    for i in range(tries):
        if i:
            time.sleep(1.0)
        p99 = _sleeper_p99(period, seconds)
        if p99 <= period:
            return
        seen.append(f"{p99 * 1e3:.2f}")
    pytest.skip(
        f"this machine cannot hold a {1 / period:g} Hz loop now: a sleeper wakes "
        f"{' and '.join(seen)} ms late at p99 (more than a period)"
    )


def _sleeper_p99(period: float, seconds: float) -> float:
    """p99 of a sleeper's lateness [s] at every ``period`` for ``seconds``, at SCHED_FIFO 50
    where allowed."""
    try:
        old = os.sched_getscheduler(0), os.sched_getparam(0)
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(50))
    except (PermissionError, OSError, AttributeError):
        old = None
    late = []
    try:
        t = time.perf_counter()
        for _ in range(int(seconds / period)):
            t += period
            while (r := t - time.perf_counter()) > 0:
                time.sleep(r)
            late.append(time.perf_counter() - t)
    finally:
        if old is not None:
            os.sched_setscheduler(0, old[0], old[1])
    late.sort()
    return late[int(0.99 * (len(late) - 1))]


def new_domain_id() -> int:
    """A ROS domain (1..100) no other process on this machine uses now: each one is claimed with
    an exclusive lock on /tmp/flexlink-ros-domain-ID.lock, held until this process asks for the
    next one (the tests run one after another). Two test runs at once on one machine shared
    domains before, and one's plant_sim then answered the other's fo_smc."""
    import fcntl
    import tempfile

    global _held
    for proc in list(_LIVE):  # a node a test left running (a skip between two starts): its
        proc.stop(timeout=2.0)  # domain is reused later, where it would answer another's nodes
    if _held is not None:
        _held.close()  # the previous test's nodes are stopped: its domain is free again
        _held = None
    start = os.getpid() * 7 + next(_ids)
    for i in range(100):
        dom = 1 + (start + i) % 100
        f = open(Path(tempfile.gettempdir()) / f"flexlink-ros-domain-{dom}.lock", "w")
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            f.close()
            continue
        _held = f
        return dom
    raise RuntimeError("every ROS domain 1..100 is in use by other test runs on this machine")


def ros_env(domain_id: int) -> dict:
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    env["PYTHONUNBUFFERED"] = "1"
    env.setdefault("RCUTILS_COLORIZED_OUTPUT", "0")
    return env


#: the nodes started and not yet stopped (new_domain_id stops those a test left behind)
_LIVE: set = set()


class Proc:
    def __init__(self, cmd, env, log: Path):
        self.cmd = cmd
        self.log = log
        self._f = open(log, "w")
        self.p = subprocess.Popen(
            cmd, env=env, stdout=self._f, stderr=subprocess.STDOUT, start_new_session=True
        )
        _LIVE.add(self)

    def wait(self, timeout):
        return self.p.wait(timeout=timeout)

    def stop(self, sig=signal.SIGINT, timeout=10.0) -> int:
        _LIVE.discard(self)
        if self.p.poll() is None:
            self.p.send_signal(sig)
            try:
                self.p.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                os.killpg(self.p.pid, signal.SIGKILL)
                self.p.wait(timeout=5)
        self._f.close()
        return self.p.returncode

    def output(self) -> str:
        if not self._f.closed:
            self._f.flush()
        return self.log.read_text()


_RT_CHECKED = [-math.inf]  # when realtime_capable() last passed (monotonic s)


def _realtime_plant(module: str, param_files, overrides: dict | None) -> bool:
    """Whether this command starts plant_sim on the wall clock (its files' timing, or -p)."""
    if module != "flexlink_sim.node":
        return False
    timing = (overrides or {}).get("timing")
    if timing is not None:
        return timing != "lockstep"
    return not any("timing: lockstep" in Path(f).read_text() for f in param_files)


def node_cmd(
    module: str, *param_files, overrides: dict | None = None, remaps: dict | None = None
) -> list[str]:
    """The command line of a node. A plant_sim on the wall clock first checks (at most every
    30 s) that this machine can hold 1 kHz now, and skips the test otherwise
    (:func:`realtime_capable`): every such test depends on the machine's real time."""
    if _realtime_plant(module, param_files, overrides) and time.monotonic() - _RT_CHECKED[0] > 30:
        realtime_capable()
        _RT_CHECKED[0] = time.monotonic()
    cmd = [sys.executable, "-m", module, "--ros-args"]
    for f in param_files:
        cmd += ["--params-file", str(f)]
    for k, v in (overrides or {}).items():
        cmd += ["-p", f"{k}:={v}"]
    for k, v in (remaps or {}).items():
        cmd += ["-r", f"{k}:={v}"]
    return cmd


@contextmanager
def processes(*specs, domain_id: int, tmp: Path):
    """Start (name, cmd) processes; stop them all on exit, whatever happens."""
    env = ros_env(domain_id)
    procs = {}
    try:
        for name, cmd in specs:
            procs[name] = Proc(cmd, env, tmp / f"{name}.log")
        yield procs
    finally:
        for p in procs.values():
            p.stop()


def start_recorder(out: Path, env: dict, log: Path, *args: str, timeout: float = 60.0) -> "Proc":
    """``flexlink record --out OUT ARGS``, returned once it records (its ready file exists);
    stopped again if it exits or is not ready within ``timeout``."""
    ready = Path(str(out) + ".ready")
    rec = Proc(
        [*FLEXLINK, "record", "--out", str(out), "--ready-file", str(ready), *args], env, log
    )
    t_end = time.monotonic() + timeout
    try:
        while not ready.exists():
            assert rec.p.poll() is None and time.monotonic() < t_end, rec.output()
            time.sleep(0.05)
    except BaseException:
        rec.stop(signal.SIGINT)
        raise
    return rec


class Probe:
    """A node in the test process, in its own rclpy Context, that records topics."""

    def __init__(self, domain_id: int, subs: dict, qos_depth: int = 1000):
        import rclpy
        from rclpy.experimental import EventsExecutor
        from rclpy.qos import QoSProfile, ReliabilityPolicy

        self.rclpy = rclpy
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=domain_id)
        self.node = rclpy.create_node("probe", context=self.ctx)
        self.ex = EventsExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.msgs = {k: [] for k in subs}
        qos = QoSProfile(depth=qos_depth, reliability=ReliabilityPolicy.RELIABLE)
        for key, (msg_type, topic) in subs.items():
            self.node.create_subscription(msg_type, topic, lambda m, k=key: self._got(k, m), qos)

    def _got(self, key, m) -> None:
        """A message; a batch of samples (~/signals, ~/ground_truth) as its per-sample rows."""
        from flexlink_control.core.telemetry import is_batch, unpack

        if is_batch(m):
            self.msgs[key].extend(unpack(m))
        else:
            self.msgs[key].append(m)

    def spin_until(self, cond, timeout: float) -> bool:
        t_end = time.monotonic() + timeout
        while time.monotonic() < t_end:
            self.ex.spin_once(timeout_sec=0.02)
            if cond():
                return True
        return False

    def close(self):
        self.ex.shutdown()
        self.node.destroy_node()
        self.rclpy.shutdown(context=self.ctx)


RELAY = ROOT / "test" / "relay_driver.py"


def relayed_run(tmp: Path, relay_args, *, duration: float = 5.0, prefix=()):
    """plant_sim (remapped to /plant/joint_states) -> test/relay_driver.py -> fo_smc (shipped
    files, ``measurement.source_node`` relay_driver; with ``--relay-commands`` among
    ``relay_args`` fo_smc's commands reach plant_sim through the relay), on the wall clock,
    every process started with ``prefix`` (``taskset -c 0``) before it; a probe records
    /diagnostics with its arrival times. Returns (plant_sim's trajectory, fo_smc's log, the
    relay's stats, the diagnostics as (monotonic time, level, message)). The tests and
    bench/bench_relay_stops.py run it."""
    import json

    import numpy as np
    from diagnostic_msgs.msg import DiagnosticArray

    tmp.mkdir(parents=True, exist_ok=True)
    dom = new_domain_id()
    env = ros_env(dom)
    traj = tmp / "traj.npz"
    rstats = tmp / "relay.json"
    probe = Probe(dom, {})
    diags = []
    probe.node.create_subscription(
        DiagnosticArray,
        "/diagnostics",
        lambda m: diags.append((time.monotonic(), m.status[0].level, m.status[0].message)),
        100,
    )
    pre = list(prefix)
    # plant_sim's command first: its check that this machine holds 1 kHz now (node_cmd) must
    # not run while fo_smc and the relay import (it skipped runs a quiet machine holds)
    plant_cmd = pre + node_cmd(
        "flexlink_sim.node",
        CONFIG / "plant_sim.yaml",
        overrides={"duration": duration, "trajectory_file": traj, "wait_for_controller": 60.0}
        | ({"command_topic": "/plant/commands"} if "--relay-commands" in relay_args else {}),
        remaps={"/joint_states": "/plant/joint_states"},
    )
    over = {"measurement.source_node": "relay_driver"}
    ctrl = Proc(
        pre + node_cmd("flexlink_control.nodes.fo_smc", CONFIG / "fo_smc.yaml", overrides=over),
        env,
        tmp / "c.log",
    )
    relay = Proc(
        pre + [sys.executable, str(RELAY), "--stats", str(rstats), *relay_args], env, tmp / "r.log"
    )
    plant = Proc(plant_cmd, env, tmp / "p.log")
    try:
        t_end = time.monotonic() + 120
        while plant.p.poll() is None and time.monotonic() < t_end:
            probe.spin_until(lambda: False, 0.02)
        assert plant.wait(5) == 0, plant.output()
    finally:
        for p in (ctrl, relay, plant):
            p.stop()
        probe.close()
    return np.load(traj), ctrl.output(), json.loads(rstats.read_text()), diags


def first_stop(out: str) -> str | None:
    """fo_smc's first stop line in its log ("controlled stop" or "safe stop"), or None."""
    stops = (ln for ln in out.splitlines() if "controlled stop" in ln or "safe stop" in ln)
    return next(stops, None)


def relayed_run_held(tmp: Path, relay_args, *, duration: float = 5.0, attempts: int = 3):
    """:func:`relayed_run` until fo_smc's first stop is not the loop's hold, at most
    ``attempts`` runs; then as :func:`relayed_run`.

    Through a Python relay on the wall clock this 2-core machine does not always hold the loop:
    in 1 of 4 and 1 of 6 runs of the drop scenario here (2026-12-25, the code before and after
    the session's change alike), 139-171 of 250 answers came more than a period late within a
    few hundred ms, and the hold braked the arm to rest, as it must. The relay's own receive
    times showed the same bursts, with no relay fault configured. A scenario the hold stopped
    before its fault is run again; when every attempt was stopped so, the test checks the
    hold's stop (the arm braked to rest, said) and skips, saying so: the scenario was not
    reached on this machine now.
    """
    import numpy as np
    import pytest

    for i in range(attempts):
        tj, out, rs, diags = relayed_run(tmp / f"run{i}", relay_args, duration=duration)
        stop = first_stop(out)
        if stop is None or "the loop is not held" not in stop:
            return tj, out, rs, diags
    tip = tj["tip_true"]
    assert "at rest, commanding" in out, out
    assert np.ptp(tip[-1000:]) < 0.01, np.ptp(tip[-1000:])  # the brake's rest (10 mrad/s)
    pytest.skip(
        f"the loop was not held through the relay in {attempts} of {attempts} runs (the hold "
        f"stopped first and braked the arm to rest; the last: {stop.split(': ', 1)[-1][:90]}): "
        "the scenario was not reached on this machine now"
    )

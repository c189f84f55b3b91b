"""rt.*: SCHED_FIFO on the loop thread only where the process may, one warning naming the
grant where it may not (most users are not root)."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import threading
from pathlib import Path

import pytest

from flexlink_control.nodes.common import GRANT_HINT, realtime_setup

ROOT = Path(__file__).resolve().parents[2]


class Log:
    def __init__(self):
        self.lines = []

    def warning(self, m):
        self.lines.append(("WARN", m))

    def info(self, m):
        self.lines.append(("INFO", m))


def _policies() -> dict[int, int]:
    return {int(t): os.sched_getscheduler(int(t)) for t in os.listdir("/proc/self/task")}


@pytest.mark.skipif(os.geteuid() != 0, reason="needs the privilege (root here)")
def test_fifo_for_the_calling_thread_only():
    """A thread started before (as the middleware's are) stays at normal priority: SCHED_FIFO on
    every thread of both nodes starved every other process on a 2-core machine."""
    stop = threading.Event()
    th = threading.Thread(target=stop.wait)
    th.start()
    me = threading.get_native_id()
    try:
        log = Log()
        done = realtime_setup(log, priority=10, gc_mode="default")
        pol = _policies()
        assert len(pol) >= 2, pol
        assert pol[me] == os.SCHED_FIFO, pol
        assert all(p == os.SCHED_OTHER for t, p in pol.items() if t != me), pol
        assert any("SCHED_FIFO 10 (the loop thread only)" in d for d in done) and not log.lines
    finally:
        for tid in _policies():
            try:
                os.sched_setscheduler(tid, os.SCHED_OTHER, os.sched_param(0))
            except ProcessLookupError:
                pass
        stop.set()
        th.join()


def test_without_the_privilege_one_warning_names_the_grant_and_the_loop_runs_on():
    """As a user without rtprio or CAP_SYS_NICE (here: root drops to 'nobody' in a child):
    nothing raises, one WARN line says what is missing and how to grant it, normal
    scheduling stays."""
    code = textwrap.dedent(
        f"""
        import ctypes, ctypes.util, gc, os, sys
        sys.path.insert(0, {str(ROOT)!r})
        # imported before the privileges go (the interpreter's files may be root's only)
        from flexlink_control.nodes.common import realtime_setup
        if os.geteuid() == 0:
            import resource
            resource.setrlimit(resource.RLIMIT_RTPRIO, (0, 0))
            resource.setrlimit(resource.RLIMIT_MEMLOCK, (65536, 65536))
            os.setgid(65534)
            os.setuid(65534)
        class L:
            def warning(self, m): print("WARN", m)
            def info(self, m): print("INFO", m)
        done = realtime_setup(L(), priority=50, lock_memory=True, gc_mode="default")
        print("DONE", done)
        print("POLICY", os.sched_getscheduler(0) == os.SCHED_OTHER)
        """
    )
    r = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=60, cwd="/"
    )
    assert r.returncode == 0, r.stderr
    warns = [ln for ln in r.stdout.splitlines() if ln.startswith("WARN")]
    assert len(warns) == 1, r.stdout
    assert "no SCHED_FIFO priority 50" in warns[0] and "no memory locking" in warns[0]
    assert GRANT_HINT in warns[0]
    assert "DONE []" in r.stdout and "POLICY True" in r.stdout

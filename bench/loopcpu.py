"""CPU per sample of ROS processes at 1 kHz: a plant and an answering node, measured in a window
of the run (utime + stime from /proc/PID/stat), so that start-up is not counted."""

from __future__ import annotations

import json
import os
import subprocess
import tempfile
import threading
import time
from pathlib import Path

TICK = os.sysconf("SC_CLK_TCK")


def cpu_seconds(pid: int) -> float:
    """utime + stime of a process (all its threads) [s]."""
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICK


def thread_cpu(pid: int) -> dict[str, float]:
    """utime + stime of each thread of a process by its kernel name [s] (threads of one name
    summed: the middleware's, several "python" ones)."""
    out: dict[str, float] = {}
    for tid in os.listdir(f"/proc/{pid}/task"):
        try:
            with open(f"/proc/{pid}/task/{tid}/stat") as f:
                s = f.read()
        except (FileNotFoundError, ProcessLookupError):
            continue
        name = s.split("(", 1)[1].rsplit(")", 1)[0]
        name = "dds" if name.startswith("dds.") else name
        fields = s.rsplit(")", 1)[1].split()
        out[name] = out.get(name, 0.0) + (int(fields[11]) + int(fields[12])) / TICK
    return out


def _watch(proc, flag: threading.Event, lines: list) -> None:
    for ln in proc.stdout:
        lines.append(ln)
        if "running" in ln:
            flag.set()


def measure(
    answer_cmd: list[str] | None,
    plant_cmd: list[str],
    env: dict,
    *,
    window: float,
    settle: float = 1.0,
    others: list[list[str]] = (),
    stats_file: Path | None = None,
    cwd: Path | None = None,
) -> dict:
    """Run ``answer_cmd`` (None: none), ``others`` and ``plant_cmd``; CPU of each over
    ``window`` seconds starting ``settle`` s after the plant says it is running."""
    tmp = Path(tempfile.mkdtemp())
    procs = {}
    if answer_cmd:
        procs["answer"] = subprocess.Popen(
            answer_cmd,
            env=env,
            stdout=open(tmp / "answer.log", "w"),
            stderr=subprocess.STDOUT,
            cwd=cwd,
        )
    for i, c in enumerate(others):
        procs[f"other{i}"] = subprocess.Popen(
            c, env=env, stdout=open(tmp / f"other{i}.log", "w"), stderr=subprocess.STDOUT
        )
    plant = subprocess.Popen(
        plant_cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )
    procs["plant"] = plant
    flag, lines = threading.Event(), []
    th = threading.Thread(target=_watch, args=(plant, flag, lines), daemon=True)
    th.start()
    out = {"ok": False}
    try:
        if not flag.wait(90):
            raise RuntimeError("the plant never ran:\n" + "".join(lines))
        time.sleep(settle)
        t0 = time.monotonic()
        c0 = {k: cpu_seconds(p.pid) for k, p in procs.items()}
        t0s = {k: thread_cpu(p.pid) for k, p in procs.items()}
        time.sleep(window)
        c1 = {k: cpu_seconds(p.pid) for k, p in procs.items()}
        t1s = {k: thread_cpu(p.pid) for k, p in procs.items()}
        wall = time.monotonic() - t0
        out = {f"{k}_cpu": (c1[k] - c0[k]) / wall for k in c0}
        out["threads"] = {
            k: {n: (v - t0s[k].get(n, 0.0)) / wall for n, v in t1s[k].items()} for k in t1s
        }
        out["ok"] = True
        plant.wait(timeout=window * 5 + 120)
        th.join(5)
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.send_signal(2)
        for p in procs.values():
            try:
                p.wait(10)
            except subprocess.TimeoutExpired:
                p.kill()
    out["plant_log"] = "".join(lines[-20:])
    if stats_file is not None and stats_file.exists():
        st = json.loads(stats_file.read_text())
        st.pop("final_state", None)
        out["plant_stats"] = st
    out["logs"] = str(tmp)
    return out

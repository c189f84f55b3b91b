"""``flexlink doctor``: whether the real-time loop holds on this machine, and at which rate.

Runs the real nodes for a few seconds, as the README's demo does (plant_sim on the wall clock,
fo_smc with the given parameters file and ``flexlink record`` beside them, each a process, on a
private ROS domain), measures each process's CPU per sample and the plant's late commands and
fo_smc's withheld answers, and checks the scheduling privileges and the cores. Each rate is
tried ``repeats`` times and judged on all of its trials together (one 3 s trial's verdict
changed with a single burst of late answers). When the configured rate does not hold, it tries
lower rates (the designs are verified at any ``rate_hz``) and names the highest that does, with
what to change.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

__all__ = ["RateTrial", "privileges", "trial", "diagnose"]

#: The share of late or withheld answers above which a rate is said not to hold.
LATE_LIMIT = 0.02
#: The share of the machine's cores the two nodes may use: the rest is for a recorder, the
#: middleware and whatever else runs beside them.
CPU_LIMIT = 0.7


@dataclass
class RateTrial:
    """One rate, measured: the nodes' CPU (share of one core), the late share, the verdict."""

    rate_hz: float
    seconds: float
    fo_smc_cpu: float = float("nan")
    plant_cpu: float = float("nan")
    late_fraction: float = float("nan")
    recorder_cpu: float = float("nan")
    withheld: int = 0
    steps: int = 0
    stopped: str = ""
    holds: bool = False
    error: str = ""
    notes: list = field(default_factory=list)

    @property
    def late_or_withheld(self) -> float:
        """The share of the run's samples answered late at the plant or withheld by fo_smc."""
        n = max(1, int(round(self.rate_hz * self.seconds)))
        return max(self.late_fraction, self.withheld / n)

    @property
    def us_per_sample(self) -> float:
        """fo_smc's CPU per sample [us]."""
        return self.fo_smc_cpu / self.rate_hz * 1e6


def privileges() -> dict:
    """What this process may do for real time: SCHED_FIFO (tried on a helper thread, undone at
    once), the RLIMIT_RTPRIO and RLIMIT_MEMLOCK limits, the cores it may run on.
    """
    import resource

    out = {"cores": len(os.sched_getaffinity(0)), "fifo": False, "fifo_error": ""}

    def probe() -> None:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
            out["fifo"] = True
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
        except (OSError, AttributeError) as exc:
            out["fifo_error"] = getattr(exc, "strerror", None) or str(exc)

    th = threading.Thread(target=probe)
    th.start()
    th.join()
    out["rtprio_limit"] = resource.getrlimit(resource.RLIMIT_RTPRIO)[0]
    ml = resource.getrlimit(resource.RLIMIT_MEMLOCK)[0]
    out["memlock_limit"] = "unlimited" if ml == resource.RLIM_INFINITY else ml
    out["root"] = os.geteuid() == 0
    return out


def _cpu(pid: int) -> float:
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _node(module: str, files: list[Path], over: dict) -> list[str]:
    cmd = [sys.executable, "-m", module, "--ros-args"]
    for f in files:
        cmd += ["--params-file", str(f)]
    for k, v in over.items():
        cmd += ["-p", f"{k}:={v}"]
    return cmd


def _start_recorder(tmp: Path, env: dict, log) -> tuple[subprocess.Popen, str]:
    """``flexlink record`` as the demo starts it; returned once it records (or the error)."""
    ready = tmp / "ready"
    rec = subprocess.Popen(
        [sys.executable, "-m", "flexlink_control.cli", "record", "--out", str(tmp / "bag")]
        + ["--until-idle", "2.0", "--ready-file", str(ready), "--wait-publishers"]
        + ["/fo_smc/signals", "/effort_controller/commands"],
        env=env,
        stdout=log,
        stderr=subprocess.STDOUT,
    )
    t_end = time.monotonic() + 60
    while not ready.exists():
        if rec.poll() is not None or time.monotonic() > t_end:
            return rec, "the recorder did not start: " + (tmp / "record.log").read_text()[-300:]
        time.sleep(0.05)
    return rec, ""


def trial(
    controller_file: Path,
    plant_file: Path,
    rate_hz: float,
    seconds: float = 3.0,
    *,
    priority: int | None = None,
    recorder: bool = True,
) -> RateTrial:
    """plant_sim and fo_smc at ``rate_hz`` for ``seconds`` of the paper's move, with the
    recorder beside them as the demo runs it; the CPU over the run after its first 0.5 s.

    Parameters
    ----------
    controller_file, plant_file : Path
        fo_smc's and plant_sim's parameters files.
    rate_hz : float
        The rate of both nodes [Hz].
    seconds : float
        The run's length [s].
    priority : int, optional
        ``rt.priority`` of both nodes (None: the files').
    recorder : bool
        ``flexlink record`` beside the nodes (the demo's topics), as a user records a run.
    """
    tr = RateTrial(rate_hz=rate_hz, seconds=seconds)
    tmp = Path(tempfile.mkdtemp(prefix="flexlink-doctor-"))
    env = dict(
        os.environ,
        ROS_DOMAIN_ID=str(150 + os.getpid() % 80),
        ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
    )
    rt = {} if priority is None else {"rt.priority": priority}
    stats = tmp / "stats.json"
    ctrl_log, plant_log = open(tmp / "fo_smc.log", "w"), open(tmp / "plant.log", "w+")
    ctrl = subprocess.Popen(
        _node(
            "flexlink_control.nodes.fo_smc",
            [controller_file],
            {"rate_hz": rate_hz, "reference.mode": "regulation", **rt},
        ),
        env=env,
        stdout=ctrl_log,
        stderr=subprocess.STDOUT,
    )
    plant = rec = None
    rec_log = open(tmp / "record.log", "w")
    try:
        if recorder:
            rec, tr.error = _start_recorder(tmp, env, rec_log)
            if tr.error:
                return tr
        else:
            time.sleep(1.0)
        plant = subprocess.Popen(
            _node(
                "flexlink_sim.node",
                [plant_file],
                {
                    "rate_hz": rate_hz,
                    "timing": "realtime",
                    "duration": seconds,
                    "stats_file": stats,
                    "wait_for_controller": 30.0,
                    "min_subscribers": 2 if recorder else 1,
                    **rt,
                },
            ),
            env=env,
            stdout=plant_log,
            stderr=subprocess.STDOUT,
        )
        t_end = time.monotonic() + 60
        while "running realtime" not in (tmp / "plant.log").read_text():
            if plant.poll() is not None or time.monotonic() > t_end:
                tr.error = "plant_sim did not start: " + (tmp / "plant.log").read_text()[-300:]
                return tr
            time.sleep(0.02)
        time.sleep(0.5)
        t0, c0, p0 = time.monotonic(), _cpu(ctrl.pid), _cpu(plant.pid)
        r0 = _cpu(rec.pid) if rec is not None else 0.0
        time.sleep(max(0.5, seconds - 1.0))
        wall = time.monotonic() - t0
        tr.fo_smc_cpu = (_cpu(ctrl.pid) - c0) / wall
        tr.plant_cpu = (_cpu(plant.pid) - p0) / wall
        if rec is not None:
            tr.recorder_cpu = (_cpu(rec.pid) - r0) / wall
        plant.wait(timeout=seconds * 5 + 30)
    finally:
        for p in (plant, ctrl, rec):
            if p is not None and p.poll() is None:
                p.send_signal(2)
        for p in (plant, ctrl, rec):
            if p is not None:
                try:
                    p.wait(15)
                except subprocess.TimeoutExpired:
                    p.kill()
        ctrl_log.close()
        plant_log.close()
        rec_log.close()
    _read_results(tr, tmp, stats)
    return tr


def _read_results(tr: RateTrial, tmp: Path, stats: Path) -> None:
    """The trial's late share, steps, withheld answers and stop from the nodes' files; its
    verdict.
    """
    if stats.exists():
        st = json.loads(stats.read_text())
        tr.late_fraction = float(st.get("late_fraction") or 0.0)
    log = (tmp / "fo_smc.log").read_text()
    m = re.search(r"stopping after (\d+) control steps.*?(\d+) stale answers withheld", log)
    if m:
        tr.steps, tr.withheld = int(m.group(1)), int(m.group(2))
    m = re.search(r"the loop is not held: ([^;]*)", log)
    if m:
        tr.stopped = m.group(1)
    cores = len(os.sched_getaffinity(0))
    tr.holds = (
        not tr.stopped
        and tr.late_or_withheld <= LATE_LIMIT
        and tr.fo_smc_cpu + tr.plant_cpu <= CPU_LIMIT * cores
    )


def diagnose(
    controller_file: Path,
    plant_file: Path,
    rate_hz: float,
    seconds: float = 3.0,
    *,
    rates: tuple[float, ...] = (500.0, 250.0, 200.0, 100.0),
    repeats: int = 3,
    recorder: bool = True,
    say=print,
) -> dict:
    """The machine check: privileges, then the configured rate, then lower ones until one
    holds. Returns what was measured (for ``--json``); ``say`` prints the progress.

    Parameters
    ----------
    controller_file, plant_file : Path
        fo_smc's and plant_sim's parameters files.
    rate_hz : float
        The configured rate [Hz].
    seconds : float
        The length of each trial [s].
    rates : tuple of float
        The lower rates tried in turn [Hz].
    repeats : int
        Trials per rate: the rate holds when no trial was stopped, the late or withheld share
        of all of them together is within ``LATE_LIMIT`` and the median trial's CPU within
        ``CPU_LIMIT``.
    recorder : bool
        ``flexlink record`` beside the nodes in every trial.
    say : callable
        Prints a line of progress.
    """
    priv = privileges()
    say(
        f"machine: {priv['cores']} core(s) for this process; SCHED_FIFO "
        + ("allowed" if priv["fifo"] else f"NOT allowed ({priv['fifo_error']})")
        + f"; RLIMIT_RTPRIO {priv['rtprio_limit']}, RLIMIT_MEMLOCK {priv['memlock_limit']}"
    )
    trials, verdicts = [], []
    beside = " with the recorder" if recorder else ""
    for r in (rate_hz, *[x for x in rates if x < rate_hz]):
        here = []
        for i in range(repeats):
            say(
                f"trying {r:g} Hz ({i + 1}/{repeats}): plant_sim and fo_smc{beside} for "
                f"{seconds:g} s ..."
            )
            t = trial(controller_file, plant_file, r, seconds, recorder=recorder)
            here.append(t)
            if t.error:
                say(f"  {t.error}")
                break
            say(
                f"  fo_smc {100 * t.fo_smc_cpu:.0f} % of a core ({t.us_per_sample:.0f} us per "
                f"sample), plant_sim {100 * t.plant_cpu:.0f} %"
                + (f", recorder {100 * t.recorder_cpu:.0f} %" if recorder else "")
                + f"; late {100 * t.late_fraction:.1f} %, withheld {t.withheld}"
                + (f"; stopped: {t.stopped}" if t.stopped else "")
            )
        trials += here
        v = _judge_rate(r, here)
        verdicts.append(v)
        say(f"  {r:g} Hz: " + v["summary"])
        if v["holds"] or any(t.error for t in here):
            break
    ok = next((v for v in verdicts if v["holds"]), None)
    advice = []
    if not priv["fifo"]:
        advice.append(
            "grant real-time scheduling (rtprio in /etc/security/limits.conf for your group, or "
            "setcap cap_sys_nice+ep on the interpreter): with normal scheduling a busy program "
            "beside the loop delays it"
        )
    if priv["cores"] < 2:
        advice.append("give the loop at least 2 cores: plant (or driver) and controller each")
    if ok is None:
        verdict = (
            f"no rate down to {trials[-1].rate_hz:g} Hz holds here: the loop is not driven "
            "safely on this machine as it is"
        )
    elif ok["rate_hz"] == rate_hz:
        verdict = f"{rate_hz:g} Hz holds on this machine"
    else:
        verdict = (
            f"{rate_hz:g} Hz does not hold here; {ok['rate_hz']:g} Hz does: set rate_hz: "
            f"{ok['rate_hz']:.1f} in the controller's and the driver's files (the design is "
            "verified at any rate_hz: 'flexlink design' checks it)"
        )
    say("doctor: " + verdict + ("; " + "; ".join(advice) if advice else ""))
    return {
        "privileges": priv,
        "trials": [asdict(t) | {"us_per_sample": t.us_per_sample} for t in trials],
        "rates": verdicts,
        "holds_at_hz": ok["rate_hz"] if ok else None,
        "verdict": verdict,
        "advice": advice,
    }


def _judge_rate(rate_hz: float, trials: list[RateTrial]) -> dict:
    """A rate's verdict from all of its trials: held when none was stopped or failed, the late
    or withheld answers of all of them together within ``LATE_LIMIT`` and the median trial's
    CPU within ``CPU_LIMIT`` of the cores (one trial's burst does not decide alone).
    """
    import statistics

    bad = [t.late_or_withheld for t in trials if not t.error]
    cpu = [t.fo_smc_cpu + t.plant_cpu for t in trials if not t.error]
    cores = len(os.sched_getaffinity(0))
    stopped = [t.stopped for t in trials if t.stopped]
    failed = [t.error for t in trials if t.error]
    pooled = sum(bad) / len(bad) if bad else float("nan")
    mid_cpu = statistics.median(cpu) if cpu else float("nan")
    holds = not failed and not stopped and pooled <= LATE_LIMIT and mid_cpu <= CPU_LIMIT * cores
    why = []
    if failed:
        why.append(failed[0])
    if stopped:
        why.append(f"stopped in {len(stopped)} of {len(trials)} trials ({stopped[0]})")
    if bad and pooled > LATE_LIMIT:
        why.append(f"{100 * pooled:.1f} % late or withheld (limit {100 * LATE_LIMIT:g} %)")
    if cpu and mid_cpu > CPU_LIMIT * cores:
        why.append(
            f"the nodes use {100 * mid_cpu:.0f} % of a core (limit {CPU_LIMIT * cores:g} cores)"
        )
    spread = f"{100 * min(bad):.1f}..{100 * max(bad):.1f} %" if bad else "n/a"
    summary = (
        f"{'holds' if holds else 'does not hold'} over {len(trials)} trials "
        f"({100 * pooled:.2f} % late or withheld, per trial {spread})"
        + ("" if holds else ": " + "; ".join(why))
    )
    return {
        "rate_hz": rate_hz,
        "trials": len(trials),
        "late_or_withheld": pooled,
        "per_trial": bad,
        "cpu_median": mid_cpu,
        "holds": holds,
        "summary": summary,
    }

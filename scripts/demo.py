#!/usr/bin/env python3
"""The main job on the embedded simulator, as separate processes.

Starts ``flexlink record``, ``plant_sim`` (realtime, 1 kHz) and ``fo_smc`` as
three processes on a private ROS domain, runs the paper's scenario, stops
them cleanly, and writes the report (figures, metrics.json, side by side with
the offline simulation).  Usage: ``python scripts/demo.py --scenario regulation --out out/demo``.

Another arm: ``--controller FILE`` in place of config/fo_smc.yaml, ``--plant FILE`` over
config/plant_sim.yaml, and single parameters with ``--set-controller K=V`` / ``--set-plant K=V``
(for example the physical link with hub friction, its dither and compensation, from rest:
``--controller config/physical/fo_smc.yaml --plant config/physical/plant_sim.yaml
--set-plant friction.coulomb=0.02 --set-plant 'initial_state=[0.765]'
--set-controller control.dither_amplitude=0.05 ...``). The parameters that ran are written to
``OUT/fo_smc_params.yaml`` and ``OUT/plant_sim_params.yaml``; the report's offline overlay uses
them.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BIN = Path(sys.executable).parent


def exe(name: str) -> list[str]:
    p = BIN / name
    if p.exists():
        return [str(p)]
    mod = {
        "fo_smc": "flexlink_control.nodes.fo_smc",
        "plant_sim": "flexlink_sim.node",
        "flexlink": "flexlink_control.cli",
    }[name]
    return [sys.executable, "-m", mod]


def stop(p: subprocess.Popen, name: str, timeout: float = 10.0) -> int:
    if p.poll() is None:
        p.send_signal(signal.SIGINT)
        try:
            p.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            print(f"demo: {name} did not stop on SIGINT; killing it", file=sys.stderr)
            p.kill()
            p.wait()
    return p.returncode


def _plan(a, out: Path, cfg: Path, env: dict) -> list[str] | None:
    """fo_smc's arguments for the planned scenario (the arm's minimum-time move from where the
    plant that runs starts, made by ``flexlink plan``); [] for the others, None if the plan
    failed."""
    if a.scenario != "planned":
        return []
    plan = out / "plan.json"
    r = subprocess.run(
        exe("flexlink")
        + ["plan", str(out / "fo_smc_params.yaml"), "--plant", str(out / "plant_sim_params.yaml")]
        + ["--out", str(plan), "--quiet"],
        env=env,
        capture_output=True,
        text=True,
    )
    if r.returncode != 0:
        print(r.stderr, file=sys.stderr)
        return None
    print("demo: " + r.stdout.splitlines()[0], flush=True)
    return ["-p", f"reference.plan_file:={plan}"]


def _setting(text: str) -> tuple[str, object]:
    """``K=V`` of --set-controller / --set-plant: the name and the YAML value."""
    import yaml

    k, sep, v = text.partition("=")
    if not sep or not k.strip():
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE, got {text!r}")
    try:
        return k.strip(), yaml.safe_load(v)
    except yaml.YAMLError:
        raise argparse.ArgumentTypeError(f"{text!r}: the value is not YAML") from None


def _merged(node: str, files: list[Path], sets: list, dest: Path) -> Path:
    """One parameters file of ``node``: ``files`` in order (later wins), then ``sets``."""
    from flexlink_control.core.params import dump_params_file, load_params_file

    flat: dict = {}
    for f in files:
        flat.update(load_params_file(f, node))
    flat.update(dict(sets))
    dest.write_text(dump_params_file(flat, node))
    return dest


def _num(v) -> float | None:
    """A finite number from metrics.json, else None (NaN is written as null)."""
    return float(v) if isinstance(v, (int, float)) and math.isfinite(v) else None


def _summary(a, out: Path) -> int:
    """What the run did: settling, the loop's timing, the difference from offline, the files.
    A run that cannot be judged (samples missing, metrics not finite) is said in one line with
    the counts; returns the exit code."""
    m = json.loads((out / "metrics.json").read_text())
    st = json.loads((out / "plant_stats.json").read_text())
    tm = m["timing"]
    planned = a.scenario == "planned"  # a move: its time to the target, not to the plan
    st_s = _num(m.get("settling_time_target_1mrad" if planned else "settling_time_1mrad"))
    err = _num(m.get("final_tip_error_rad"))
    peak = _num(m.get("peak_command"))
    loop = (
        f"{st['measurements']} measurements published, {st['commands']} commands received "
        f"({st['late_commands']} late); the bag holds {tm.get('measurements')} measurements and "
        f"{tm.get('controller_steps')} controller steps"
    )
    rec_log = out / "record.log"
    for ln in rec_log.read_text().splitlines() if rec_log.exists() else []:
        if ln.startswith("flexlink record:") and "lost" in ln:
            print(f"demo: {ln}", file=sys.stderr)  # the recorder's losses, named
    if err is None or peak is None:
        print(
            f"demo: {a.scenario}: the run cannot be judged (final tip error "
            f"{m.get('final_tip_error_rad')}, peak torque {m.get('peak_command')}): {loop}; "
            f"see {out}/fo_smc.log and record.log; 'flexlink doctor' measures what this "
            "machine holds",
            file=sys.stderr,
        )
        return 1
    st_txt = f"{st_s:.3f} s on" if st_s is not None else "never (within the run)"
    what = "target" if planned else "theta_d"
    print(
        f"demo: {a.scenario} done. |theta_t - {what}| < 1 mrad from t = {st_txt}; "
        f"final tip error {err * 1e3:.3f} mrad; peak torque {peak:.3f} N m"
    )
    print(
        f"demo: loop: {st['measurements']} measurements at {st['measurement_rate_hz']:.1f} Hz, "
        f"{st['late_commands']} late commands, "
        f"latency p50 {st['latency_p50_us']:.0f} us p99 {st['latency_p99_us']:.0f} us; bag: "
        f"{tm['measurements']} measurements, {tm['controller_steps']} controller steps"
    )
    d = m.get("offline_comparison", {})
    if d:
        dt_, du_ = _num(d.get("max_abs_diff_theta_t")), _num(d.get("max_abs_diff_u"))
        if dt_ is not None and du_ is not None:
            print(
                "demo: largest difference from the offline simulation "
                f"(command delay {'1 period' if a.timing == 'realtime' else '0'}): tip "
                f"{dt_ * 1e3:.3f} mrad, torque {du_:.3f} N m"
            )
    print(
        f"demo: figures {out}/positions.png, sliding.png, control.png; animation {out}/beam.gif; "
        f"report {out}/report.html; "
        f"bag {out}/bag"
    )
    if st_s is None:
        print(f"demo: {a.scenario}: did not settle within the run: {loop}", file=sys.stderr)
        return 1
    return 0


def _args():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--scenario", choices=("regulation", "tracking", "planned"), default="regulation"
    )
    ap.add_argument(
        "--duration",
        type=float,
        help="simulated seconds (default 4 regulation and planned, 6 tracking)",
    )
    ap.add_argument("--out", default="out/demo")
    ap.add_argument("--timing", choices=("realtime", "lockstep"), default="realtime")
    ap.add_argument("--controller", help="fo_smc's parameters (default config/fo_smc.yaml)")
    ap.add_argument("--plant", help="plant_sim's parameters over config/plant_sim.yaml")
    ap.add_argument("--set-controller", type=_setting, action="append", default=[], metavar="K=V")
    ap.add_argument("--set-plant", type=_setting, action="append", default=[], metavar="K=V")
    a = ap.parse_args()
    for f in (a.controller, a.plant):
        if f and not Path(f).is_file():
            ap.error(f"no parameters file {f}")
    return a


def _params_files(a, out: Path, cfg: Path) -> tuple[Path, Path] | None:
    """The parameters that run, one file per node in ``out`` (None: refused, said)."""
    from flexlink_control.core.errors import ConfigError

    try:
        ctrl_file = _merged(
            "fo_smc",
            [Path(a.controller) if a.controller else cfg / "fo_smc.yaml"],
            a.set_controller,
            out / "fo_smc_params.yaml",
        )
        plant_file = _merged(
            "plant_sim",
            [cfg / "plant_sim.yaml"] + ([Path(a.plant)] if a.plant else []),
            a.set_plant,
            out / "plant_sim_params.yaml",
        )
    except ConfigError as exc:
        print(f"demo: {exc}", file=sys.stderr)
        return None
    return ctrl_file, plant_file


def main() -> int:
    a = _args()
    duration = a.duration or (6.0 if a.scenario == "tracking" else 4.0)
    out = Path(a.out)
    shutil.rmtree(out, ignore_errors=True)  # a fresh directory: no file of an earlier run left
    out.mkdir(parents=True)
    env = dict(os.environ)
    env.setdefault("ROS_DOMAIN_ID", str(1 + os.getpid() % 101))
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["PYTHONUNBUFFERED"] = "1"
    cfg = ROOT / "config"
    files = _params_files(a, out, cfg)
    if files is None:
        return 2
    ctrl_file, plant_file = files
    logs = {n: open(out / f"{n}.log", "w") for n in ("record", "plant_sim", "fo_smc")}
    procs: dict[str, subprocess.Popen] = {}
    ready = Path(tempfile.mkdtemp()) / "ready"
    print(
        f"demo: {a.scenario}, {duration:g} s at 1 kHz ({a.timing}), "
        f"ROS_DOMAIN_ID={env['ROS_DOMAIN_ID']}; logs in {out}/",
        flush=True,
    )
    plan_args = _plan(a, out, cfg, env)
    if plan_args is None:
        return 1
    try:
        # Controller and recorder first; the plant starts when both are connected,
        # so that the bag holds the run from its first sample.
        procs["fo_smc"] = subprocess.Popen(
            exe("fo_smc")
            + [
                "--ros-args",
                "--params-file",
                str(ctrl_file),
                "-p",
                f"reference.mode:={a.scenario}",
                "-p",
                f"use_sim_time:={'true' if a.timing == 'lockstep' else 'false'}",
                *plan_args,
            ],
            env=env,
            stdout=logs["fo_smc"],
            stderr=subprocess.STDOUT,
        )
        procs["record"] = subprocess.Popen(
            exe("flexlink")
            + [
                "record",
                "--out",
                str(out / "bag"),
                "--until-idle",
                "2.0",
                "--ready-file",
                str(ready),
                "--wait-publishers",
                "/fo_smc/signals",
                "/effort_controller/commands",
            ],
            env=env,
            stdout=logs["record"],
            stderr=subprocess.STDOUT,
        )
        t_end = time.monotonic() + 60
        while not ready.exists():
            if (
                procs["record"].poll() is not None
                or procs["fo_smc"].poll() is not None
                or time.monotonic() > t_end
            ):
                raise RuntimeError(
                    f"the controller or the recorder did not start; see {out}/fo_smc.log and "
                    "record.log"
                )
            time.sleep(0.05)
        procs["plant_sim"] = subprocess.Popen(
            exe("plant_sim")
            + [
                "--ros-args",
                "--params-file",
                str(plant_file),
                "-p",
                f"timing:={a.timing}",
                "-p",
                f"duration:={duration}",
                "-p",
                "min_subscribers:=2",
                "-p",
                "wait_for_controller:=30.0",
                "-p",
                f"stats_file:={out / 'plant_stats.json'}",
            ],
            env=env,
            stdout=logs["plant_sim"],
            stderr=subprocess.STDOUT,
        )
        print("demo: plant_sim, fo_smc and the recorder are running ...", flush=True)
        rc = procs["plant_sim"].wait(timeout=duration * 20 + 60)
        if rc != 0:
            raise RuntimeError(f"plant_sim exited with {rc}; see {out / 'plant_sim.log'}")
        stop(procs["fo_smc"], "fo_smc")
        try:
            procs["record"].wait(timeout=15)
        except subprocess.TimeoutExpired:
            stop(procs["record"], "record")
    except (RuntimeError, subprocess.TimeoutExpired) as exc:
        print(f"demo: {exc}", file=sys.stderr)
        return 1
    finally:
        for n, p in procs.items():
            stop(p, n)
        for f in logs.values():
            f.close()
    for cmd in (
        ["animate", str(out / "bag"), "--out", str(out / "beam.gif"), "--fps", "20"],
        # plant_sim in realtime applies each command from the next tick (command_timing:
        # next_tick): the offline run it is compared with has that one-period delay
        ["report", str(out / "bag"), "--out", str(out), "--overlay", "--scenario", a.scenario]
        + ["--controller", str(ctrl_file), "--plant", str(plant_file)]
        + ["--overlay-delay", "1" if a.timing == "realtime" else "0"]
        + (["--plan", str(out / "plan.json")] if a.scenario == "planned" else [])
        + ["--html", "--embed", str(out / "beam.gif")],
    ):
        r = subprocess.run(exe("flexlink") + cmd, env=env, capture_output=True, text=True)
        if r.returncode != 0:
            print(r.stderr, file=sys.stderr)
            return 1
    return _judge(a, out)


def _judge(a, out: Path) -> int:
    try:
        return _summary(a, out)
    except (OSError, KeyError, ValueError, TypeError) as exc:
        print(
            f"demo: {a.scenario}: the run's results are incomplete ({exc!r}); see {out}/",
            file=sys.stderr,
        )
        return 1


if __name__ == "__main__":
    sys.exit(main())

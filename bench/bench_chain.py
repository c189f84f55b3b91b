#!/usr/bin/env python3
"""docs/your-arm.md's chain end to end on arms with hub friction and stiction (issue 43, item 5).

Each arm is the physical link (``config/physical/``) with hub Coulomb friction, stiction, an
encoder's step on both angles and a tip mass: the arm a user has and the package does not know.
The chain is run as a user runs it, with the CLI and the files it writes:

1. the excitation (``excite``'s default waveform, 20 s) and the friction experiment
   (``config/excite_friction.yaml``'s numbers) recorded on the arm, offline at 1 kHz, as CSV;
2. ``flexlink identify EXCITE --modes 3 --length 1.0 --configs ARM --friction FRICTION``;
3. ``flexlink tune ARM/fo_smc.yaml`` (``--tune``; its time budget ``--tune-budget``);
4. ``flexlink design ARM/fo_smc.yaml`` (its verdict, exit code);
5. the prediction: ``flexlink simulate`` on the generated ``ARM/plant_sim.yaml`` for a regulation
   (the arm at rest at 0, the target ``--target``) and the planned move of ``flexlink plan``;
6. the same two runs on the true arm (its plant file), and three goals one after the other;
7. with ``--realtime N``: both moves N times each in real time (``scripts/demo.py``: plant_sim
   at 1 kHz with the true arm, fo_smc with the chain's file, the recorder), against the offline
   run on the true arm with the command a period late.

Judged (issue 43's targets): each run on the true arm within 1.15x of the prediction, and at
rest after it (the tip's range over the last second below twice the encoder step); in real
time, within 0.05 s of the offline run.
Results in bench/results/chain.json; docs/your-arm.md quotes them.

    python bench/bench_chain.py [--draws 4] [--seed 3] [--tune] [--realtime 3] [--keep DIR]
"""

from __future__ import annotations

import argparse
import csv
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

from flexlink_control.core.laws.excitation import Excitation, ExcitationConfig  # noqa: E402
from flexlink_control.core.laws.frictiontest import FrictionTest  # noqa: E402
from flexlink_control.sim.loader import Setup  # noqa: E402

from common import ROOT, save

PHYSICAL = ROOT / "config" / "physical"
#: issue 43's two arms: (Coulomb, stiction, encoder step, tip mass)
ISSUE_ARMS = [(0.006, 0.009, 5e-4, 0.02), (0.01, 0.015, 3e-4, 0.02)]


def cli(*args: str, timeout: float = 900.0) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "flexlink_control.cli", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, cwd=ROOT)


def _overrides(arm, start: float) -> dict:
    coulomb, stiction, q, m_p = arm
    return {
        "friction.coulomb": coulomb,
        "friction.stiction": stiction,
        "quantization": [q, q],
        "model.m_p": m_p,
        "initial_state": [start] + [0.0] * 11,
    }


def true_plant_file(arm, path: Path, start: float = 0.0) -> Path:
    """The true arm's plant_sim file: the physical link's with the arm's friction and encoder."""
    doc = yaml.safe_load((PHYSICAL / "plant_sim.yaml").read_text())
    p = doc["plant_sim"]["ros__parameters"]
    for key, value in _overrides(arm, start).items():
        node = p
        *head, last = key.split(".")
        for h in head:
            node = node[h]
        node[last] = value
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def record(arm, law_of, path: Path) -> float:
    """Run a recording law on the true arm from rest at 0 and write t, u, theta_c, theta_t."""
    s = Setup.from_files(
        PHYSICAL / "fo_smc.yaml", PHYSICAL / "plant_sim.yaml", plant_overrides=_overrides(arm, 0.0)
    )
    law = law_of(s.plant.dt)
    s.plant.reset()
    rows = []
    while not law.finished and len(rows) < 300_000:
        yc, yt = s.plant.measure()
        r = law.step(yc, yt)
        rows.append((len(rows) * s.plant.dt, r.u_applied, yc, yt))
        s.plant.step(r.u_applied)
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["t", "u", "theta_c", "theta_t"])
        w.writerows(rows)
    return rows[-1][0]


def _finite(v) -> float | None:
    """A finite number from metrics.json, else None (a run that never settled says inf)."""
    return float(v) if isinstance(v, (int, float)) and np.isfinite(v) else None


def simulate(controller: Path, plant: Path, out: Path, *extra: str) -> dict:
    r = cli(
        "simulate",
        "--controller",
        str(controller),
        "--plant",
        str(plant),
        "--out",
        str(out),
        "--no-figures",
        "--quiet",
        *extra,
    )
    if r.returncode != 0:
        return {"error": r.stderr.strip().splitlines()[-1] if r.stderr.strip() else "failed"}
    m = json.loads((out / "metrics.json").read_text())
    tr = np.genfromtxt(out / "trajectory.csv", delimiter=",", names=True)
    return {
        "settling_s": _finite(m["settling_time_target_1mrad"]),
        "tip_range_last_s": _last_range(tr),
    }


def _last_range(tr) -> float:
    names = tr.dtype.names
    tip = "theta_t_meas" if "theta_t_meas" in names else "theta_t"
    t = tr["t"]
    last = tr[tip][t >= t[-1] - 1.0]
    return float(np.ptp(last))


GOALS = (0.785, 0.5, 0.7)  # docs/your-arm.md's step 6: flexlink goal 0.785 0.5 0.7
GOAL_WAIT = 1.5  # each goal this long after the move before it ended [s]
GOAL_TAIL = 3.0  # the run ends this long after the last move ended [s]


def goals(controller: Path, plan: Path, plant: Path) -> dict:
    """The three goals of docs/your-arm.md one after the other (each planned by the node's
    planner, ``plan_for``, from the goal before it, sent GOAL_WAIT after that move's plan
    ended), offline: each move's settling (1 mrad, held 0.3 s) and the tip's range over the
    last second of a run that ends GOAL_TAIL after the last move's plan."""
    from flexlink_control.core.planning import MoveSequence, plan_for
    from flexlink_control.sim.moves import split_moves
    from flexlink_control.sim.simulate import run_closed_loop

    s = Setup.from_files(
        controller,
        plant,
        scenario="planned",
        controller_overrides={"reference.plan_file": str(plan)},
    )
    hold = float(s.plant.ss.C[1] @ s.plant.x)
    seq = MoveSequence(s.design, hold)
    t0, start = 0.1, hold
    for g in GOALS:
        p = plan_for(s.config, start, g)
        seq.add(t0, p)
        t0, start = t0 + p.horizon + GOAL_WAIT, g
    tr = run_closed_loop(s.controller, s.plant, seq, t0 - GOAL_WAIT + GOAL_TAIL)
    moves = split_moves(tr.t, tr.theta_t, tr.theta_d, 1e-3, 0.3)
    last = tr.theta_t[tr.t >= tr.t[-1] - 1.0]
    return {
        "settling_s": [m["settling_time_s"] for m in moves],
        "planned_s": [m["planned_s"] for m in moves],
        "tip_range_last_s": float(np.ptp(last)),
    }


def _late(plant: Path, dest: Path) -> Path:
    """A plant file whose command acts a period late (offline), as in real time."""
    doc = yaml.safe_load(plant.read_text())
    doc["plant_sim"]["ros__parameters"]["delay"] = 1.0
    dest.write_text(yaml.safe_dump(doc, sort_keys=False))
    return dest


def realtime(controller: Path, plant: Path, generated: Path, work: Path, runs: int) -> dict:
    """The regulation and the planned move in real time on the README's setup
    (``scripts/demo.py``: plant_sim at 1 kHz with the true arm, fo_smc with the chain's file,
    the recorder), ``runs`` each, against the offline run on the true arm with the command one
    period late (plant_sim in real time applies a command from its next tick), and the
    prediction made so (``flexlink simulate`` on the generated plant with ``delay: 1``)."""
    late = _late(plant, work / "true_plant_delay1.yaml")
    gen_late = _late(generated, work / "generated_plant_delay1.yaml")
    out = {}
    for scen in ("regulation", "planned"):
        extra = ("--scenario", "planned", "--plan", str(work / "plan.json"))
        extra = (*("--duration", "4"), *(extra if scen == "planned" else ()))
        o = simulate(controller, late, work / f"offline_{scen}_delay1", *extra)
        pred = simulate(controller, gen_late, work / f"predicted_{scen}_delay1", *extra)
        rows = []
        for k in range(runs):
            d = work / f"rt_{scen}_{k}"
            r = subprocess.run(
                [sys.executable, str(ROOT / "scripts" / "demo.py"), "--out", str(d)]
                + ["--scenario", scen, "--controller", str(controller), "--plant", str(plant)],
                capture_output=True,
                text=True,
                timeout=300,
                cwd=ROOT,
            )
            try:
                m = json.loads((d / "metrics.json").read_text())
                st = json.loads((d / "plant_stats.json").read_text())
            except (OSError, ValueError):
                rows.append({"rc": r.returncode, "error": r.stderr.strip()[-300:]})
                continue
            log = (d / "fo_smc.log").read_text() if (d / "fo_smc.log").exists() else ""
            rows.append(
                {
                    "rc": r.returncode,
                    "settling_s": _finite(m.get("settling_time_target_1mrad")),
                    "late_fraction": st.get("late_fraction"),
                    "stopped": next(
                        (ln.split("]: ", 1)[-1] for ln in log.splitlines() if "[ERROR]" in ln),
                        None,
                    ),
                }
            )
        ok = [
            r.get("settling_s") is not None
            and o.get("settling_s") is not None
            and abs(r["settling_s"] - o["settling_s"]) <= 0.05
            for r in rows
        ]
        out[scen] = {
            "predicted_s": pred.get("settling_s"),
            "offline_s": o.get("settling_s"),
            "runs": rows,
            "within_0.05_s": sum(ok),
        }
    return out


def one(arm, work: Path, target: float, tune: bool, budget: float, rt_runs: int = 0) -> dict:
    coulomb, stiction, q, m_p = arm
    row: dict = {"coulomb": coulomb, "stiction": stiction, "encoder_rad": q, "tip_mass_kg": m_p}
    t0 = time.monotonic()
    steps = {}
    record(
        arm,
        lambda dt: Excitation(
            ExcitationConfig(duration=20.0, hold_before=0.0, hold_after=0.0), dt
        ),
        work / "excite.csv",
    )
    record(
        arm,
        lambda dt: FrictionTest(ExcitationConfig(waveform="friction"), dt),
        work / "friction.csv",
    )
    steps["record_s"] = time.monotonic() - t0
    t1 = time.monotonic()
    r = cli(
        "identify",
        str(work / "excite.csv"),
        "--modes",
        "3",
        "--length",
        "1.0",
        "--out",
        str(work / "model.yaml"),
        "--configs",
        str(work / "arm"),
        "--friction",
        str(work / "friction.csv"),
    )
    steps["identify_s"] = time.monotonic() - t1
    if r.returncode != 0:
        return row | {"error": "identify: " + r.stderr.strip().splitlines()[-1]}
    fo = work / "arm" / "fo_smc.yaml"
    gen_plant = work / "arm" / "plant_sim.yaml"
    gp = yaml.safe_load(gen_plant.read_text())["plant_sim"]["ros__parameters"]
    row["identified"] = {
        "coulomb": gp.get("friction", {}).get("coulomb"),
        "stiction": gp.get("friction", {}).get("stiction"),
        "quantization": gp.get("quantization"),
    }
    if tune:
        t1 = time.monotonic()
        r = cli("tune", str(fo), "--out", str(fo), "--time-budget", str(budget), "--quiet")
        steps["tune_s"] = time.monotonic() - t1
        if r.returncode != 0:
            return row | {"error": "tune: " + r.stderr.strip().splitlines()[-1]}
    t1 = time.monotonic()
    r = cli("design", str(fo), "--plant", str(gen_plant))
    steps["design_s"] = time.monotonic() - t1
    row["design_exit"] = r.returncode
    row["design_says"] = [ln for ln in r.stdout.splitlines() if "limit cycle" in ln][:2]
    # both plants start at rest at 0 (where the recordings started); the regulation's target
    # and the planned move's end are --target
    truth = true_plant_file(arm, work / "true_plant.yaml")
    for plant in (gen_plant, truth):
        doc = yaml.safe_load(plant.read_text())
        pp = doc["plant_sim"]["ros__parameters"]
        pp["initial_state"] = [0.0] * len(pp["initial_state"])
        plant.write_text(yaml.safe_dump(doc, sort_keys=False))
    reg = work / "regulation.yaml"
    doc = yaml.safe_load(fo.read_text())
    ref = doc["fo_smc"]["ros__parameters"].setdefault("reference", {})
    ref["mode"] = "regulation"
    ref["target"] = target
    reg.write_text(yaml.safe_dump(doc, sort_keys=False))
    plan = work / "plan.json"
    r = cli(
        "plan",
        str(reg),
        "--plant",
        str(gen_plant),
        "--start",
        "0",
        "--target",
        str(target),
        "--out",
        str(plan),
        "--no-figures",
        "--quiet",
    )
    if r.returncode != 0:
        return row | {"error": "plan: " + r.stderr.strip().splitlines()[-1]}
    runs = {}
    for scen, extra in (
        ("regulation", ()),
        ("planned", ("--scenario", "planned", "--plan", str(plan))),
    ):
        for name, plant in (("predicted", gen_plant), ("true", truth)):
            runs[f"{scen}_{name}"] = simulate(
                reg, plant, work / f"{scen}_{name}", "--duration", "8", *extra
            )
    for name, plant in (("predicted", gen_plant), ("true", truth)):
        runs[f"goals_{name}"] = goals(reg, plan, plant)
    steps["simulate_s"] = time.monotonic() - t1 - steps["design_s"]
    row["runs"] = runs
    if rt_runs:
        row["realtime"] = realtime(reg, truth, gen_plant, work, rt_runs)
    row["steps"] = {k: round(v, 1) for k, v in steps.items()}
    row["chain_s"] = round(time.monotonic() - t0, 1)
    return row | _judged(runs, q)


def _judged(runs: dict, q: float) -> dict:
    """Each run on the true arm against its prediction (the ratio of the settling times, the
    largest over the goals' moves) and at rest after it (the tip's range over the last second
    below twice the encoder step)."""
    out: dict = {}
    for scen in ("regulation", "planned"):
        p, t = runs[f"{scen}_predicted"], runs[f"{scen}_true"]
        if "error" in p or "error" in t or p["settling_s"] is None or t["settling_s"] is None:
            out[f"{scen}_ratio"] = None
            out[f"{scen}_at_rest"] = False
            continue
        out[f"{scen}_ratio"] = round(t["settling_s"] / p["settling_s"], 3)
        out[f"{scen}_at_rest"] = t["tip_range_last_s"] < 2 * q
    gp, gt = runs["goals_predicted"]["settling_s"], runs["goals_true"]["settling_s"]
    if None in gp or None in gt or len(gp) != len(gt):
        out["goals_ratio"] = None
    else:
        out["goals_ratio"] = round(max(b / a for a, b in zip(gp, gt, strict=True)), 3)
    out["goals_at_rest"] = runs["goals_true"]["tip_range_last_s"] < 2 * q
    out["ok"] = all(
        out[f"{s}_ratio"] is not None and out[f"{s}_ratio"] <= 1.15 and out[f"{s}_at_rest"]
        for s in ("regulation", "planned", "goals")
    )
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--draws", type=int, default=4, help="arms drawn beside the issue's two")
    ap.add_argument("--seed", type=int, default=3)
    ap.add_argument("--target", type=float, default=float(np.pi / 8))
    ap.add_argument("--tune", action="store_true", help="run flexlink tune in the chain")
    ap.add_argument("--tune-budget", type=float, default=170.0)
    ap.add_argument("--keep", type=Path, help="keep each arm's files under this folder")
    ap.add_argument(
        "--realtime",
        type=int,
        default=0,
        metavar="N",
        help="also N real-time runs of each move per arm (scripts/demo.py)",
    )
    a = ap.parse_args()
    if a.draws < 0 or a.tune_budget <= 0 or a.realtime < 0:
        print("error: --draws, --realtime must be >= 0 and --tune-budget > 0", file=sys.stderr)
        return 2
    rng = np.random.default_rng(a.seed)
    arms = [("issue", arm) for arm in ISSUE_ARMS]
    for _ in range(a.draws):
        fc = rng.uniform(0.003, 0.02)
        arms.append(
            (
                "drawn",
                (fc, fc * rng.uniform(1.0, 1.5), rng.uniform(1e-4, 1e-3), rng.uniform(0.0, 0.05)),
            )
        )
    rows = []
    t0 = time.monotonic()
    for k, (case, arm) in enumerate(arms):
        if a.keep:
            work = a.keep / f"arm{k}"
            work.mkdir(parents=True, exist_ok=True)
            r = one(arm, work, a.target, a.tune, a.tune_budget, a.realtime)
        else:
            with tempfile.TemporaryDirectory() as d:
                r = one(arm, Path(d), a.target, a.tune, a.tune_budget, a.realtime)
        r["case"] = case
        rows.append(r)
        save("chain", {"tuned": a.tune, "target": a.target, "arms": rows})  # each arm kept
        keys = ("regulation", "planned", "goals")
        said = {k: (r.get(f"{k}_ratio"), r.get(f"{k}_at_rest")) for k in keys}
        print(
            f"[{time.monotonic() - t0:5.0f} s] {k + 1}/{len(arms)} {case} {arm}: "
            f"{'ok ' if r.get('ok') else 'MISS'} (ratio, at rest) {said} {r.get('error') or ''}",
            flush=True,
        )
    save("chain", {"tuned": a.tune, "target": a.target, "arms": rows})
    return 0


if __name__ == "__main__":
    sys.exit(main())

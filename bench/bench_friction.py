#!/usr/bin/env python3
"""The friction experiment and its fit on simulated arms (issue 43's friction targets).

The experiment (``excite.waveform: friction``, the shipped ``config/excite_friction.yaml``
numbers) on the physical link (``config/physical/``) with hub Coulomb friction, stiction,
an encoder's step on both angles and a tip mass, offline at 1 kHz; the fit
(``flexlink_control.tools.identify.friction``) on its recording. Cases:

* ``grid``: Coulomb 0.003, 0.006, 0.01, 0.02 N m x stiction 1.0, 1.5x x encoder 0.1, 0.5,
  1 mrad x tip mass 0, 0.03 kg (48 arms);
* ``drawn``: arms drawn at random from the target range (Coulomb 0.003..0.02, stiction
  1..1.5x, encoder 0.1..1 mrad, tip mass 0..0.05 kg, viscous 0..0.005 N m s/rad), ``--draws``
  per seed of ``--seeds``.

Judged: the Coulomb level within 15 % and the breakaway within 25 %. Results in
bench/results/friction.json; docs/your-arm.md quotes them.
"""

from __future__ import annotations

import argparse
import itertools
import sys
import time

import numpy as np

from common import ROOT, save

sys.path.insert(0, str(ROOT / "test" / "tools"))

from test_friction_experiment import run_experiment  # noqa: E402

from flexlink_control.tools.identify.friction import fit_friction  # noqa: E402


def one(coulomb, ratio, q, m_p, viscous=0.0) -> dict:
    t, th, tt, u, _ = run_experiment(coulomb, coulomb * ratio, q, m_p, viscous=viscous)
    f = fit_friction(t, th, u, quantum=q, theta_t=tt)
    ec = f.coulomb / coulomb - 1.0
    eb = (f.breakaway or 0.0) / (coulomb * ratio) - 1.0
    return {
        "coulomb": coulomb,
        "stiction_ratio": ratio,
        "encoder_rad": q,
        "tip_mass_kg": m_p,
        "viscous": viscous,
        "coulomb_fit": f.coulomb,
        "coulomb_stderr": f.coulomb_stderr,
        "viscous_fit": f.viscous,
        "viscous_stderr": f.viscous_stderr,
        "breakaway_fit": f.breakaway,
        "coulomb_error": round(ec, 4),
        "breakaway_error": round(eb, 4),
        "seconds": round(float(t[-1]), 1),
        "ok": abs(ec) <= 0.15 and abs(eb) <= 0.25,
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="*", default=[7, 11])
    ap.add_argument("--draws", type=int, default=14, help="arms drawn per seed (default 14)")
    ap.add_argument("--no-grid", action="store_true")
    a = ap.parse_args()
    if a.draws < 0:
        print("error: --draws must be >= 0", file=sys.stderr)
        return 2
    arms = []
    if not a.no_grid:
        for fc, ratio, q, mp in itertools.product(
            (0.003, 0.006, 0.01, 0.02), (1.0, 1.5), (1e-4, 5e-4, 1e-3), (0.0, 0.03)
        ):
            arms.append(("grid", (fc, ratio, q, mp, 0.0)))
    for seed in a.seeds:
        rng = np.random.default_rng(seed)
        for _ in range(a.draws):
            arm = (
                rng.uniform(0.003, 0.02),
                rng.uniform(1.0, 1.5),
                rng.uniform(1e-4, 1e-3),
                rng.uniform(0.0, 0.05),
                rng.uniform(0.0, 0.005),
            )
            arms.append((f"drawn (seed {seed})", arm))
    rows = []
    t0 = time.monotonic()
    for k, (case, arm) in enumerate(arms):
        r = one(*arm) | {"case": case}
        rows.append(r)
        print(
            f"[{time.monotonic() - t0:5.0f} s] {k + 1}/{len(arms)} {case}: "
            f"{'ok ' if r['ok'] else 'MISS'} Coulomb {100 * r['coulomb_error']:+.1f} % "
            f"breakaway {100 * r['breakaway_error']:+.1f} %",
            flush=True,
        )
    summary = {}
    for case in dict.fromkeys(r["case"] for r in rows):
        rs = [r for r in rows if r["case"] == case]
        summary[case] = {
            "arms": len(rs),
            "coulomb_within_15pct": sum(abs(r["coulomb_error"]) <= 0.15 for r in rs),
            "breakaway_within_25pct": sum(abs(r["breakaway_error"]) <= 0.25 for r in rs),
            "worst_coulomb_error": max(abs(r["coulomb_error"]) for r in rs),
            "worst_breakaway_error": max(abs(r["breakaway_error"]) for r in rs),
        }
        print(case, summary[case], flush=True)
    save("friction", {"summary": summary, "arms": rows})
    return 0


if __name__ == "__main__":
    sys.exit(main())

#!/usr/bin/env python3
"""The offline loops of this checkout against another revision's, interleaved in one run.

A refactor of the hot loops must keep their speed; timing on a shared machine drifts, so the
two trees are timed alternately, ``--rounds`` times each, every round in a fresh interpreter
of its own tree, and the ratio of the medians is reported. Loops timed (10 s at 1 kHz, the
shipped configs, regulation): the fused loop on the exact plant (``flexlink simulate``), the
fused loop on a plant with hub friction and a half-period delay (the Monte Carlo's friction
draws), and the object loop (what the nodes run).

    python bench/bench_revisions.py REV [--rounds N]

REV is any git revision (a worktree of it is made in a temporary folder). Both trees must
agree on the results: the tips are compared to 1e-9 rad.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

#: one round, run in the tree under test (its own imports), printing JSON
ROUND = r"""
import json, sys, time
sys.path.insert(0, sys.argv[1])
import numpy as np
from flexlink_control.sim.loader import Setup
from flexlink_control.sim.simulate import run_closed_loop, run_closed_loop_fast

CASES = {
    "fused_exact": ({}, run_closed_loop_fast),
    "fused_friction_delay": (
        {"friction.coulomb": 0.005, "friction.viscous": 0.002, "delay": 0.5},
        run_closed_loop_fast,
    ),
    "object_loop": ({}, run_closed_loop),
}
out = {}
for name, (over, loop) in CASES.items():
    best, tip = float("inf"), None
    for _ in range(3):
        s = Setup.from_files(plant_overrides=over)
        t0 = time.perf_counter()
        tr = loop(s.controller, s.plant, s.reference, 10.0)
        best = min(best, time.perf_counter() - t0)
        tip = tr.tip_true
    out[name] = {"s": best, "tip_last": float(tip[-1]), "tip_sum": float(np.sum(tip))}
print(json.dumps(out))
"""


def _round(tree: Path) -> dict:
    r = subprocess.run(
        [sys.executable, "-c", ROUND, str(tree)],
        capture_output=True,
        text=True,
        check=True,
        cwd=tree,
    )
    return json.loads(r.stdout.strip().splitlines()[-1])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("rev", help="the git revision to compare with (e.g. HEAD~3)")
    ap.add_argument("--rounds", type=int, default=5)
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        other = Path(tmp) / "other"
        r = subprocess.run(
            ["git", "worktree", "add", "--detach", str(other), a.rev],
            cwd=ROOT,
            capture_output=True,
            text=True,
        )
        if r.returncode:
            print(
                f"bench_revisions: cannot check out {a.rev}: {r.stderr.strip()}", file=sys.stderr
            )
            return 2
        try:
            runs: dict[str, list[dict]] = {"this": [], "other": []}
            for i in range(a.rounds):
                for key, tree in (("this", ROOT), ("other", other)):
                    runs[key].append(_round(tree))
                print(f"round {i + 1}/{a.rounds} done", file=sys.stderr, flush=True)
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(other)], cwd=ROOT)
    res = {"rev": a.rev, "rounds": a.rounds, "loops": {}}
    for name in runs["this"][0]:
        t_this = statistics.median(r[name]["s"] for r in runs["this"])
        t_other = statistics.median(r[name]["s"] for r in runs["other"])
        diff = abs(runs["this"][0][name]["tip_last"] - runs["other"][0][name]["tip_last"])
        res["loops"][name] = {
            "this_s": t_this,
            "other_s": t_other,
            "speed_ratio": t_other / t_this,
            "tip_last_diff_rad": diff,
        }
        print(
            f"{name}: this {t_this * 1e3:.1f} ms, {a.rev} {t_other * 1e3:.1f} ms "
            f"(this tree {t_other / t_this:.3f}x as fast); final tip differs by {diff:.1e} rad"
        )
    out = ROOT / "bench" / "results" / "revisions.json"
    out.write_text(json.dumps(res, indent=2) + "\n")
    bad = [n for n, v in res["loops"].items() if v["tip_last_diff_rad"] > 1e-9]
    if bad:
        print(f"bench_revisions: the trees disagree on {', '.join(bad)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())

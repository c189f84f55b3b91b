#!/usr/bin/env python3
"""Tune every baseline for the same objective and budget as FO-SMC; write config/baselines.yaml.

    python scripts/tune_baselines.py [--budget 170] [--seed 0] [--laws pd pd_zv pd_zvd lqg plan_pd]

Objective (flexlink_control.tools.compare.objective): the worst time to stay within 1 mrad of pi/4
on
the regulation of the shipped plant (5-mode truth) at 0.9, 1.0 and 1.1 x its frequencies, the
torque saturated at u_max; Nelder-Mead on the log-parameters from flexlink_control.tools.compare.
TUNED_PARAMS, restarted from seeded perturbations, within --budget seconds per law (flexlink
tune's 170 s). Runs the laws in parallel on all cores.
"""

from __future__ import annotations

import argparse
import re
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from flexlink_control.core.params import dump_params_file, load_params_file  # noqa: E402
from flexlink_control.sim.loader import controller_params, plant_params  # noqa: E402
from flexlink_control.tools.compare import DEFAULT_BASELINES, tune_baseline  # noqa: E402


def _one(args):
    law, budget, seed, cfile, pfile = args
    return tune_baseline(
        law, controller_params(cfile), plant_params(pfile), budget=budget, seed=seed
    )


DEFAULT_LAWS = ["pd", "pd_zv", "pd_zvd", "lqg", "plan_pd"]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--budget", type=float, default=170.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--laws",
        nargs="+",
        default=DEFAULT_LAWS,
        help="the laws to tune (the others in --out keep their parameters)",
    )
    ap.add_argument("--controller", help="fo_smc parameters file (default: the shipped one)")
    ap.add_argument("--plant", help="plant_sim parameters file (default: the shipped one)")
    ap.add_argument("--out", default=str(ROOT / "config" / "baselines.yaml"))
    a = ap.parse_args()
    t0 = time.perf_counter()
    with ProcessPoolExecutor() as ex:
        jobs = [(law, a.budget, a.seed, a.controller, a.plant) for law in a.laws]
        results = list(ex.map(_one, jobs))
    flat: dict = {"law": "pd"}
    command = (
        "#   python scripts/tune_baselines.py --budget "
        f"{a.budget:g} --seed {a.seed}"
        + (f" --laws {' '.join(a.laws)}" if a.laws != DEFAULT_LAWS else "")
        + (f" --controller {a.controller}" if a.controller else "")
        + (f" --plant {a.plant}" if a.plant else "")
        + (f" --out {a.out}" if a.controller or a.plant else "")
        + f"   ({time.perf_counter() - t0:.0f} s here)"
    )
    # the laws not tuned now keep their parameters, their lines and the commands that made them
    kept_commands, kept_laws = [], []
    out = Path(a.out)
    if out.is_file():
        old = load_params_file(out, "baseline")
        for line in out.read_text().splitlines():
            m = re.match(r"#   (\w+): cost", line)
            if line.startswith("#   python scripts/tune_baselines.py"):
                kept_commands.append(line)
            elif m and m.group(1) not in a.laws:
                kept_laws.append(line)
        for k, v in old.items():
            if "." in k and k.split(".", 1)[0] not in a.laws:
                flat[k] = v
    lines = [
        "# The baselines' parameters, each tuned for FO-SMC's objective and budget",
        "# (docs/comparison.md):",
        *(kept_commands if kept_laws else []),
        command,
        "# objective: the worst time [s] to stay within 1 mrad of pi/4 on the regulation of the",
        "# 5-mode truth at 0.9, 1.0, 1.1 x its frequencies, torque saturated at u_max",
        "# (compare.objective).",
        *kept_laws,
    ]
    for r in results:
        law = r["law"]
        full = dict(DEFAULT_BASELINES[law])
        full.update(r["params"])
        for k, v in full.items():
            flat[f"{law}.{k}"] = v
        lines.append(
            f"#   {law}: cost {r['cost']:.4f} s (start {r['start_cost']:.4f} s) after "
            f"{r['evaluations']} evaluations, {r['restarts']} Nelder-Mead restarts, "
            f"seed {r['seed']}"
        )
        print(
            f"{law}: cost {r['cost']:.4f} s (start {r['start_cost']:.4f}) {r['params']}",
            flush=True,
        )
    Path(a.out).write_text("\n".join(lines) + "\n" + dump_params_file(flat, "baseline"))
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

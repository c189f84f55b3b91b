"""``flexlink robustness``: the Monte Carlo of a design over drawn plants."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from flexlink_control.cli.common import add_config_argument
from flexlink_control.core import jsonio
from flexlink_control.core.errors import FlexlinkError

__all__ = ["add_subcommand", "cmd_robustness"]


def cmd_robustness(a: argparse.Namespace) -> int:
    """Run the Monte Carlo over drawn plants; write robustness.json, .md and .png.

    Parameters
    ----------
    a : argparse.Namespace
        The parsed arguments.
    """
    from flexlink_control.io.plotting import robustness_figure
    from flexlink_control.sim.loader import controller_params, plant_params
    from flexlink_control.sim.montecarlo import RANGES, REAL_ARM_RANGES, PassRule, run_robustness

    if a.samples < 1:
        raise FlexlinkError(f"--samples must be >= 1; got {a.samples}")
    if a.workers is not None and a.workers < 1:
        raise FlexlinkError(f"--workers must be >= 1; got {a.workers}")
    if a.settle_by is not None and not a.settle_by > 0.0:
        raise FlexlinkError(f"--settle-by must be positive; got {a.settle_by}")
    from flexlink_control.core.parameters.schema import PLANT_PARAMS
    from flexlink_control.core.params import merge_defaults

    c = controller_params(a.config)
    p = merge_defaults(PLANT_PARAMS, plant_params(a.plant))  # a fragment: defaults filled in
    ranges = RANGES
    if a.real_arms:  # the real-arms study: friction, stiction, starts; settled by 8 s
        ranges = REAL_ARM_RANGES
        settle = 8.0 if a.settle_by is None else a.settle_by
        rule = PassRule(
            settle_by=settle, duration=settle + 1.5, target=float(c["reference.target"])
        )
    else:
        rule = PassRule.for_params(c, p, settle_by=a.settle_by)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    step = max(1, a.samples // 20)
    shown = [0]

    def progress(done, total):  # a cluster reports whole chunks: a line per step crossed
        if not a.quiet and (done // step > shown[0] or done == total):
            shown[0] = done // step
            print(f"  {done} / {total} samples", file=sys.stderr, flush=True)

    rep = run_robustness(
        c,
        p,
        a.samples,
        seed=a.seed,
        rule=rule,
        workers=a.workers,
        progress=progress,
        cluster=a.cluster,
        ranges=ranges,
    )
    jsonio.write(out / "robustness.json", rep)
    lines = [
        f"{rep['samples']} samples (seed {rep['seed']}, {rep['ran_on']}, "
        f"{rep['wall_time_s']:.1f} s); pass rule: {rep['pass_rule']}",
        "",
        f"pass fraction: {rep['pass_fraction'] * 100:.1f} %; settling time p50 / p90 / p99: "
        + " / ".join(
            "never" if v is None else f"{v:.3f} s"
            for v in rep["settling_time_percentiles_s"].values()
        ),
        "",
        "| worst sample | within 1 mrad from [s] | peak late tip error [mrad] | omega scale "
        "(mode 1) | zeta | J (table) or J0 (physics) [kg m^2] | noise [rad] | delay [samples] "
        "| disturbance [N m] "
        "| Coulomb [N m] |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    om0 = p["model.omega"][0]
    for r in rep["worst"]:
        q = r["plant"]
        if "model.EI" in q:  # a physics arm: omega ~ sqrt(EI), J0 for the hub
            om, J = math.sqrt(q["model.EI"] / p["model.EI"]), q["model.J0"]
        else:
            om, J = q["model.omega"][0] / om0, q["model.J"]
        lines.append(
            f"| {r['index']} | {r['settling_time']:.3f} | {r['late_peak_tip_error'] * 1e3:.3f} "
            f"| {om:.3f} | {q['model.zeta']:.3f} | {J:.4f} "
            f"| {q['noise_std'][0]:.2e} | {q['delay']:.2f} | {q['disturbance']:+.4f} "
            f"| {q['friction.coulomb']:.4f} |"
        )
    (out / "robustness.md").write_text("\n".join(lines) + "\n")
    wrote = ["robustness.json", "robustness.md"]
    if not a.no_figures:
        robustness_figure(rep, out / "robustness.png")
        wrote.append("robustness.png")
    summary = {
        k: rep[k]
        for k in (
            "samples",
            "pass_fraction",
            "settling_time_percentiles_s",
            "wall_time_s",
            "workers",
        )
    }
    if a.json:
        print(jsonio.dumps(summary, indent=None))
        return 0
    pct = rep["settling_time_percentiles_s"]
    worst = rep["worst"][0] if rep["worst"] else None
    print(
        f"{rep['samples']} samples (seed {rep['seed']}, {rep['wall_time_s']:.1f} s): "
        f"{rep['pass_fraction'] * 100:.1f} % pass ({rep['pass_rule']}); settling "
        + ", ".join(f"p{k} {'never' if v is None else f'{v:.3f} s'}" for k, v in pct.items())
    )
    if worst is not None and not worst.get("passed", False):
        st = worst["settling_time"]
        print(
            f"worst: sample {worst['index']}, peak late tip error "
            f"{worst['late_peak_tip_error'] * 1e3:.3g} mrad, within 1 mrad "
            + ("never" if st is None or not math.isfinite(st) else f"from {st:.3f} s")
            + " (its plant in robustness.json; the ten worst in robustness.md)"
        )
    print(f"wrote {', '.join(str(out / w) for w in wrote)}")
    return 0


def add_subcommand(sub) -> None:
    """Register the subcommand on the ``flexlink`` parser's subparsers.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The subparsers of ``flexlink``.
    """
    p = sub.add_parser(
        "robustness",
        help="Monte Carlo: the design's regulation on plants drawn around the nominal one "
        "(frequencies, damping, inertia, noise, delay, disturbance, friction), on all cores",
    )
    add_config_argument(p)
    p.add_argument("--plant", help="plant_sim parameters file of the nominal plant")
    p.add_argument("--samples", type=int, default=1000)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--workers", type=int, default=None, help="processes (default: all cores)")
    p.add_argument(
        "--cluster",
        metavar="ADDRESS",
        help="run on a Dask cluster: tcp://HOST:PORT (its scheduler) or local:N (a LocalCluster "
        "of N workers here); default: the local process pool (docs/cluster.md)",
    )
    p.add_argument(
        "--settle-by",
        type=float,
        default=None,
        help="pass: within 1 mrad from this time [s] (default: the later of 2.5 s and the arm's "
        "2 T_rigid + 2 T_1; the run lasts 1.5 s longer, at least 4 s)",
    )
    p.add_argument("--out", required=True, help="directory for robustness.json, .md, .png")
    p.add_argument(
        "--real-arms",
        action="store_true",
        help="draw real arms' hub friction (Coulomb 0..0.03 N m, stiction) and starts at rest "
        "0.005..0.6 rad from the target on either side; pass: within 1 mrad by 8 s",
    )
    p.add_argument(
        "--json", action="store_true", help="print the summary as JSON instead of a sentence"
    )
    p.add_argument("--no-figures", action="store_true")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_robustness)

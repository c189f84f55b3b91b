"""``flexlink compare``: FO-SMC against the baselines on the scenarios, tuned alike."""

from __future__ import annotations

from flexlink_control.io.comparison import figures, table
from flexlink_control.sim.loader import Setup
from flexlink_control.tools.compare import (
    DURATIONS,
    LAWS,
    SCENARIOS,
    compare,
    load_baselines,
)

__all__ = ["add_subcommand"]


def cmd_compare(a) -> int:
    import sys
    from pathlib import Path

    from flexlink_control.core import jsonio
    from flexlink_control.core.errors import FlexlinkError
    from flexlink_control.core.resources import config_path
    from flexlink_control.sim.loader import controller_params, plant_params

    laws = a.controllers or list(LAWS)
    bad = [x for x in laws if x not in LAWS]
    if bad:
        raise FlexlinkError(
            f"unknown controller(s) {', '.join(bad)}; choose from {', '.join(LAWS)}"
        )
    scen = a.scenarios or list(SCENARIOS)
    bad = [x for x in scen if x not in SCENARIOS]
    if bad:
        raise FlexlinkError(
            f"unknown scenario(s) {', '.join(bad)}; choose from {', '.join(SCENARIOS)}"
        )
    base_file = a.baselines or config_path("baselines.yaml")
    baselines = load_baselines(base_file)
    c, p = controller_params(a.controller), plant_params(a.plant)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    step = max(1, len(laws) * len(scen) // 10)

    def progress(done, total):
        if not a.quiet and (done % step == 0 or done == total):
            print(f"  {done} / {total} runs", file=sys.stderr, flush=True)

    pc = controller_params(a.planned_controller) if a.planned_controller else None
    doc, traces = compare(
        c,
        p,
        laws,
        scen,
        baselines,
        workers=a.workers,
        progress=progress,
        cluster=a.cluster,
        planned_controller=pc,
    )
    doc["baselines_file"] = str(base_file)
    doc["baselines"] = {k: v for k, v in baselines.items() if k in laws}
    doc["controller_file"] = str(a.controller or config_path("fo_smc.yaml"))
    doc["planned_controller_file"] = str(
        a.planned_controller or a.controller or config_path("fo_smc.yaml")
    )
    doc["plant_file"] = str(a.plant or config_path("plant_sim.yaml"))
    doc["durations_s"] = dict(DURATIONS)
    jsonio.write(out / "comparison.json", doc)
    fb = doc["flexible_time_optimal_bound"]["seconds"]
    md = [
        f"Time-optimal bound (rigid, bang-bang, 2 sqrt(move J / u_max)): "
        f"{doc['time_optimal_bound']:.3f} s; the flexible link's minimum-time move (flexlink "
        f"plan, full torque): {fb:.3f} s. "
        + (
            f"Planned laws use the plan of flexlink plan with margin {doc['plan_margin']:g} and "
            "run the regulation scenarios only. "
            if doc["plan_margin"] is not None
            else ""
        )
        + f"{len(laws)} laws x {len(scen)} scenarios in "
        f"{doc['wall_time_s']:.1f} s on {doc['workers']} workers.",
        "",
        table(doc),
        "",
    ]
    (out / "comparison.md").write_text("\n".join(md))
    if not a.no_figures:
        figures(traces, out, Setup.from_params(c, p).config.control.u_max)
    print(f"wrote {out / 'comparison.json'}, {out / 'comparison.md'}", file=sys.stderr)
    return 0


def add_subcommand(sub) -> None:
    """Register the subcommand on the ``flexlink`` parser's subparsers.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The subparsers of ``flexlink``.
    """
    p = sub.add_parser(
        "compare", help="FO-SMC and the baselines (PD, ZV/ZVD, LQG, full-state SMC) on scenarios"
    )
    p.add_argument("--controllers", nargs="+", help=f"laws (default all: {', '.join(LAWS)})")
    p.add_argument("--scenarios", nargs="+", help=f"default all: {', '.join(SCENARIOS)}")
    p.add_argument("--controller", help="fo_smc parameters file (the arm's model and design)")
    p.add_argument("--plant", help="plant_sim parameters file (the truth)")
    p.add_argument(
        "--planned-controller",
        help="fo_smc parameters file of the fo_smc_planned and fo_smc_replanned rows: a design "
        "for the same arm tuned for the planned reference (config/fo_smc_planned.yaml; default: "
        "--controller)",
    )
    p.add_argument("--baselines", help="baselines parameters file (default config/baselines.yaml)")
    p.add_argument("--workers", type=int, default=None)
    p.add_argument(
        "--cluster",
        metavar="ADDRESS",
        help="run on a Dask cluster: tcp://HOST:PORT or local:N (default: the local pool)",
    )
    p.add_argument("--out", required=True)
    p.add_argument("--no-figures", action="store_true")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_compare)

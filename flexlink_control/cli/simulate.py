"""``flexlink simulate``: the offline closed loop, with its trajectory, metrics and figures."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from flexlink_control.core import jsonio
from flexlink_control.core.errors import FlexlinkError

__all__ = ["add_subcommand", "cmd_simulate"]


def cmd_simulate(a: argparse.Namespace) -> int:
    """Run the offline closed loop; write trajectory.csv, metrics.json and the figures.

    Parameters
    ----------
    a : argparse.Namespace
        The parsed arguments.
    """
    from flexlink_control.io.plotting import paper_figures
    from flexlink_control.sim.loader import Setup
    from flexlink_control.sim.simulate import metrics

    over = {}
    if a.scenario == "planned":
        plan = a.plan
        if not plan:  # the minimum-time move of this arm, as `flexlink plan` makes it by default
            from flexlink_control.sim.loader import controller_params, plant_params
            from flexlink_control.tools.compare import plan_of

            out_dir = Path(a.out)
            out_dir.mkdir(parents=True, exist_ok=True)
            made = plan_of(controller_params(a.controller), plant_params(a.plant))
            plan = str(out_dir / "plan.json")
            made.save(plan)
            if not a.quiet:
                print(
                    f"  planned the move {made.start:.6g} -> {made.target:.6g} rad: "
                    f"{made.horizon:.3f} s ({plan})",
                    file=sys.stderr,
                )
        over["reference.plan_file"] = plan
    setup = Setup.from_files(a.controller, a.plant, scenario=a.scenario, controller_overrides=over)
    design = setup.design
    duration = (
        a.duration if a.duration is not None else (4.0 if a.scenario == "regulation" else 6.0)
    )
    if not duration > 0:
        raise FlexlinkError(f"--duration must be positive; got {duration}")
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)

    def progress(t):
        if not a.quiet and t > 0:  # called once per simulated second
            print(f"  simulated {t:.0f} / {duration:g} s", file=sys.stderr, flush=True)

    tr = setup.run(duration, progress=progress)
    tr.write_csv(out / "trajectory.csv")
    m = metrics(tr, command_unit=setup.config.model.actuator.unit)
    m.update(
        scenario=a.scenario,
        spectral_radius_truth=design.rho_truth,
        observer_order=design.observer.order,
    )
    jsonio.write(out / "metrics.json", m)
    if not a.no_figures:
        paper_figures(
            tr.as_columns(),
            out,
            title=f"{a.scenario} (offline)",
            u_max=setup.config.control.u_max,
        )
    print(jsonio.dumps(m, indent=None))
    return 0


def add_subcommand(sub) -> None:
    """Register the subcommand on the ``flexlink`` parser's subparsers.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The subparsers of ``flexlink``.
    """
    p = sub.add_parser(
        "simulate", help="offline closed loop; writes trajectory.csv, metrics.json and figures"
    )
    p.add_argument(
        "--scenario",
        choices=("regulation", "tracking", "step", "ramp", "planned"),
        default="regulation",
    )
    p.add_argument(
        "--plan",
        help="with --scenario planned: the plan file of 'flexlink plan' (default: plan the arm's "
        "move now, margin 0.2, into OUT/plan.json)",
    )
    p.add_argument("--duration", type=float)
    p.add_argument("--controller", help="fo_smc parameters file")
    p.add_argument("--plant", help="plant_sim parameters file")
    p.add_argument("--out", required=True)
    p.add_argument("--no-figures", action="store_true")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_simulate)

"""``flexlink report``: the paper's figures and metrics from a bag."""

from __future__ import annotations

import argparse

from flexlink_control.core import jsonio
from flexlink_control.io.bagreport import report

__all__ = ["add_subcommand"]


def cmd_report(a: argparse.Namespace) -> int:
    m = report(
        a.bag,
        a.out,
        overlay=a.overlay,
        controller=a.controller,
        plant=a.plant,
        scenario=a.scenario,
        html=a.html,
        animation=a.embed,
        overlay_delay=a.overlay_delay,
        plan=a.plan,
    )
    print(jsonio.dumps(m, indent=None))
    return 0


def add_subcommand(sub) -> None:
    """Add ``flexlink report`` to the subparsers ``sub``.

    Parameters
    ----------
    sub : argparse subparsers
        The flexlink command's subparsers.
    """
    p = sub.add_parser("report", help="the paper's figures and metrics.json from a bag")
    p.add_argument("bag")
    p.add_argument("--out", required=True)
    p.add_argument(
        "--overlay",
        action="store_true",
        help="overlay the offline simulation of the same scenario and state the largest "
        "difference",
    )
    p.add_argument("--controller", help="fo_smc parameters file for the overlay")
    p.add_argument("--plant", help="plant_sim parameters file for the overlay")
    p.add_argument(
        "--overlay-delay",
        type=float,
        metavar="PERIODS",
        help="command delay of the offline run (default: the plant file's delay); 1 for a "
        "realtime plant_sim with command_timing next_tick, the default",
    )
    p.add_argument("--scenario", choices=("regulation", "tracking", "step", "ramp", "planned"))
    p.add_argument("--plan", help="with --scenario planned: the plan file the run used")
    p.add_argument("--html", action="store_true", help="also write one self-contained report.html")
    p.add_argument("--embed", help="an animation (GIF) to embed in report.html")
    p.set_defaults(func=cmd_report)

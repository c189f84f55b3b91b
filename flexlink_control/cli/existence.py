"""``flexlink existence``: the smallest feasible observer order for a design's F."""

from __future__ import annotations

import argparse

from flexlink_control.cli.common import add_config_argument, print_json

__all__ = ["add_subcommand", "cmd_existence"]


def cmd_existence(a: argparse.Namespace) -> int:
    """The smallest observer order a functional observer of the design's F needs.

    Parameters
    ----------
    a : argparse.Namespace
        The parsed arguments.
    """
    from flexlink_control.core.assembly import build_design
    from flexlink_control.core.design import smallest_feasible_order
    from flexlink_control.sim.loader import controller_params

    params = controller_params(a.config)
    d = build_design(params, check_truth=False)
    om = d.observer_model  # with the disturbance state when the observer estimates one
    rep = smallest_feasible_order(om.discretize(d.dt)[0], om.C, d.Fo, tries=a.tries)
    print_json(rep)
    return 0


def add_subcommand(sub) -> None:
    """Register the subcommand on the ``flexlink`` parser's subparsers.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The subparsers of ``flexlink``.
    """
    p = sub.add_parser("existence", help="smallest feasible observer order for a design's F")
    add_config_argument(p)
    p.add_argument("--tries", type=int, default=200)
    p.set_defaults(func=cmd_existence)

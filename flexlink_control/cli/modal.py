"""``flexlink modal``: natural frequencies and mode shapes from physical parameters."""

from __future__ import annotations

import argparse

from flexlink_control.cli.common import print_json

__all__ = ["add_subcommand", "cmd_modal"]


def cmd_modal(a: argparse.Namespace) -> int:
    """The modes of a link from its physics: a table, or JSON with --json.

    Parameters
    ----------
    a : argparse.Namespace
        The parsed arguments.
    """
    from flexlink_control.core.model import PhysicalParams, compute_modes

    p = PhysicalParams(
        rho=a.rho, length=a.length, EI=a.EI, J0=a.J0, m_p=a.mp, J_p=a.Jp, zeta=a.zeta
    )
    md = compute_modes(p, a.modes)
    out = {
        "beta": md.beta.tolist(),
        "beta_l": (md.beta * p.length).tolist(),
        "omega": md.omega.tolist(),
        "phi_prime_0": md.phi_prime_0.tolist(),
        "phi_tip": md.phi_tip.tolist(),
        "J": p.total_inertia,
    }
    if a.json:
        print_json(out)
    else:
        print(f"J = {p.total_inertia:.6g} kg m^2")
        slope = "phi_i'(0)"  # the mode shape's slope at the hub
        print(f"{'mode':>4} {'beta l':>10} {'omega [rad/s]':>14} {slope:>12} {'phi_i(l)':>12}")
        for i in range(md.nmodes):
            print(
                f"{i + 1:>4} {md.beta[i] * p.length:>10.5f} {md.omega[i]:>14.4f} "
                f"{md.phi_prime_0[i]:>12.5f} {md.phi_tip[i]:>12.5f}"
            )
    return 0


def add_subcommand(sub) -> None:
    """Register the subcommand on the ``flexlink`` parser's subparsers.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The subparsers of ``flexlink``.
    """
    p = sub.add_parser(
        "modal", help="natural frequencies and mode shapes from physical parameters"
    )
    p.add_argument("--rho", type=float, required=True, help="linear mass density [kg/m]")
    p.add_argument("--length", type=float, required=True, help="link length [m]")
    p.add_argument("--EI", type=float, required=True, help="flexural rigidity [N m^2]")
    p.add_argument("--J0", type=float, default=0.0, help="hub inertia [kg m^2]")
    p.add_argument(
        "--m_p", "--mp", dest="mp", type=float, default=0.0, help="payload mass [kg] (model.m_p)"
    )
    p.add_argument(
        "--J_p",
        "--Jp",
        dest="Jp",
        type=float,
        default=0.0,
        help="payload inertia [kg m^2] (model.J_p)",
    )
    p.add_argument("--zeta", type=float, default=0.0, help="modal damping ratio")
    p.add_argument("--modes", type=int, default=5, help="number of modes")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_modal)

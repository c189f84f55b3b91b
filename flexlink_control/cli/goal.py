"""``flexlink goal``: send goals to a running fo_smc, one after the other, and say how each move
settled, judged from the measured tip (nodes/goal_client.py).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from flexlink_control.core.errors import ConfigError

__all__ = ["add_subcommand", "cmd_goal"]


def cmd_goal(a: argparse.Namespace) -> int:
    """Send the goals; exit 0 when every move settled, 1 when one did not (or fo_smc stopped),
    2 on bad input.

    Parameters
    ----------
    a : argparse.Namespace
        The parsed arguments (angles, node, tip_joint, tolerance, hold, timeout, json).
    """
    from flexlink_control.nodes.goal_client import send_goals

    for g in a.angles:
        if not math.isfinite(g):
            raise ConfigError(f"a goal must be a finite angle [rad]; got {g!r}")
    if not a.tolerance > 0:
        raise ConfigError(f"--tolerance must be positive [rad]; got {a.tolerance:g}")
    if not (a.hold >= 0 and a.timeout > 0):
        raise ConfigError("--hold must be >= 0 and --timeout positive [s]")
    try:
        res = send_goals(
            a.angles,
            node=a.node,
            tip_joint=a.tip_joint,
            tolerance=a.tolerance,
            hold=a.hold,
            timeout=a.timeout,
            say=lambda s: print(s, flush=True),
        )
    except RuntimeError as exc:
        print(f"flexlink goal: {exc}", file=sys.stderr)
        return 1
    if a.json:
        Path(a.json).write_text(json.dumps([r.as_dict() for r in res], indent=2) + "\n")
    return 0 if len(res) == len(a.angles) and not any(r.error for r in res) else 1


def add_subcommand(sub) -> None:
    """Add ``flexlink goal`` to the subparsers ``sub``.

    Parameters
    ----------
    sub : argparse subparsers
        The flexlink command's subparsers.
    """
    p = sub.add_parser(
        "goal",
        help="send goals to a running fo_smc (planned mode), wait for each move, print how it "
        "settled (from the measured tip)",
    )
    p.add_argument("angles", nargs="+", type=float, help="target tip angles [rad], in turn")
    p.add_argument("--node", default="fo_smc", help="fo_smc's node name (default fo_smc)")
    p.add_argument(
        "--tip-joint", default="tip", help="the tip's joint in /joint_states (default tip)"
    )
    p.add_argument(
        "--tolerance",
        type=float,
        default=1e-3,
        help="settled within this of the goal [rad] (default 1 mrad; at least the encoder step)",
    )
    p.add_argument(
        "--hold", type=float, default=0.5, help="... for this long after the plan ends [s]"
    )
    p.add_argument("--timeout", type=float, default=30.0, help="at most this per move [s]")
    p.add_argument("--json", help="write each move's times to this file")
    p.set_defaults(func=cmd_goal)

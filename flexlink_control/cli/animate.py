"""``flexlink animate``: the link's motion from a bag, as a GIF or MP4."""

from __future__ import annotations

import argparse

from flexlink_control.io.animation import animate

__all__ = ["add_subcommand"]


def cmd_animate(a: argparse.Namespace) -> int:
    from flexlink_control.core import jsonio

    info = animate(
        a.bag, a.out, fps=a.fps, speed=a.speed, length=a.length, exaggerate=a.exaggerate
    )
    print(jsonio.dumps(info, indent=None))
    return 0


def add_subcommand(sub) -> None:
    """Add ``flexlink animate`` to the subparsers ``sub``.

    Parameters
    ----------
    sub : argparse subparsers
        The flexlink command's subparsers.
    """
    p = sub.add_parser("animate", help="the link's motion from a bag, as a GIF (or MP4)")
    p.add_argument("bag")
    p.add_argument("--out", required=True, help="FILE.gif (Pillow) or FILE.mp4 (needs ffmpeg)")
    p.add_argument("--fps", type=float, default=30.0)
    p.add_argument("--speed", type=float, default=1.0, help="seconds of the run per second shown")
    p.add_argument("--length", type=float, default=1.0, help="link length [m] (drawing scale)")
    p.add_argument(
        "--exaggerate", type=float, default=1.0, help="scale the drawn deflection by this"
    )
    p.set_defaults(func=cmd_animate)

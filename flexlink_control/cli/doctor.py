"""``flexlink doctor``: the machine check of the real-time loop (tools/doctor.py)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from flexlink_control.core.errors import ConfigError

__all__ = ["add_subcommand", "cmd_doctor"]


def cmd_doctor(a: argparse.Namespace) -> int:
    """Run the machine check; exit 0 when the configured rate holds, 1 when only a lower one
    does or none, 2 on bad input.

    Parameters
    ----------
    a : argparse.Namespace
        The parsed arguments (cfg, plant, rate, seconds, repeats, recorder, json).
    """
    from flexlink_control.core.params import load_params_file
    from flexlink_control.core.resources import config_path
    from flexlink_control.tools.doctor import diagnose

    ctrl = Path(a.cfg) if a.cfg else config_path("fo_smc.yaml")
    plant = Path(a.plant) if a.plant else config_path("plant_sim.yaml")
    for f in (ctrl, plant):
        if not f.is_file():
            raise ConfigError(f"no such parameters file: {f}")
    if a.seconds < 1.0 or a.seconds > 60.0:
        raise ConfigError(f"--seconds must be in [1, 60]; got {a.seconds:g}")
    rate = a.rate
    if rate is None:
        rate = float(load_params_file(ctrl, "fo_smc").get("rate_hz", 1000.0))
    if not rate > 0:
        raise ConfigError(f"--rate must be positive; got {rate:g}")
    if not 1 <= a.repeats <= 20:
        raise ConfigError(f"--repeats must be in [1, 20]; got {a.repeats}")
    out = diagnose(ctrl, plant, rate, a.seconds, repeats=a.repeats, recorder=a.recorder)
    if a.json:
        Path(a.json).write_text(json.dumps(out, indent=2) + "\n")
    return 0 if out["holds_at_hz"] == rate else 1


def add_subcommand(sub) -> None:
    """Add ``flexlink doctor`` to the subparsers ``sub``.

    Parameters
    ----------
    sub : argparse subparsers
        The flexlink command's subparsers.
    """
    p = sub.add_parser(
        "doctor",
        help="will the real-time loop hold here? runs plant_sim and fo_smc for a few seconds",
    )
    p.add_argument("cfg", nargs="?", help="fo_smc's parameters file (default: the shipped one)")
    p.add_argument("--plant", help="plant_sim's parameters file (default: the shipped one)")
    p.add_argument("--rate", type=float, help="the rate to check [Hz] (default: the file's)")
    p.add_argument("--seconds", type=float, default=3.0, help="length of each trial [s]")
    p.add_argument(
        "--repeats", type=int, default=3, help="trials per rate, judged together (default 3)"
    )
    p.add_argument(
        "--recorder",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="flexlink record beside the nodes, as the demo runs (default: on)",
    )
    p.add_argument("--json", help="write what was measured to this file")
    p.set_defaults(func=cmd_doctor)

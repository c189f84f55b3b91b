"""The ``flexlink`` command line tool: this module dispatches, each subcommand lives in its own
module and registers itself (``add_subcommand``).

Subcommands, one module each in cli/: ``modal``, ``design``, ``existence``, ``tune``, ``plan``,
``simulate``, ``robustness``, ``compare``, ``doctor`` (will the real-time loop hold on this
machine?), ``record``, ``report``, ``animate``, ``identify``, ``goal`` (send goals to a running
fo_smc); their work lives in core/, sim/, tools/ and io/. Errors in the input
are reported in one line on stderr with exit status 2; a design that is invalid or infeasible
exits with status 3.
"""

from __future__ import annotations

import argparse
import sys

from flexlink_control.cli.common import EXIT_DESIGN, EXIT_INPUT
from flexlink_control.core.errors import DesignError, FlexlinkError

__all__ = ["main", "build_parser"]


def build_parser() -> argparse.ArgumentParser:
    """The ``flexlink`` parser with every subcommand registered."""
    from flexlink_control.cli import (
        animate,
        compare,
        design,
        doctor,
        existence,
        goal,
        identify,
        modal,
        plan,
        record,
        report,
        robustness,
        simulate,
        tune,
    )

    ap = argparse.ArgumentParser(
        prog="flexlink",
        description="Functional-observer based sliding mode control of a single-link flexible "
        "manipulator.",
    )
    sub = ap.add_subparsers(dest="cmd", required=True)
    for m in (modal, design, existence, robustness, tune, plan, simulate, compare, doctor):
        m.add_subcommand(sub)
    for m in (record, report, animate, identify, goal):
        m.add_subcommand(sub)
    return ap


def main(argv: list[str] | None = None) -> int:
    """Run the flexlink command line with ``argv`` (default: sys.argv); returns the exit code.

    Parameters
    ----------
    argv : list of str, optional
        The arguments after the program's name; None for sys.argv's.
    """
    ap = build_parser()
    a = ap.parse_args(argv)
    try:
        return int(a.func(a) or 0)
    except DesignError as exc:
        print(f"flexlink {a.cmd}: design refused: {exc}", file=sys.stderr)
        return EXIT_DESIGN
    except FlexlinkError as exc:
        print(f"flexlink {a.cmd}: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

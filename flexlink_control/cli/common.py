"""What the ``flexlink`` subcommands share: the exit codes and the progress line."""

from __future__ import annotations

import sys

from flexlink_control.core import jsonio

__all__ = ["EXIT_INPUT", "EXIT_DESIGN", "say", "print_json", "add_config_argument"]

#: bad input: one line on stderr
EXIT_INPUT = 2
#: a design that is invalid or infeasible
EXIT_DESIGN = 3


def say(msg: str) -> None:
    """A line of progress or a result on stderr (stdout carries the JSON or the file).

    Parameters
    ----------
    msg : str
        The line.
    """
    print(msg, file=sys.stderr, flush=True)


def print_json(obj) -> None:
    """Print ``obj`` as JSON (numpy values and non-finite floats made safe) on stdout.

    Parameters
    ----------
    obj : object
        What to print.
    """
    print(jsonio.dumps(obj))


def add_config_argument(p) -> None:
    """The optional positional parameters file of fo_smc that most subcommands read.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The subcommand's parser.
    """
    p.add_argument("config", nargs="?", help="fo_smc parameters file (default: the shipped one)")

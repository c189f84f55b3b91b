"""``flexlink record``: the loop's topics into a rosbag2 directory."""

from __future__ import annotations

import argparse
import json
import sys

from flexlink_control.io.bagrecord import parse_topics, record

__all__ = ["add_subcommand"]


def cmd_record(a: argparse.Namespace) -> int:
    counts = record(
        a.out,
        parse_topics(a.topics),
        storage=a.storage,
        duration=a.duration,
        until_idle=a.until_idle,
        ready_file=a.ready_file,
        wait_publishers=a.wait_publishers,
        quiet=a.quiet,
        topic_timeout=a.topic_timeout,
        nice=a.nice,
    )
    if a.json:
        print(json.dumps(counts))
    lost = sum(counts.lost.values())
    if lost and not a.allow_loss:
        print(
            f"flexlink record: the bag has gaps ({lost} messages lost, above); --allow-loss "
            "accepts them (flexlink report then judges only what the bag has)",
            file=sys.stderr,
        )
        return 1
    return 0


def add_subcommand(sub) -> None:
    """Add ``flexlink record`` to the subparsers ``sub``.

    Parameters
    ----------
    sub : argparse subparsers
        The flexlink command's subparsers.
    """
    p = sub.add_parser(
        "record", help="record the loop's topics into a rosbag2 directory (MCAP by default)"
    )
    p.add_argument("--out", required=True, help="new bag directory")
    p.add_argument(
        "--topics",
        nargs="+",
        help="topics to record, as /name or /name:pkg/msg/Type (default: the loop's topics)",
    )
    p.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap")
    p.add_argument(
        "--duration",
        type=float,
        default=0.0,
        help="stop after this many seconds (0: run until Ctrl-C)",
    )
    p.add_argument(
        "--until-idle",
        type=float,
        default=0.0,
        help="stop when nothing arrived for this many seconds after the first message",
    )
    p.add_argument("--ready-file", help=argparse.SUPPRESS)
    p.add_argument(
        "--wait-publishers", nargs="+", help="start only when these topics have publishers"
    )
    p.add_argument(
        "--topic-timeout",
        type=float,
        default=0.0,
        metavar="SECONDS",
        help="fail (exit 2) when a listed topic has not appeared by then (default 0: wait as "
        "long as the recording runs; a topic is recorded from the moment it appears)",
    )
    p.add_argument(
        "--nice",
        type=int,
        default=0,
        metavar="N",
        help="lower the recorder's priority by N (1..19; default 0: unchanged) so that it "
        "yields the CPU to the loop it records",
    )
    p.add_argument("--json", action="store_true", help="print the counts per topic as JSON")
    p.add_argument(
        "--allow-loss",
        action="store_true",
        help="exit 0 even when messages were lost (they are still counted and said)",
    )
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_record)

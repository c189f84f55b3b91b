#!/usr/bin/env python3
"""Run the command blocks of the pages as written, in order, the way a new user would.

    python scripts/docs_check.py [PAGE ...] [--work DIR] [--tune-budget S] [--list]

Every ```bash block of README.md and docs/*.md runs, in page order, in a copy of the tracked
files (a fresh clone, but with this checkout's .venv), with the venv's executables on PATH and a
``ros2`` that runs ``ros2 run flexlink_control NODE ...`` as the venv's ``NODE ...`` (the ros2
CLI is not on PyPI; on a ROS 2 installation the pages' lines run as they stand). Within a block:

* ``plant_sim``, ``fo_smc``, ``baseline`` and ``flexlink record`` are started in the background,
  as a user starts them in their own shells, each given a moment to come up;
* every other line runs in the foreground while they run (``excite`` exits by itself);
* when the foreground lines are done (or after ``<!-- docs-check: for N s -->``'s N seconds) the
  background ones get Ctrl-C (SIGINT) in reverse order, as a user stops them;
* a foreground line that has not ended after ``--command-timeout`` seconds (or a block's
  ``<!-- docs-check: within N s -->``) is stopped and fails the check (a node that should end by
  itself and does not).

A line that exits non-zero, a background process that dies before it is stopped, or one that
does not end on Ctrl-C fails the check, naming the page, the block's line and the log's tail.
``flexlink tune`` gets a shorter ``--time-budget`` (``--tune-budget``; the pages' defaults take
3 minutes a tune). A block preceded by ``<!-- docs-check: skip: WHY -->`` is not run (a ROS 2
installation, a remote cluster, placeholders); the reason is printed.
"""

from __future__ import annotations

import argparse
import os
import re
import shlex
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PAGES = [
    "README.md",
    "docs/your-arm.md",
    "docs/cluster.md",
    "docs/comparison.md",
    "docs/ros-interface.md",
]
DAEMONS = ("plant_sim", "fo_smc", "baseline")  # nodes that run until stopped
#: the environment the pages' commands run in: this interpreter's venv (the README's .venv)
VENV = Path(sys.prefix) if sys.prefix != sys.base_prefix else ROOT / ".venv"
DIRECTIVE = re.compile(r"<!--\s*docs-check:\s*(.*?)\s*-->")
ROS2_SHIM = """#!/bin/sh
# ros2 run flexlink_control NODE ARGS... -> the venv's NODE ARGS... (docs_check.py)
if [ "$1" = run ] && [ "$2" = flexlink_control ]; then shift 2; exec "$@"; fi
echo "docs_check: only 'ros2 run flexlink_control NODE' is available here: ros2 $*" >&2
exit 127
"""


@dataclass
class Block:
    page: str
    line: int  # of the opening fence, 1-based
    commands: list[tuple[int, str]]  # (line, command with continuations joined)
    skip: str | None = None
    run_for: float | None = None
    within: float | None = None  # each foreground line ends within this [s]


@dataclass
class Failure:
    page: str
    line: int
    command: str
    why: str
    log: str = ""


@dataclass
class Report:
    ran: list[tuple[str, int, str, float]] = field(default_factory=list)
    skipped: list[tuple[str, int, str]] = field(default_factory=list)
    failures: list[Failure] = field(default_factory=list)


def blocks(page: Path, name: str) -> list[Block]:
    """The ```bash blocks of a page with the docs-check directive just above each."""
    out: list[Block] = []
    lines = page.read_text().splitlines()
    i, directive = 0, None
    while i < len(lines):
        m = DIRECTIVE.search(lines[i])
        if m:
            directive = m.group(1)
        elif lines[i].strip() == "```bash":
            start, body = i + 1, []
            i += 1
            while i < len(lines) and lines[i].strip() != "```":
                body.append((i + 1, lines[i]))
                i += 1
            b = Block(name, start, _commands(body))
            if directive:
                if directive.startswith("skip"):
                    b.skip = directive.partition(":")[2].strip() or "marked skip"
                elif m2 := re.fullmatch(r"for\s+([0-9.]+)\s*s", directive):
                    b.run_for = float(m2.group(1))
                elif m2 := re.fullmatch(r"within\s+([0-9.]+)\s*s", directive):
                    b.within = float(m2.group(1))
                else:
                    raise SystemExit(f"{name}:{start}: unknown docs-check directive {directive!r}")
            out.append(b)
            directive = None
        elif lines[i].strip():
            directive = None  # a directive applies to the block right below it
        i += 1
    return out


def _commands(body: list[tuple[int, str]]) -> list[tuple[int, str]]:
    cmds, cur, first = [], "", 0
    for n, text in body:
        stripped = _strip_comment(text).rstrip()
        if not cur:
            first = n
        if stripped.endswith("\\"):
            cur += stripped[:-1] + " "
            continue
        cur += stripped
        if cur.strip():
            cmds.append((first, cur.strip()))
        cur = ""
    if cur.strip():
        cmds.append((first, cur.strip()))
    return cmds


def _strip_comment(text: str) -> str:
    """The line without a trailing shell comment (a # outside quotes after whitespace)."""
    quote = None
    for k, ch in enumerate(text):
        if quote:
            quote = None if ch == quote else quote
        elif ch in "'\"":
            quote = ch
        elif ch == "#" and (k == 0 or text[k - 1].isspace()):
            return text[:k]
    return text


def is_daemon(cmd: str) -> bool:
    words = shlex.split(cmd)
    if words[:2] == ["ros2", "run"] and len(words) > 3:
        return words[3] in DAEMONS
    if words and words[0] in DAEMONS:
        return True
    return words[:2] == ["flexlink", "record"]


def with_tune_budget(cmd: str, budget: float) -> str:
    words = shlex.split(cmd)
    if (
        words[:2] == ["flexlink", "tune"]
        and "--time-budget" not in words
        and "--cluster" not in words
    ):
        return f"{cmd} --time-budget {budget:g}"
    return cmd


def workdir(dest: Path) -> Path:
    """A copy of the tracked files (what a clone holds) with this checkout's .venv linked in."""
    files = subprocess.run(
        ["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True
    ).stdout.split(b"\0")
    for f in files:
        if not f:
            continue
        src = ROOT / f.decode()
        if not src.is_file():
            continue
        dst = dest / f.decode()
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(src, dst)  # mtimes kept: make sees the venv's stamp as up to date
    (dest / ".venv").symlink_to(VENV)
    shim = dest / ".docs-check-bin"
    shim.mkdir()
    (shim / "ros2").write_text(ROS2_SHIM)
    (shim / "ros2").chmod(0o755)
    return dest


def environment(work: Path) -> dict:
    env = dict(os.environ)
    env["PATH"] = os.pathsep.join(
        [str(work / ".docs-check-bin"), str(VENV / "bin"), env.get("PATH", "")]
    )
    env["VIRTUAL_ENV"] = str(VENV)
    env.pop("PYTHONPATH", None)  # the pages' commands see the install, as a user's do
    env.setdefault("PYTHONUNBUFFERED", "1")
    return env


def _tail(path: Path, n: int = 12) -> str:
    try:
        return "\n".join(path.read_text(errors="replace").splitlines()[-n:])
    except OSError:
        return ""


def _stop(b: Block, n: int, cmd: str, p: subprocess.Popen, log: Path, rep: Report) -> bool:
    """Stop a background command with Ctrl-C as a user would; False (a failure recorded) if it
    had died with an error, does not end within 20 s or ends with an error."""
    if p.poll() is not None:
        if p.returncode == 0:
            return True
        why = f"exited {p.returncode} before it was stopped"
        rep.failures.append(Failure(b.page, n, cmd, why, _tail(log)))
        return False
    rc = _ctrl_c(p)
    if rc is None:
        why = "did not end within 20 s of Ctrl-C"
        rep.failures.append(Failure(b.page, n, cmd, why, _tail(log)))
        return False
    if rc not in (0, -signal.SIGINT, 130):
        rep.failures.append(Failure(b.page, n, cmd, f"exit {rc} on Ctrl-C", _tail(log)))
        return False
    return True


def _ctrl_c(p: subprocess.Popen) -> int | None:
    """Ctrl-C (SIGINT) to a command's session; its exit status, or None when it had not ended
    20 s later (then killed)."""
    os.killpg(p.pid, signal.SIGINT)
    try:
        return p.wait(timeout=20)
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGKILL)
        p.wait()
        return None


def _start(run: str, work: Path, env: dict, log: Path, foreground: bool = False):
    """A command in its own session (stopped with its children), its output in ``log``: a
    background one (a node, a recorder), or a foreground line (bash -eo pipefail)."""
    with log.open("w") as fh:
        return subprocess.Popen(
            ["bash", "-eo", "pipefail", "-c", run] if foreground else ["bash", "-c", run],
            cwd=work,
            env=env,
            stdout=fh,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )


#: How long a foreground line may run unless its block says ``within N s`` [s].
COMMAND_TIMEOUT = 900.0


def run_block(
    b: Block,
    work: Path,
    env: dict,
    logs: Path,
    budget: float,
    rep: Report,
    timeout: float = COMMAND_TIMEOUT,
) -> bool:
    started: list[tuple[int, str, subprocess.Popen, Path]] = []

    def stop_all() -> bool:
        results = [_stop(b, n, cmd, p, log, rep) for n, cmd, p, log in reversed(started)]
        return all(results)

    for n, cmd in b.commands:
        if shlex.split(cmd)[:2] == ["make", "test"]:
            print(f"  {b.page}:{n}: not run: make test is what runs this check", flush=True)
            continue
        run = with_tune_budget(cmd, budget)
        log = logs / f"{Path(b.page).stem}_{n}.log"
        t0 = time.monotonic()
        if is_daemon(cmd):
            p = _start(run, work, env, log)
            started.append((n, cmd, p, log))
            time.sleep(3.0)  # a user starts the next shell when this one is up
            if p.poll() is not None and p.returncode != 0:
                rep.failures.append(Failure(b.page, n, cmd, f"exited {p.returncode}", _tail(log)))
                stop_all()
                return False
            print(f"  {b.page}:{n}: started: {cmd}", flush=True)
            continue
        print(f"  {b.page}:{n}: {run}", flush=True)
        limit = b.within or timeout
        p = _start(run, work, env, log, foreground=True)
        try:
            rc = p.wait(timeout=limit)
        except subprocess.TimeoutExpired:
            _ctrl_c(p)
            rc = None
        took = time.monotonic() - t0
        rep.ran.append((b.page, n, cmd, took))
        if rc != 0:
            why = f"exit {rc}" if rc is not None else f"did not end within {limit:g} s"
            rep.failures.append(Failure(b.page, n, cmd, why, _tail(log)))
            stop_all()
            return False
        print(f"    ({took:.0f} s)", flush=True)
    if b.run_for:
        print(f"  {b.page}:{b.line}: running for {b.run_for:g} s", flush=True)
        time.sleep(b.run_for)
    return stop_all()


def check(
    pages: list[str],
    work: Path,
    budget: float,
    logs: Path | None = None,
    timeout: float = COMMAND_TIMEOUT,
) -> Report:
    rep = Report()
    logs = logs or (work / ".docs-check-logs")
    logs.mkdir(parents=True, exist_ok=True)
    env = environment(work)
    for name in pages:
        for b in blocks(work / name, name):
            if b.skip:
                rep.skipped.append((name, b.line, b.skip))
                print(f"{name}:{b.line}: skipped ({b.skip})", flush=True)
                continue
            print(f"{name}:{b.line}:", flush=True)
            if not run_block(b, work, env, logs, budget, rep, timeout):
                return rep  # later blocks build on this one
    return rep


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("pages", nargs="*", default=PAGES, help="pages in order (default: all)")
    ap.add_argument("--work", help="run here (default: a new temporary directory, kept)")
    ap.add_argument("--tune-budget", type=float, default=40.0, metavar="S")
    ap.add_argument(
        "--command-timeout",
        type=float,
        default=COMMAND_TIMEOUT,
        metavar="S",
        help=f"a foreground line not ended after S s fails (default {COMMAND_TIMEOUT:g})",
    )
    ap.add_argument("--list", action="store_true", help="print the blocks and what runs")
    a = ap.parse_args(argv)
    for name in a.pages:
        if not (ROOT / name).is_file():
            print(f"docs_check: no page {name}", file=sys.stderr)
            return 2
    if a.list:
        for name in a.pages:
            for b in blocks(ROOT / name, name):
                tag = f"skip: {b.skip}" if b.skip else "run"
                print(f"{name}:{b.line} [{tag}]")
                for n, c in b.commands:
                    print(f"    {n}: {'&' if is_daemon(c) else ' '} {c}")
        return 0
    work = Path(a.work) if a.work else Path(tempfile.mkdtemp(prefix="docs-check-"))
    work.mkdir(parents=True, exist_ok=True)
    if any(work.iterdir()):
        print(f"docs_check: {work} is not empty", file=sys.stderr)
        return 2
    workdir(work)
    print(f"docs check in {work}", flush=True)
    t0 = time.monotonic()
    rep = check(a.pages, work, a.tune_budget, timeout=a.command_timeout)
    took = time.monotonic() - t0
    for f in rep.failures:
        print(f"FAILED {f.page}:{f.line}: {f.command}\n  {f.why}\n{f.log}", file=sys.stderr)
    print(
        f"docs check: {len(rep.ran)} commands ran, {len(rep.skipped)} blocks skipped, "
        f"{len(rep.failures)} failed, {took:.0f} s (work in {work})",
        flush=True,
    )
    return 1 if rep.failures else 0


if __name__ == "__main__":
    sys.exit(main())

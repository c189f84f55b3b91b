"""Running the flexlink command as a user runs it (a subprocess), for the tests."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def flexlink(*args, check=False):
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    return subprocess.run(
        [sys.executable, "-m", "flexlink_control.cli", *args],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
        check=check,
    )

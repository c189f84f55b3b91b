#!/usr/bin/env python3
"""Run flexlink compare on the paper's arm and on the physical preset; put the tables into
docs/comparison.md (between the <!-- compare:NAME --> markers) and the figures under
docs/comparison/NAME/.

    python scripts/comparison_doc.py

The same as, for each arm:
    flexlink compare --planned-controller config/fo_smc_planned.yaml --out docs/comparison/paper
    flexlink compare --controller config/physical/fo_smc.yaml \
        --planned-controller config/physical/fo_smc_planned.yaml \
        --plant config/physical/plant_sim.yaml --baselines config/physical/baselines.yaml \
        --out docs/comparison/physical
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
ARMS = {
    "paper": ["--planned-controller", "config/fo_smc_planned.yaml"],
    "physical": [
        "--controller",
        "config/physical/fo_smc.yaml",
        "--planned-controller",
        "config/physical/fo_smc_planned.yaml",
        "--plant",
        "config/physical/plant_sim.yaml",
        "--baselines",
        "config/physical/baselines.yaml",
    ],
}


def main() -> int:
    doc = ROOT / "docs" / "comparison.md"
    text = doc.read_text()
    for name, args in ARMS.items():
        out = ROOT / "docs" / "comparison" / name
        cmd = [sys.executable, "-m", "flexlink_control.cli", "compare", *args, "--out", str(out)]
        print(" ".join(cmd[2:]), flush=True)
        subprocess.run(cmd, check=True, cwd=ROOT)
        table = (out / "comparison.md").read_text().strip()
        pat = re.compile(rf"(<!-- compare:{name} -->\n)(?:.*?\n)?(<!-- /compare:{name} -->)", re.S)
        text = pat.sub(lambda m, table=table: m.group(1) + table + "\n" + m.group(2), text)
    doc.write_text(text)
    print(f"wrote {doc}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

#!/usr/bin/env python3
"""Render the parameter tables of docs/parameters.md from the schemas in
flexlink_control/core/parameters/schema/.

``python scripts/param_docs.py --write`` updates docs/parameters.md between the
``<!-- params:NODE -->`` markers; without ``--write`` it prints the tables.
"""

from __future__ import annotations

import math
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from flexlink_control.core.parameters.schema import (  # noqa: E402
    BASELINE_PARAMS,
    EXCITE_PARAMS,
    FO_SMC_NODE_PARAMS,
    FO_SMC_PARAMS,
    PLANT_NODE_PARAMS,
    PLANT_PARAMS,
)


def _fmt(v) -> str:
    if isinstance(v, float):
        if v == math.pi / 4:
            return "0.785398 (pi/4)"
        return f"{v:g}"
    if isinstance(v, list):
        if len(v) > 6:
            return "[" + ", ".join(_fmt(x) for x in v[:3]) + f", ... ({len(v)} values)]"
        return "[" + ", ".join(_fmt(x) if not isinstance(x, str) else x for x in v) + "]"
    return str(v).lower() if isinstance(v, bool) else str(v)


def table(schema) -> str:
    rows = [
        "| name | type | default | unit | allowed | read-only | description |",
        "|---|---|---|---|---|---|---|",
    ]
    for s in schema:
        allowed = (s.allowed or "-").replace("|", "\\|")
        rows.append(
            f"| `{s.name}` | {s.kind} | `{_fmt(s.default)}` | {s.unit or '-'} | {allowed} | "
            f"{'yes' if s.read_only else 'no'} | {s.description} |"
        )
    return "\n".join(rows)


TABLES = {
    "fo_smc": FO_SMC_PARAMS + FO_SMC_NODE_PARAMS,
    "plant_sim": PLANT_PARAMS + PLANT_NODE_PARAMS,
    "excite": EXCITE_PARAMS,
    "baseline": BASELINE_PARAMS,
}


def render(text: str) -> str:
    for node, schema in TABLES.items():
        pat = re.compile(rf"(<!-- params:{node} -->\n)(?:.*?\n)?(<!-- /params:{node} -->)", re.S)
        text = pat.sub(lambda m, s=schema: m.group(1) + table(s) + "\n" + m.group(2), text)
    return text


if __name__ == "__main__":
    page = ROOT / "docs" / "parameters.md"
    if "--write" in sys.argv:
        page.write_text(render(page.read_text()))
    else:
        for node, schema in TABLES.items():
            print(f"## {node}\n\n{table(schema)}\n")

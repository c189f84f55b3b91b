#!/usr/bin/env python3
"""Render the module table of docs/architecture.md (layer, lines, what it holds).

``python scripts/line_counts.py --write`` updates docs/architecture.md between the
``<!-- modules -->`` markers; without ``--write`` it prints the table.
"""

from __future__ import annotations

import ast
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "test" / "project"))

from test_architecture import LAYER_NAMES, LAYERS, module_files  # noqa: E402


def _summary(path: Path) -> str:
    doc = ast.get_docstring(ast.parse(path.read_text())) or ""
    first = doc.strip().split("\n\n")[0].replace("\n", " ")
    return first.replace("|", "\\|")


def table() -> str:
    files = module_files()
    rows = ["| layer | module | lines | what it holds |", "|---|---|---|---|"]
    for name in sorted(files, key=lambda n: (LAYERS[n], n)):
        n = len(files[name].read_text().splitlines())
        rel = files[name].relative_to(ROOT)
        rows.append(f"| {LAYER_NAMES[LAYERS[name]]} | `{rel}` | {n} | {_summary(files[name])} |")
    return "\n".join(rows)


def render(text: str) -> str:
    pat = re.compile(r"(<!-- modules -->\n)(?:.*?\n)?(<!-- /modules -->)", re.S)
    return pat.sub(lambda m: m.group(1) + table() + "\n" + m.group(2), text)


if __name__ == "__main__":
    doc = ROOT / "docs" / "architecture.md"
    if "--write" in sys.argv:
        doc.write_text(render(doc.read_text()))
    else:
        print(table())

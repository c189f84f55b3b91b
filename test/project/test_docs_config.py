"""Docs and configs say what the code does; the core stays free of ROS."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from flexlink_control.core.parameters.schema import (
    FO_SMC_NODE_PARAMS,
    FO_SMC_PARAMS,
    PLANT_NODE_PARAMS,
    PLANT_PARAMS,
)
from flexlink_control.core.params import load_params_file, merge_defaults

ROOT = Path(__file__).resolve().parents[2]


def test_parameter_tables_up_to_date():
    sys.path.insert(0, str(ROOT / "scripts"))
    import param_docs

    text = (ROOT / "docs" / "parameters.md").read_text()
    assert param_docs.render(text) == text, "run: python scripts/param_docs.py --write"
    for node in param_docs.TABLES:
        assert f"<!-- params:{node} -->" in text, node


def test_readme_is_short_and_its_links_exist():
    """The README a newcomer reads: about 150 lines, every page it links there."""
    import re

    text = (ROOT / "README.md").read_text()
    assert len(text.splitlines()) <= 160
    for link in re.findall(r"\]\(([^)#]+)", text):
        if not link.startswith("http"):
            assert (ROOT / link).exists(), link


@pytest.mark.parametrize(
    "node, schema",
    [
        ("fo_smc", FO_SMC_PARAMS + FO_SMC_NODE_PARAMS),
        ("plant_sim", PLANT_PARAMS + PLANT_NODE_PARAMS),
    ],
)
def test_shipped_config_equals_schema_defaults(node, schema):
    given = load_params_file(ROOT / "config" / f"{node}.yaml", node)
    merged = merge_defaults(schema, given)  # unknown names or wrong types raise
    defaults = {s.name: s.default for s in schema}
    differ = {k: (merged[k], defaults[k]) for k in given if merged[k] != defaults[k]}
    assert not differ, "a plain `ros2 run` (schema defaults) must run the shipped design"


def test_core_does_not_import_ros():
    code = (
        "import sys\n"
        "import flexlink_control.core.model, flexlink_control.core.design, "
        "flexlink_control.core.laws.controller, "
        "flexlink_control.core.guards.safety\n"
        "import flexlink_control.sim.simulate, flexlink_control.core.assembly, "
        "flexlink_control.tools.tuning, "
        "flexlink_control.sim.plant\n"
        "import flexlink_control.cli\n"
        "bad = [m for m in sys.modules if m.split('.')[0] in ('rclpy', 'rosbags', 'sensor_msgs', "
        "'std_msgs')]\n"
        "print(bad); sys.exit(1 if bad else 0)\n"
    )
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr


def test_architecture_lists_every_module():
    sys.path.insert(0, str(ROOT / "scripts"))
    import line_counts

    doc = (ROOT / "docs" / "architecture.md").read_text()
    for path in line_counts.module_files().values():
        assert f"`{path.relative_to(ROOT)}`" in doc, "run: python scripts/line_counts.py --write"
    # the line counts too
    assert line_counts.render(doc) == doc, "run: python scripts/line_counts.py --write"


def test_at_most_three_long_modules_each_with_its_reason():
    """At most three modules of the packages over 600 lines, each named with its reason in
    docs/architecture.md's "Modules over 600 lines" (issue 36's target)."""
    sys.path.insert(0, str(ROOT / "scripts"))
    import line_counts

    doc = (ROOT / "docs" / "architecture.md").read_text()
    listed = doc.split("<!-- long modules -->")[1].split("<!-- /long modules -->")[0]
    long = [
        str(p.relative_to(ROOT))
        for p in line_counts.module_files().values()
        if len(p.read_text().splitlines()) > 600
    ]
    assert len(long) <= 3, long
    for rel in long:
        assert f"- `{rel}`: " in listed, f"{rel}: over 600 lines, and no reason given"

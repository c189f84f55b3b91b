"""scripts/demo.py's arm options (the run itself is the pages' check, test_docs_check.py):
the parameters that run, merged into one file per node, and one-line refusals of bad input."""

from __future__ import annotations

import subprocess
import sys

import pytest

from rosutil import ROOT

sys.path.insert(0, str(ROOT / "scripts"))
import demo  # noqa: E402

from flexlink_control.core.params import load_params_file  # noqa: E402


def test_the_parameters_that_run_are_the_files_then_the_settings(tmp_path):
    """--plant over config/plant_sim.yaml, then --set-plant; the file written is what a node
    reads (nested as a ROS 2 parameters file) and what the report's overlay is given."""
    cfg = ROOT / "config"
    sets = [demo._setting("friction.coulomb=0.02"), demo._setting("initial_state=[0.7]")]
    f = demo._merged(
        "plant_sim",
        [cfg / "plant_sim.yaml", cfg / "physical" / "plant_sim.yaml"],
        sets,
        tmp_path / "plant_sim_params.yaml",
    )
    got = load_params_file(f, "plant_sim")
    base = load_params_file(cfg / "physical" / "plant_sim.yaml", "plant_sim")
    assert got["friction.coulomb"] == 0.02 and got["initial_state"] == [0.7]
    assert got["model.EI"] == base["model.EI"]  # the physical link's, over the default's
    assert got["rate_hz"] == load_params_file(cfg / "plant_sim.yaml", "plant_sim")["rate_hz"]


@pytest.mark.parametrize(
    "args, said",
    [
        (["--set-plant", "friction.coulomb"], "expected NAME=VALUE"),
        (["--set-controller", "x=[1,"], "the value is not YAML"),
        (["--plant", "no/such.yaml"], "no parameters file no/such.yaml"),
    ],
)
def test_bad_arm_options_are_one_line_errors(tmp_path, args, said):
    r = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "demo.py"), "--out", str(tmp_path / "o"), *args],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 2 and said in r.stderr, r.stderr
    assert "Traceback" not in r.stderr

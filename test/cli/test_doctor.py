"""flexlink doctor: the machine check runs the real nodes and says which rate holds."""

from __future__ import annotations

import json

import pytest

from cliutil import flexlink


@pytest.mark.parametrize(
    "args, message",
    [
        (["no_such.yaml"], "no such parameters file"),
        (["--seconds", "0.1"], "--seconds must be in [1, 60]"),
        (["--rate", "-5"], "--rate must be positive"),
        (["--repeats", "0"], "--repeats must be in [1, 20]"),
    ],
)
def test_doctor_bad_input(args, message):
    r = flexlink("doctor", *args)
    assert r.returncode == 2, r.stderr
    assert message in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr


@pytest.mark.ros
def test_doctor_measures_the_nodes_and_names_a_verdict(tmp_path):
    """Two trials of two seconds of plant_sim and fo_smc at the shipped rate, the recorder
    beside them as the demo runs it: the CPU of all three, the late share, and the rate's verdict
    from both trials together; the exit status says whether the configured rate held."""
    out = tmp_path / "doctor.json"
    r = flexlink("doctor", "--seconds", "2", "--repeats", "2", "--json", str(out))
    assert r.returncode in (0, 1), r.stdout + r.stderr
    d = json.loads(out.read_text())
    first = [t for t in d["trials"] if t["rate_hz"] == 1000.0]
    assert len(first) == 2, d["trials"]
    for t in first:
        assert not t["error"], t
        assert 0.0 < t["fo_smc_cpu"] < 2.0 and 0.0 < t["plant_cpu"] < 2.0, t
        assert 0.0 < t["recorder_cpu"] < 2.0, t
        assert 0.0 <= t["late_fraction"] <= 1.0 and t["steps"] > 1000, t
    v = d["rates"][0]
    assert v["rate_hz"] == 1000.0 and v["trials"] == 2 and len(v["per_trial"]) == 2, v
    assert v["late_or_withheld"] == pytest.approx(sum(v["per_trial"]) / 2), v
    assert v["holds"] == (d["holds_at_hz"] == 1000.0)
    assert d["privileges"]["cores"] >= 1
    assert (r.returncode == 0) == (d["holds_at_hz"] == 1000.0)
    assert "doctor: " in r.stdout and d["verdict"] in r.stdout
    assert "SCHED_FIFO" in r.stdout

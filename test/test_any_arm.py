"""Any arm: `flexlink tune` with its defaults on an arm the package was not tuned for, within its
time budget, verified by `flexlink design`, settling within issue 11's bound on its 5-mode truth.
The payload arm of issue 11 (rho 1, l 1, EI 1, J0 0.1, m_p 0.1, J_p 0.005): before, `flexlink
design` refused it and one restart of the tuner found nothing (cost 25.7)."""

from __future__ import annotations

import json
import math
import time

import pytest
from test_cli import flexlink

from flexlink_control.loader import Setup, plant_params
from flexlink_control.resources import config_path
from flexlink_control.simulate import metrics

ARM = {"rho": "1.0", "J0": "0.1", "m_p": "0.1", "J_p": "0.005"}


def _arm_file(src, dst, drop=()):
    s = src.read_text()
    for k, v in ARM.items():
        old = {"rho": "0.5", "J0": "0.002", "m_p": "0.0", "J_p": "0.0"}[k]
        s = s.replace(f"      {k}: {old}\n", f"      {k}: {v}\n")
    for d in drop:
        s = s.replace(d, "")
    dst.write_text(s)
    return dst


@pytest.mark.slow  # one default tune: about 3 minutes
def test_default_tune_of_a_payload_arm(tmp_path):
    ctrl = _arm_file(
        config_path("physical/fo_smc.yaml"),
        tmp_path / "arm.yaml",
        drop=[
            "      require_friction_stable: true  # and with every viscous hub damping (no "
            "friction hunting)\n"
        ],
    )
    plant = _arm_file(config_path("physical/plant_sim.yaml"), tmp_path / "arm_plant.yaml")
    assert "J0: 0.1" in ctrl.read_text() and "J0: 0.1" in plant.read_text()
    out = tmp_path / "tuned.yaml"
    t0 = time.monotonic()
    r = flexlink("tune", str(ctrl), "--out", str(out))
    wall = time.monotonic() - t0
    assert r.returncode == 0, r.stderr
    assert wall < 180 + 30  # the 170 s budget plus loading and the final verification
    d = flexlink("design", str(out), "--json")
    assert d.returncode == 0, d.stderr
    assert json.loads(d.stdout)["spectral_radius_truth"] < 1.0
    s = Setup.from_files(out, plant)
    md = s.plant.modal
    bound = 2 * 2 * math.sqrt(math.pi / 8 * md.J / 0.5) + 2 * 2 * math.pi / md.omega[0]
    m = metrics(s.run(6.0))
    assert m["settling_time_1mrad"] <= bound, (m, bound)  # measured 2.364 s, bound 4.59 s
    assert plant_params(plant)["model.J0"] == 0.1

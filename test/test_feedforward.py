"""reference.feedforward: the reference state x_d with the modes' quasi-static deflection.

The paper's x_d = [theta_d, 0.., theta_d', 0..] is not a trajectory of the model when the
reference accelerates (the torque J theta_d'' bends the link); `quasi_static` adds the modes'
static deflection under that torque and keeps x_d's tip on theta_d (docs/design.md,
"Tracking: the reference state")."""

from __future__ import annotations

import numpy as np
import pytest

from flexlink_control.assembly import build_design, reference_state_map
from flexlink_control.loader import Setup, controller_params
from flexlink_control.reference import Reference
from flexlink_control.resources import config_path
from flexlink_control.simulate import metrics


@pytest.mark.parametrize("mode", ["tracking", "regulation", "step", "ramp"])
def test_reference_full_derivatives(mode):
    """Reference.full: the first four derivatives against central differences of the one below
    (the tracking reference's are analytic; the others' vanish beyond their rate)."""
    r = Reference(mode, step_time=0.5, rate=0.5)
    h = 1e-5
    for t in (0.3, 1.1, 2.7, 6.0):
        f, a, b = r.full(t), r.full(t + h), r.full(t - h)
        assert f[:3] == r(t)
        for k in range(4):
            assert (a[k] - b[k]) / (2 * h) == pytest.approx(f[k + 1], abs=1e-6)


def test_quasi_static_reference_state_is_a_trajectory_at_constant_acceleration():
    """At constant theta_d'' = a the quasi-static x_d satisfies the design model with the
    torque J a exactly, and its tip angle is theta_d; the rigid x_d does neither (it leaves the
    modes' forcing b_i J a unbalanced)."""
    d = build_design(controller_params(config_path("physical/fo_smc.yaml")))
    dm = d.design_model
    J = 1.0 / dm.B[d.nq, 0]
    th, dth, a = 0.3, 0.7, -1.25
    for ff, consistent in (("quasi_static", True), ("rigid", False)):
        Mx = reference_state_map(dm, ff)
        xd = Mx @ [th, dth, a, 0.0]
        dxd = Mx @ [dth, a, 0.0, 0.0]
        residual = dm.A @ xd + dm.B[:, 0] * (J * a) - dxd
        assert (np.max(np.abs(residual)) < 1e-12) == consistent, (ff, residual)
        assert abs(dm.C[1] @ xd - th) < 1e-14  # the tip on theta_d (the rigid x_d: trivially)
    assert np.allclose(reference_state_map(dm, "rigid")[:, 2:], 0.0)
    with pytest.raises(Exception, match="reference.feedforward must be"):
        reference_state_map(dm, "full")


def _run(ctrl, plant, scenario, ff):
    s = Setup.from_files(
        config_path(ctrl),
        config_path(plant),
        scenario=scenario,
        controller_overrides={"reference.feedforward": ff},
    )
    return s.run(10.0)


def test_regulation_unchanged_by_the_feedforward():
    a = _run("fo_smc.yaml", "plant_sim.yaml", "regulation", "rigid")
    b = _run("fo_smc.yaml", "plant_sim.yaml", "regulation", "quasi_static")
    np.testing.assert_array_equal(a.u, b.u)


@pytest.mark.parametrize(
    "ctrl, plant, rigid, quasi",
    [
        # measured 2026-12-15: 1.303 / 1.168 s (Table 1), 8.061 / 2.332 s (physical preset),
        # 8.791 / 2.987 s (payload arm), 1.774 / 0.474 s (stiff arm)
        ("fo_smc.yaml", "plant_sim.yaml", 1.303, 1.168),
        ("physical/fo_smc.yaml", "physical/plant_sim.yaml", 8.061, 2.332),
        ("payload_arm/fo_smc.yaml", "payload_arm/plant_sim.yaml", 8.791, 2.987),
        ("stiff_arm/fo_smc.yaml", "stiff_arm/plant_sim.yaml", 1.774, 0.474),
    ],
)
def test_tracking_settles_sooner_with_the_quasi_static_reference(ctrl, plant, rigid, quasi):
    """The paper's tracking problem, 1 mrad settling time on each arm's 5-mode truth."""
    ts = {
        ff: metrics(_run(ctrl, plant, "tracking", ff))["settling_time_1mrad"]
        for ff in ("rigid", "quasi_static")
    }
    assert ts["rigid"] == pytest.approx(rigid, abs=0.01)
    assert ts["quasi_static"] == pytest.approx(quasi, abs=0.01)
    assert ts["quasi_static"] < ts["rigid"]

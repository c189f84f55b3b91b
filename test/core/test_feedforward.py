"""reference.feedforward: the reference state x_d with the modes' quasi-static deflection.

The paper's x_d = [theta_d, 0.., theta_d', 0..] is not a trajectory of the model when the
reference accelerates (the torque J theta_d'' bends the link); `quasi_static` adds the modes'
static deflection under that torque and keeps x_d's tip on theta_d (docs/design.md,
"Tracking: the reference state")."""

from __future__ import annotations

import numpy as np
import pytest

from flexlink_control.core.assembly import build_design, reference_state_map
from flexlink_control.core.planning.reference import Reference
from flexlink_control.core.resources import config_path
from flexlink_control.sim.loader import Setup, controller_params
from flexlink_control.sim.simulate import metrics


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
        # measured 2026-12-15: 1.303 / 1.162 s (Table 1), 8.061 / 1.143 s (physical preset),
        # 8.791 / 2.999 s (payload arm), 1.774 / 0.468 s (stiff arm)
        ("fo_smc.yaml", "plant_sim.yaml", 1.303, 1.162),
        ("physical/fo_smc.yaml", "physical/plant_sim.yaml", 8.061, 1.143),
        ("payload_arm/fo_smc.yaml", "payload_arm/plant_sim.yaml", 8.791, 2.999),
        ("stiff_arm/fo_smc.yaml", "stiff_arm/plant_sim.yaml", 1.774, 0.468),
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


def test_measurement_offsets_of_the_modes_beyond_the_design_model():
    """With quasi_static the controller takes the static deflection of the modes it knows beyond
    the design model (verify.truth_modes) off the measurement while the reference accelerates;
    with the observer estimating a disturbance, leaving them in costs the physical preset's
    tracking 2.332 s instead of 1.143 s. Zero for rigid and when no mode lies beyond. With them,
    FO-SMC tracks within 0.02 s of the full-state SMC on the same reference (1.130 s)."""
    from flexlink_control.core.assembly import measurement_offsets
    from flexlink_control.core.parameters.config import ControllerConfig
    from flexlink_control.sim.loader import plant_params
    from flexlink_control.tools.compare import run_law

    c = controller_params(config_path("physical/fo_smc.yaml"))
    oc, ot = measurement_offsets(ControllerConfig.coerce(c))
    assert oc > 0.0 and ot != 0.0  # hub: phi_i'(0)^2 J / omega_i^2 > 0 for modes 3..5
    assert measurement_offsets(
        ControllerConfig.coerce(dict(c, **{"reference.feedforward": "rigid"}))
    ) == (0.0, 0.0)
    assert measurement_offsets(ControllerConfig.coerce(dict(c, **{"verify.truth_modes": 2}))) == (
        0.0,
        0.0,
    )
    p = plant_params(config_path("physical/plant_sim.yaml"))
    fo = run_law("fo_smc", c, p, "tracking")["settling_time_1mrad"]
    fs = run_law("smc_full_state", c, p, "tracking")["settling_time_1mrad"]
    assert fo == pytest.approx(1.143, abs=0.01) and abs(fo - fs) < 0.02, (fo, fs)

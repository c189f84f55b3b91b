"""The fused offline loop agrees with the object loop the nodes run."""

from __future__ import annotations

import numpy as np
import pytest

from flexlink_control.sim.loader import Setup
from flexlink_control.sim.simulate import run_closed_loop, run_closed_loop_fast


def _pair(mode, plant_over=None, ctrl_over=None):
    out = []
    for _ in range(2):
        s = Setup.from_files(
            scenario=mode, controller_overrides=ctrl_over, plant_overrides=plant_over
        )
        out.append((s.controller, s.plant, s.reference))
    return out


@pytest.mark.parametrize(
    "mode, plant_over, ctrl_over",
    [
        ("regulation", {}, {}),
        ("tracking", {}, {}),
        ("regulation", {"noise_std": [1e-5, 2e-5], "seed": 3}, {}),
        (
            "regulation",
            {"quantization": [1e-4, 1e-4], "disturbance": 0.01},
            {"control.boundary_layer": 0.01},
        ),
        ("regulation", {"u_max": 0.3}, {"control.rate_limit": 0.2}),
        # the quasi-static reference state with its measurement offsets (FOSMC.step)
        ("tracking", {}, {"reference.feedforward": "quasi_static"}),
        ("tracking", {"friction.coulomb": 0.004}, {"reference.feedforward": "quasi_static"}),
        # the friction/delay loop (_run_closed_loop_friction)
        ("regulation", {"delay": 0.4}, {}),
        ("regulation", {"delay": 1.0, "noise_std": [1e-5, 1e-5], "seed": 2}, {}),
        ("tracking", {"friction.coulomb": 0.004, "delay": 0.7, "disturbance": 0.02}, {}),
        (
            "regulation",
            {"friction.coulomb": 0.02, "friction.stiction": 0.03, "friction.viscous": 0.002},
            {},
        ),
        ("regulation", {"friction.coulomb": 0.003, "delay": 2.3}, {"control.rate_limit": 0.2}),
        # a dither in the command (FOSMC.law), on both fused loops
        ("regulation", {}, {"control.dither_amplitude": 0.05, "control.rate_limit": 0.2}),
        (
            "regulation",
            {"friction.coulomb": 0.02, "friction.stiction": 0.03},
            {"control.dither_amplitude": 0.05, "control.dither_frequency": 130.0},
        ),
    ],
)
def test_fast_loop_matches(mode, plant_over, ctrl_over):
    (c1, p1, r1), (c2, p2, r2) = _pair(mode, plant_over, ctrl_over)
    a = run_closed_loop(c1, p1, r1, 4.0)
    b = run_closed_loop_fast(c2, p2, r2, 4.0)
    for k in ("theta", "theta_c", "theta_t", "tip_true", "sigma"):
        np.testing.assert_allclose(getattr(b, k), getattr(a, k), rtol=0, atol=1e-9, err_msg=k)
    np.testing.assert_allclose(b.u, a.u, rtol=0, atol=1e-8)
    np.testing.assert_allclose(p2.x, p1.x, rtol=0, atol=1e-9)
    assert p2.k == p1.k
    if not p2.exact:  # the friction/delay loop keeps the plant's torque too
        assert abs(p2.torque - p1.torque) < 1e-9

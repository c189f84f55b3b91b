"""The tip channel as a deflection relative to the hub (alpha = theta_t - theta_c, a strain gauge
calibrated to an angle, the Quanser convention): the same loop as an absolute tip angle without
noise; its noise and resolution act on alpha."""

from __future__ import annotations

import numpy as np
import pytest

from flexlink_control.loader import Setup
from flexlink_control.simulate import run_closed_loop, run_closed_loop_fast


def _setup(**plant):
    return Setup.from_files(plant_overrides=plant)


def test_noiseless_deflection_is_the_angle_loop():
    a = _setup().run(2.0)
    b = _setup(tip_signal="deflection").run(2.0)
    np.testing.assert_allclose(b.tip_true, a.tip_true, rtol=0, atol=1e-9)
    np.testing.assert_allclose(b.theta_t, a.theta_t, rtol=0, atol=1e-9)


@pytest.mark.parametrize(
    "over",
    [
        {"noise_std": [1e-4, 2e-4], "quantization": [1e-4, 1e-4], "seed": 3},
        {"friction.coulomb": 0.004, "noise_std": [1e-4, 1e-4], "delay": 0.5},
    ],
)
def test_fused_loop_matches_the_object_loop_with_a_deflection_sensor(over):
    s1, s2 = (_setup(tip_signal="deflection", **over) for _ in range(2))
    a = run_closed_loop(s1.controller, s1.plant, s1.reference, 2.0)
    b = run_closed_loop_fast(s2.controller, s2.plant, s2.reference, 2.0)
    for k in ("tip_true", "theta_t", "theta_c", "u"):
        np.testing.assert_allclose(getattr(b, k), getattr(a, k), rtol=0, atol=1e-9, err_msg=k)


def test_deflection_noise_and_resolution_act_on_alpha():
    """theta_t = theta_c + alpha as measured: its error is the hub's noise plus alpha's, std
    sqrt(s_c^2 + s_a^2); alpha itself is on the resolution grid."""
    sc, sa, q = 2e-4, 1e-4, 1e-5
    s = _setup(tip_signal="deflection", noise_std=[sc, sa], quantization=[q, q], seed=5)
    p = s.plant
    C = p.ss.C
    err, alphas = [], []
    for _ in range(20000):
        yc, yt = p.measure()
        err.append(yt - float(C[1] @ p.x))
        alphas.append(p.published(yc, yt)[1])
    assert np.std(err) == pytest.approx(np.hypot(sc, sa), rel=0.03)
    a = np.asarray(alphas) / q
    np.testing.assert_allclose(a, np.round(a), rtol=0, atol=1e-6)  # on the grid of q
    with pytest.raises(Exception, match="tip_signal"):
        _setup(tip_signal="strain")

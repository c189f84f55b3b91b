"""The drawn link (flexlink_control.core.model.beam): its ends, its slope at the hub, both model
sources."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flexlink_control.core.model import mode_shape
from flexlink_control.core.model.beam import BeamShape, cubic_points, measured_points
from flexlink_control.core.parameters.config import PlantConfig
from flexlink_control.sim.loader import plant_params


def modal(source):
    p = plant_params()
    p["model.source"] = source
    return PlantConfig.coerce(p).model.modal(5)


@pytest.mark.parametrize("source", ["table", "physics"])
def test_ends_and_hub_slope(source):
    md = modal(source)
    b = BeamShape(md, 20001)
    p = np.array([1e-3, -2e-3, 5e-4, 1e-4, -3e-4])
    th = 0.4
    x, y = b.xy(th, p)
    assert (x[0], y[0]) == (0.0, 0.0)
    wl = float(md.phi_tip @ p)  # the ground truth's tip_deflection
    assert x[-1] == pytest.approx(math.cos(th) - wl * math.sin(th), abs=1e-15)
    assert y[-1] == pytest.approx(math.sin(th) + wl * math.cos(th), abs=1e-15)
    # the link leaves the hub at the hub angle theta_c = theta + sum phi_i'(0) p_i
    theta_c = th + float(md.phi_prime_0 @ p)
    slope = math.atan2(y[1], x[1])
    assert slope == pytest.approx(theta_c, abs=1e-3 * abs(theta_c - th))


def test_physics_uses_the_model_mode_shapes():
    md = modal("physics")
    b = BeamShape(md, 11)
    assert b.exact
    for i in range(md.nmodes):
        np.testing.assert_allclose(b.W[1:-1, i], mode_shape(md, i, b.s[1:-1]), atol=1e-12)


def test_table_cubic_has_a_moment_free_tip():
    md = modal("table")
    b = BeamShape(md, 1001)
    assert not b.exact
    h = b.s[1] - b.s[0]
    curv_tip = (b.W[-1] - 2 * b.W[-2] + b.W[-3]) / h**2
    curv_hub = (b.W[2] - 2 * b.W[1] + b.W[0]) / h**2
    assert np.all(np.abs(curv_tip) < 1e-2 * np.abs(curv_hub))


def test_state_cubic_equals_the_table_shapes():
    # the cubic is linear in (phi'(0), phi(l)): the sum of the per-mode cubics is the cubic of
    # the state, which is what an animation from a recording draws
    md = modal("table")
    b = BeamShape(md, 41)
    p = np.array([2e-3, -1e-3, 4e-4, 0.0, 1e-4])
    x, y = b.xy(0.3, p)
    xc, yc = cubic_points(0.3, 0.3 + float(md.phi_prime_0 @ p), float(md.phi_tip @ p), 1.0, 41)
    np.testing.assert_allclose(x, xc, atol=1e-15)
    np.testing.assert_allclose(y, yc, atol=1e-15)


def test_measured_cantilever_ends_at_the_tip_angle():
    x, y = measured_points(0.5, 0.52, 1.0)
    assert (x[0], y[0]) == (0.0, 0.0)
    # tip angle seen from the hub: theta_c + w(l)/l to first order
    assert math.atan2(y[-1], x[-1]) == pytest.approx(0.52, abs=1e-3)


def test_too_few_points_refused():
    with pytest.raises(ValueError, match="at least 2 points"):
        BeamShape(modal("table"), 1)

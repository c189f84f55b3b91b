"""flexlink_control.core.laws.controller (FOSMC): the law and its observer update against a direct
evaluation of the paper's equations, and the bookkeeping the nodes rely on."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flexlink_control.core.errors import ConfigError
from flexlink_control.sim.loader import Setup


@pytest.fixture()
def ctrl():
    return Setup.from_files().controller


def test_step_is_the_observer_and_the_law_written_out(ctrl):
    """One step from rest: the functional estimate [g0; g1] = G y + D eta (eta from the rest
    state), sigma = g1 - Gamma x_d, u = g0 - k2 sgn(sigma) / (Gamma B) + (Gamma x_d' + k1 Gamma
    x_d) / (Gamma B) (eq. 9 of the paper with the reference), saturated at u_max; and eta_1 =
    N eta + L y + H u_applied."""
    o = ctrl.observer
    y = np.array([math.pi / 8, math.pi / 8])
    eta0 = ctrl.initial_eta(y)
    r = ctrl.step(y[0], y[1], math.pi / 4)
    g = o.G @ y + o.D @ eta0
    assert r.g0 == pytest.approx(g[0], abs=1e-12) and r.g1 == pytest.approx(g[1], abs=1e-12)
    gpos = ctrl.reference_gains[0]  # Gamma x_d = Gamma_theta theta_d for a constant reference
    sigma = g[1] - gpos * math.pi / 4
    assert r.sigma == pytest.approx(sigma, abs=1e-12)
    k1, k2 = ctrl.surface.k1, ctrl.surface.k2
    GB = float(ctrl.surface.GB(Setup.from_files().design.design_model.B))
    u = g[0] - k2 / GB * np.sign(sigma) + (k1 * gpos * math.pi / 4) / GB
    assert r.u == pytest.approx(u, rel=1e-12)
    assert r.u_applied == pytest.approx(max(-ctrl.u_max, min(ctrl.u_max, u)), rel=1e-12)
    eta1 = o.N @ eta0 + o.L @ y + o.H.ravel() * r.u_applied
    np.testing.assert_allclose(ctrl.eta, eta1, rtol=0, atol=1e-12)


def test_command_never_exceeds_u_max(ctrl):
    rng = np.random.default_rng(0)
    for _ in range(500):
        yc, yt = rng.uniform(-3, 3, 2)
        assert abs(ctrl.step(yc, yt, math.pi / 4).u_applied) <= ctrl.u_max


def test_reported_effort_corrects_the_observer_by_the_difference():
    """With the command one period late (delay_periods 1): a reported effort equal to what the
    contract expects changes nothing; another one moves eta by H (effort - expected) before
    the estimate: g = G y + D (eta + H (effort - expected)) (the update is linear in u)."""
    a, b = Setup.from_files().controller, Setup.from_files().controller
    for c in (a, b):
        c.set_delay_periods(1)
        c.step(0.4, 0.4, math.pi / 4)
        c.step(0.401, 0.402, math.pi / 4)
    assert a.expected_effort == b.expected_effort != 0.0
    eta = a.eta.copy()
    y = np.array([0.402, 0.404])
    ra = a.step(*y, math.pi / 4, effort=a.expected_effort)
    rb = b.step(*y, math.pi / 4)
    assert (ra.g0, ra.g1) == (rb.g0, rb.g1)
    np.testing.assert_array_equal(a.eta, b.eta)
    c = Setup.from_files().controller
    c.set_delay_periods(1)
    c.step(0.4, 0.4, math.pi / 4)
    c.step(0.401, 0.402, math.pi / 4)
    rc = c.step(*y, math.pi / 4, effort=c.expected_effort + 0.1)
    o = c.observer
    g = o.G @ y + o.D @ (eta + o.H.ravel() * 0.1)
    assert rc.g0 == pytest.approx(g[0], rel=1e-12) and rc.g1 == pytest.approx(g[1], rel=1e-12)
    assert abs(rc.g0 - ra.g0) > 1e-6  # the correction is visible


def test_bad_delay_is_refused(ctrl):
    for bad in (-1, 1.5, True):
        with pytest.raises(ConfigError, match="delay_periods"):
            ctrl.set_delay_periods(bad)


def test_reset_forgets_the_history(ctrl):
    ctrl.step(0.4, 0.4, math.pi / 4)
    ctrl.reset((0.5, 0.5))
    np.testing.assert_allclose(ctrl.eta, ctrl.initial_eta((0.5, 0.5)))
    assert ctrl.expected_effort == 0.0 and ctrl.initialised

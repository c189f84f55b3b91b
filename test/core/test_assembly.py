"""flexlink_control.core.assembly: from a configuration to verified objects."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flexlink_control.core.assembly import (
    build_controller,
    build_design,
    build_reference,
    design_problem,
    measurement_offsets,
    reference_gains,
)
from flexlink_control.core.errors import ConfigError, DesignError
from flexlink_control.core.parameters.config import ControllerConfig
from flexlink_control.sim.loader import controller_params

P = controller_params()
CFG = ControllerConfig.from_params(P)


def test_design_problem_shapes_and_the_functional():
    md, dm, surface, F = design_problem(CFG)
    n = CFG.design_modes
    assert md.nmodes == max(n, CFG.verify.truth_modes) and dm.nstates == 2 * n + 2
    # F = [F1; Gamma]: the surface's Gamma is its second row (the paper's eq. 8-9)
    np.testing.assert_array_equal(F[1], surface.Gamma[0])
    assert F.shape == (2, dm.nstates)


def test_build_design_verifies_and_a_broken_observer_is_refused():
    d = build_design(P)
    assert d.verification.failures() == [] and d.rho_truth < 1.0
    bad = dict(P)
    N = np.array(P["observer.N"], dtype=float).reshape(CFG.observer.order, -1)
    N[0, 0] = 5.0  # an unstable observer pole: not Hurwitz
    bad["observer.N"] = N.ravel().tolist()
    with pytest.raises(DesignError):
        build_design(bad)


def test_the_controller_follows_the_config():
    d = build_design(CFG)
    c = build_controller(d, CFG)
    assert c.u_max == CFG.control.u_max and c.dt == CFG.dt
    assert c.reference_gains == pytest.approx(
        reference_gains(d, CFG.reference.feedforward), rel=1e-15
    )


def test_reference_modes():
    r = build_reference({**P, "reference.mode": "topic"})
    assert r.mode == "regulation" and r.target == P["reference.target"]
    with pytest.raises(ConfigError, match="plan_file"):
        build_reference({**P, "reference.mode": "planned", "reference.plan_file": ""})


def test_measurement_offsets_only_with_quasi_static_and_modes_beyond_the_design():
    assert measurement_offsets(
        ControllerConfig.from_params({**P, "reference.feedforward": "rigid"})
    ) == (0.0, 0.0)
    qs = ControllerConfig.from_params({**P, "reference.feedforward": "quasi_static"})
    oc, ot = measurement_offsets(qs)
    assert math.isfinite(oc) and math.isfinite(ot) and (oc, ot) != (0.0, 0.0)
    two = ControllerConfig.from_params(
        {**P, "reference.feedforward": "quasi_static", "verify.truth_modes": CFG.design_modes}
    )
    assert measurement_offsets(two) == (0.0, 0.0)

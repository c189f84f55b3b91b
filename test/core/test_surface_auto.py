"""surface.mode auto: the optimal sliding surface (Utkin and Young 1978) from the arm itself."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flexlink_control.core.assembly import build_surface
from flexlink_control.core.design import (
    auto_surface_speed,
    functional_matrix,
    optimal_surface,
    sliding_poles,
)
from flexlink_control.core.model import modal_from_table, state_space
from flexlink_control.core.parameters.config import ControllerConfig
from flexlink_control.sim.loader import controller_params


def test_rigid_link_closed_form():
    # A practically rigid link (one mode, decoupled from hub and tip): the cost
    # integral of theta^2 + theta'^2 / lam^2 is minimised on sigma = theta' + lam theta, whose
    # sliding pole is -lam (the scalar LQR z1' = z2, q = 1, r = 1 / lam^2: K = sqrt(q / r)).
    md = modal_from_table([500.0], [1e-9], [1e-9], J=0.2, length=1.0, zeta=0.05)
    dm = state_space(md, 1)
    lam = 5.0
    S = optimal_surface(dm.A, dm.B, dm.C, lam, 30.0, 0.0)
    poles = sliding_poles(dm.A, dm.B, S)
    assert np.min(np.abs(poles + lam)) < 1e-6
    assert float((S.Gamma @ dm.B).item()) == pytest.approx(1.0)


def test_speed_rule():
    # lambda = speed / T_rigid, T_rigid = 2 sqrt(move J / u_max): 0.728 s for the paper's move
    assert 2 * math.sqrt(math.pi / 8 * 0.168667 / 0.5) == pytest.approx(0.728, abs=1e-3)
    assert auto_surface_speed(0.168667, 0.5, math.pi / 8, 4.0) == pytest.approx(4 / 0.72793, 1e-4)


def _surface(source):
    p = controller_params()
    p["model.source"] = source
    p["surface.mode"] = "auto"
    cfg = ControllerConfig.coerce(p)
    md = cfg.model.modal(5)
    dm = state_space(md, cfg.design_modes)
    return build_surface(cfg.surface, dm, J=md.J, u_max=cfg.control.u_max), dm


@pytest.mark.parametrize("source", ["table", "physics"])
def test_sliding_motion_is_stable(source):
    S, dm = _surface(source)
    assert np.all(sliding_poles(dm.A, dm.B, S).real < 0.0)


def test_friction_robust_on_the_physical_arm_not_on_table_1():
    # The full-state law of the auto surface with viscous hub damping c added (the describing
    # function of Coulomb friction, docs/design.md): stable for every c on the physically
    # consistent arm, unstable for large c on Table 1's (its phi_1'(0) = 32.8 against 7.83).
    for source, robust in (("physics", True), ("table", False)):
        S, dm = _surface(source)
        F = functional_matrix(dm.A, dm.B, S)
        worst = max(
            np.max(np.linalg.eigvals(m.A + m.B @ F[:1]).real)
            for m in (dm.with_hub_damping(c) for c in np.logspace(-3, 3, 25))
        )
        assert bool(worst < 0.0) is robust, (source, worst)


def test_auto_needs_the_arm():
    p = controller_params()
    p["surface.mode"] = "auto"
    cfg = ControllerConfig.coerce(p)
    from flexlink_control.core.errors import DesignError

    with pytest.raises(DesignError, match="needs the rigid inertia"):
        build_surface(cfg.surface, state_space(cfg.model.modal(5), 2))

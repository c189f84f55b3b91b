"""Assumed-modes model against known answers.

Sources: the seed paper's Table 1 (omega_1..omega_4); ../shared/docs/paper-review.md
section 1-2 (beta l, omega_5 = 286.44, computed phi'(0), phi(l)); clamped-free and
pinned-free beam roots (Blevins, "Formulas for Natural Frequency and Mode Shape",
table 8-1: 1.87510, 4.69409, 7.85476 and 3.92660, 7.06858, 10.21018).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from flexlink_control.core.errors import ModelError
from flexlink_control.core.model import (
    PhysicalParams,
    compute_modes,
    mass_gram,
    modal_from_table,
    paper,
    state_space,
)
from flexlink_control.core.model.physics import _basis, _bc_matrices

PAPER = PhysicalParams(**paper.PHYSICAL)


def test_paper_omega_table1():
    md = compute_modes(PAPER, 5)
    # Table 1 prints two decimals.
    np.testing.assert_allclose(md.omega[:4], [20.53, 55.88, 101.36, 177.66], atol=0.005 + 1e-9)


def test_paper_omega5_is_a_typo_in_table1():
    md = compute_modes(PAPER, 5)
    assert abs(md.omega[4] - 286.4426) < 1e-3  # review section 1
    assert abs(md.omega[4] - 286.84) > 0.3  # Table 1 prints 286.84


def test_paper_beta_l_review():
    md = compute_modes(PAPER, 5)
    np.testing.assert_allclose(md.beta, [3.81034, 6.28596, 8.46582, 11.20817, 14.23185], atol=1e-5)


def test_paper_mode_shape_values_review():
    md = compute_modes(PAPER, 5)
    np.testing.assert_allclose(
        md.phi_prime_0, [7.8259, 14.6803, 12.1284, 6.4761, 3.7648], atol=1e-4
    )
    np.testing.assert_allclose(md.phi_tip, [-2.6954, 2.3268, -2.4970, 2.7380, -2.7982], atol=1e-4)
    assert np.all(md.phi_prime_0 > 0)


def test_table1_mode_shapes_disagree_with_model():
    # phi'(0)/phi(l) does not depend on normalisation: mode 1 is -2.90 by the model, 102.1 in
    # Table 1 as printed (32.8184 / 0.3214, docs/paper.md).
    md = compute_modes(PAPER, 1)
    model_ratio = md.phi_prime_0[0] / md.phi_tip[0]
    table_ratio = paper.TABLE1["phi_prime_0"][0] / paper.TABLE1["phi_tip"][0]
    assert model_ratio == pytest.approx(-2.90, abs=0.01)
    assert table_ratio == pytest.approx(102.1, abs=0.1)
    assert abs(table_ratio / model_ratio) > 30  # not a normalisation or sign convention


def test_clamped_free_limit():
    md_roots = compute_modes(PhysicalParams(rho=0.5, length=1.0, EI=1.0, J0=1e12), 3).beta
    np.testing.assert_allclose(md_roots, [1.87510, 4.69409, 7.85476], atol=1e-4)


def test_pinned_free_limit():
    md = compute_modes(PhysicalParams(rho=0.5, length=1.0, EI=1.0), 3)
    np.testing.assert_allclose(md.beta, [3.92660, 7.06858, 10.21018], atol=1e-4)
    # and tan(beta l) = tanh(beta l) exactly
    np.testing.assert_allclose(np.tan(md.beta), np.tanh(md.beta), atol=1e-10)


def test_pinned_free_asymptotic_roots_n20():
    md = compute_modes(PhysicalParams(rho=1.0, length=1.0, EI=1.0), 20)
    expected = (4 * np.arange(1, 21) + 1) * math.pi / 4  # tan = tanh -> (4i+1) pi/4
    np.testing.assert_allclose(md.beta[5:], expected[5:], atol=1e-6)


def test_length_scaling():
    # beta l is invariant when l changes with J0/(rho l^3) fixed.
    a = compute_modes(PhysicalParams(rho=0.5, length=1.0, EI=1.0, J0=0.002), 4)
    b = compute_modes(PhysicalParams(rho=0.5, length=2.0, EI=1.0, J0=0.002 * 8), 4)
    np.testing.assert_allclose(a.beta * 1.0, b.beta * 2.0, rtol=1e-10)


CASES = [
    PAPER,
    PhysicalParams(
        rho=0.5, length=1.0, EI=1.0, J0=0.002, m_p=5.0, J_p=0.0
    ),  # payload 10x link mass
    PhysicalParams(rho=0.5, length=1.0, EI=1.0, J0=0.002, m_p=5.0, J_p=0.05),
    PhysicalParams(rho=2.0, length=0.7, EI=30.0, J0=0.5, m_p=0.3, J_p=0.001, zeta=0.02),
]


@pytest.mark.parametrize("p", CASES)
def test_orthonormal_n20(p):
    md = compute_modes(p, 20)
    G = mass_gram(md, p)
    assert np.max(np.abs(G - np.eye(20))) < 1e-9


@pytest.mark.parametrize("p", CASES)
def test_boundary_conditions_hold(p):
    md = compute_modes(p, 20)
    L = p.length
    for i, b in enumerate(md.beta):
        c = md.coeffs[i]
        w2 = b**4 * p.EI / p.rho

        def d(order, x, b=b, c=c):
            return float(_basis(b, np.array([x]), L, order)[0] @ c)

        scale = b**3 * max(1.0, abs(d(0, L)))
        assert abs(d(0, 0.0)) < 1e-9
        assert abs(p.EI * d(2, 0.0) + p.J0 * w2 * d(1, 0.0)) < 1e-7 * scale * (1 + p.J0 * b)
        assert abs(p.EI * d(2, L) - p.J_p * w2 * d(1, L)) < 1e-7 * scale * (1 + p.J_p * b**2)
        assert abs(p.EI * d(3, L) + p.m_p * w2 * d(0, L)) < 1e-7 * scale * (1 + p.m_p * b)


@pytest.mark.parametrize("p", CASES)
def test_no_root_missed_or_duplicated(p):
    n = 20
    md = compute_modes(p, n)
    assert np.all(np.diff(md.beta) > 0.5 / p.length)  # distinct and increasing
    # A 10x finer grid finds exactly the same number of sign changes below the last root.
    grid = np.linspace(1e-3, md.beta[-1] + 0.5 * (md.beta[-1] - md.beta[-2]), 40000)
    f = np.linalg.det(_bc_matrices(grid, p))
    changes = int(np.sum(np.sign(f[1:]) * np.sign(f[:-1]) < 0))
    assert changes == n


def test_state_space_structure():
    md = compute_modes(PAPER, 2)
    ss = state_space(md)
    J = PAPER.total_inertia
    assert J == pytest.approx(0.002 + 0.5 / 3)
    assert ss.A.shape == (6, 6) and ss.B.shape == (6, 1) and ss.C.shape == (2, 6)
    np.testing.assert_allclose(ss.A[3:, :3], -np.diag([0.0, md.omega[0] ** 2, md.omega[1] ** 2]))
    np.testing.assert_allclose(
        ss.A[3:, 3:], -np.diag([0.0, 2 * 0.05 * md.omega[0], 2 * 0.05 * md.omega[1]])
    )
    np.testing.assert_allclose(ss.B[3:, 0], [1 / J, md.phi_prime_0[0], md.phi_prime_0[1]])
    np.testing.assert_allclose(
        ss.C[:, :3], [[1, *md.phi_prime_0], [1, *(md.phi_tip / PAPER.length)]]
    )
    np.testing.assert_allclose(ss.C[:, 3:], 0.0)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(rho=0.5, length=-1.0, EI=1.0), "length must be positive"),
        (dict(rho=0.0, length=1.0, EI=1.0), "rho must be positive"),
        (dict(rho=0.5, length=1.0, EI=float("nan")), "EI must be a number"),
        (dict(rho=0.5, length=1.0, EI=1.0, m_p=-1.0), "m_p must be non-negative"),
        (dict(rho=0.5, length=1.0, EI=1.0, zeta="x"), "zeta must be a number"),
    ],
)
def test_bad_physical_parameters(kwargs, match):
    with pytest.raises(ModelError, match=match):
        PhysicalParams(**kwargs)


@pytest.mark.parametrize("n", [0, -3, 2.5, True, 61])
def test_bad_mode_count(n):
    with pytest.raises(ModelError, match="number of modes n"):
        compute_modes(PAPER, n)


def test_bad_table():
    with pytest.raises(ModelError, match="same length"):
        modal_from_table([1.0, 2.0], [1.0], [1.0, 2.0], J=1.0, length=1.0, zeta=0.0)
    with pytest.raises(ModelError, match="omega must hold only finite"):
        modal_from_table([float("nan")], [1.0], [1.0], J=1.0, length=1.0, zeta=0.0)
    with pytest.raises(ModelError, match="omega must be positive"):
        modal_from_table([-1.0], [1.0], [1.0], J=1.0, length=1.0, zeta=0.0)

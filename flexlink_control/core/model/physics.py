"""The clamped-free link's modes from its physics: the characteristic equation's roots, the mode
shapes in a well-conditioned basis, their mass normalisation.
"""

from __future__ import annotations

import functools
import math

import numpy as np
from scipy import optimize

from flexlink_control.core.errors import ModelError
from flexlink_control.core.model.modal import ModalData, PhysicalParams

#: Number of Gauss-Legendre nodes used for the mass inner product.
_QUAD_NODES = 400


def _basis(b: float, x: np.ndarray, length: float, order: int) -> np.ndarray:
    """Derivative ``order`` of the basis functions at points x; shape (len(x), 4)."""
    x = np.asarray(x, dtype=float)
    s, c = np.sin(b * x), np.cos(b * x)
    e1, e2 = np.exp(-b * x), np.exp(b * (x - length))
    bo = b**order
    if order == 0:
        cols = (s, c, e1, e2)
    elif order == 1:
        cols = (c, -s, -e1, e2)
    elif order == 2:
        cols = (-s, -c, e1, e2)
    elif order == 3:
        cols = (-c, s, -e1, e2)
    else:  # pragma: no cover - internal use only
        raise ValueError(order)
    return bo * np.stack(cols, axis=-1)


def _bc_matrix(b: float, p: PhysicalParams) -> np.ndarray:
    """Row-normalised 4x4 boundary-condition matrix at spatial frequency b."""
    L = p.length
    b4 = b**4
    zero = np.zeros(1)
    end = np.full(1, L)
    r1 = _basis(b, zero, L, 0)[0]
    if math.isinf(p.J0):
        r2 = _basis(b, zero, L, 1)[0]  # clamped: phi'(0) = 0
    else:
        r2 = _basis(b, zero, L, 2)[0] + (p.J0 / p.rho) * b4 * _basis(b, zero, L, 1)[0]
    r3 = _basis(b, end, L, 2)[0] - (p.J_p / p.rho) * b4 * _basis(b, end, L, 1)[0]
    r4 = _basis(b, end, L, 3)[0] + (p.m_p / p.rho) * b4 * _basis(b, end, L, 0)[0]
    M = np.vstack([r1, r2, r3, r4])
    return M / np.max(np.abs(M), axis=1, keepdims=True)


def characteristic_determinant(beta: float, params: PhysicalParams) -> float:
    """Determinant of the row-normalised boundary-condition matrix.

    Its positive roots are the paper's beta_i (it differs from the printed
    characteristic equation by a positive factor only, so roots and sign
    changes coincide).

    Parameters
    ----------
    beta : float
        The wave number [1/m].
    params : PhysicalParams
        The beam and its hub and payload.
    """
    return float(np.linalg.det(_bc_matrix(float(beta), params)))


def _bc_matrices(b: np.ndarray, p: PhysicalParams) -> np.ndarray:
    """Vectorised :func:`_bc_matrix` for an array of spatial frequencies; shape (m, 4, 4)."""
    b = np.asarray(b, dtype=float)[:, None]
    L = p.length
    z = np.zeros_like(b)
    x_tip = np.full_like(b, L)

    def bas(x, order):
        s, c = np.sin(b * x), np.cos(b * x)
        e1, e2 = np.exp(-b * x), np.exp(b * (x - L))
        cols = {0: (s, c, e1, e2), 1: (c, -s, -e1, e2), 2: (-s, -c, e1, e2), 3: (-c, s, -e1, e2)}[
            order
        ]
        return b**order * np.concatenate(cols, axis=1)

    b4 = b**4
    r1 = bas(z, 0)
    r2 = bas(z, 1) if math.isinf(p.J0) else bas(z, 2) + (p.J0 / p.rho) * b4 * bas(z, 1)
    r3 = bas(x_tip, 2) - (p.J_p / p.rho) * b4 * bas(x_tip, 1)
    r4 = bas(x_tip, 3) + (p.m_p / p.rho) * b4 * bas(x_tip, 0)
    M = np.stack([r1, r2, r3, r4], axis=1)
    return M / np.max(np.abs(M), axis=2, keepdims=True)


def _roots(params: PhysicalParams, n: int) -> np.ndarray:
    """The first n positive roots: sign changes on a grid of step 0.01 / l, refined by Brent.

    Consecutive roots of this self-adjoint problem are about pi/l apart (at least pi/(2 l) in
    the cases of test_model.py: bare link, hub inertia, payload), so a grid more than 150 times
    finer cannot step over a pair of them.
    """
    L = params.length
    step = 0.01 / L
    roots: list[float] = []
    lo = 1e-3 / L
    chunk = 2000
    while len(roots) < n:
        grid = lo + step * np.arange(chunk + 1)
        f = np.linalg.det(_bc_matrices(grid, params))
        idx = np.flatnonzero(np.sign(f[1:]) * np.sign(f[:-1]) <= 0)
        for i in idx:
            if f[i] == 0.0:
                r = float(grid[i])
            elif f[i + 1] == 0.0:
                continue  # picked up as the left end of the next interval
            else:
                r = optimize.brentq(
                    characteristic_determinant,
                    grid[i],
                    grid[i + 1],
                    args=(params,),
                    xtol=1e-15,
                    rtol=1e-15,
                    maxiter=200,
                )
            roots.append(r)
            if len(roots) == n:
                break
        lo = float(grid[-1])
        if lo * L > 10.0 * (n + 2) * math.pi:
            raise ModelError(
                f"found only {len(roots)} of {n} roots of the characteristic equation; check the "
                "physical parameters"
            )
    return np.asarray(roots[:n])


def compute_modes(params: PhysicalParams, n: int) -> ModalData:
    """Natural frequencies and orthonormal mode shapes from physics.

    Parameters
    ----------
    params : PhysicalParams
    n : int
        Number of flexible modes, 1 <= n <= 60.

    Returns
    -------
    ModalData
        With ``phi_i'(0) > 0`` and the mass inner product
        ``int rho phi_i phi_j + J0 phi_i'(0) phi_j'(0) + m_p phi_i(l) phi_j(l)
        + J_p phi_i'(l) phi_j'(l) = delta_ij``.
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not 1 <= int(n) <= 60:
        raise ModelError(f"number of modes n must be an integer between 1 and 60; got {n!r}")
    n = int(n)
    if math.isinf(params.J0):
        raise ModelError(
            "J0 = inf (clamped root) has roots but no rigid-body model; use a finite J0 for a "
            "model"
        )
    betas = _roots(params, n)
    coeffs = np.empty((n, 4))
    for i, b in enumerate(betas):
        _, _, vt = np.linalg.svd(_bc_matrix(b, params))
        coeffs[i] = vt[-1]
    # Normalise with the mass inner product.
    coeffs = _normalise(coeffs, betas, params)
    L = params.length
    dphi0 = np.array(
        [_basis(b, np.zeros(1), L, 1)[0] @ c for b, c in zip(betas, coeffs, strict=True)]
    )
    phil = np.array(
        [_basis(b, np.full(1, L), L, 0)[0] @ c for b, c in zip(betas, coeffs, strict=True)]
    )
    omega = betas**2 * math.sqrt(params.EI / params.rho)
    return ModalData(
        omega=omega,
        phi_prime_0=dphi0,
        phi_tip=phil,
        J=params.total_inertia,
        length=L,
        zeta=params.zeta,
        beta=betas,
        source="physics",
        coeffs=coeffs,
    )


def mode_shape(modal: ModalData, i: int, x: np.ndarray, order: int = 0) -> np.ndarray:
    """Derivative ``order`` of the i-th (0-based) mode shape at points x."""
    if modal.coeffs is None or modal.beta is None:
        raise ModelError("mode shapes are only known for modes computed from physics")
    return _basis(modal.beta[i], x, modal.length, order) @ modal.coeffs[i]


def mass_gram(modal: ModalData, params: PhysicalParams) -> np.ndarray:
    """Gram matrix of the mass inner product of the computed mode shapes."""
    if modal.coeffs is None or modal.beta is None:
        raise ModelError("the Gram matrix needs modes computed from physics")
    return _gram(modal.coeffs, modal.beta, params)


@functools.lru_cache(maxsize=4)
def _gauss_legendre(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre nodes and weights on [-1, 1] (cached: a Monte Carlo solves modes per
    drawn plant, and the nodes cost half of it).
    """
    xg, wg = np.polynomial.legendre.leggauss(n)
    xg.setflags(write=False)
    wg.setflags(write=False)
    return xg, wg


def _gram(coeffs: np.ndarray, betas: np.ndarray, p: PhysicalParams) -> np.ndarray:
    L = p.length
    xg, wg = _gauss_legendre(_QUAD_NODES)
    x = 0.5 * L * (xg + 1.0)
    w = 0.5 * L * wg
    n = betas.size
    phi = np.empty((n, x.size))
    d0 = np.empty(n)
    pl = np.empty(n)
    dl = np.empty(n)
    for i, (b, c) in enumerate(zip(betas, coeffs, strict=True)):
        phi[i] = _basis(b, x, L, 0) @ c
        d0[i] = _basis(b, np.zeros(1), L, 1)[0] @ c
        pl[i] = _basis(b, np.full(1, L), L, 0)[0] @ c
        dl[i] = _basis(b, np.full(1, L), L, 1)[0] @ c
    return (
        p.rho * (phi * w) @ phi.T
        + p.J0 * np.outer(d0, d0)
        + p.m_p * np.outer(pl, pl)
        + p.J_p * np.outer(dl, dl)
    )


def _normalise(coeffs: np.ndarray, betas: np.ndarray, p: PhysicalParams) -> np.ndarray:
    g = np.diag(_gram(coeffs, betas, p))
    coeffs = coeffs / np.sqrt(g)[:, None]
    d0 = np.array(
        [_basis(b, np.zeros(1), p.length, 1)[0] @ c for b, c in zip(betas, coeffs, strict=True)]
    )
    return coeffs * np.where(d0 < 0.0, -1.0, 1.0)[:, None]

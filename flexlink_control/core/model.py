"""Assumed-modes model of a single-link flexible manipulator.

The link is an Euler-Bernoulli beam clamped to a hub of inertia ``J0`` and
carrying a payload of mass ``m_p`` and inertia ``J_p`` at its tip.  Its
eigenfunctions satisfy ``phi'''' = beta^4 phi`` with ``omega^2 = beta^4 EI/rho``
and the boundary conditions of Sharma & Janardhanan (the seed paper, eq. 2 and
its characteristic equation):

* ``phi(0) = 0``
* ``EI phi''(0) + J0 omega^2 phi'(0) = 0``
* ``EI phi''(l) - J_p omega^2 phi'(l) = 0``
* ``EI phi'''(l) + m_p omega^2 phi(l) = 0``

The mode shapes are written in the well-conditioned basis
``sin(bx), cos(bx), exp(-bx), exp(b(x-l))`` so that modes up to n = 20 and
beyond are computed without the catastrophic cancellation of
``sinh``/``cosh``.  The roots are bracketed by sign changes of the
row-normalised boundary-condition determinant on a fine grid and refined with
Brent's method; the count is checked against the number requested.

Nothing in this module imports ROS.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
from scipy import linalg, optimize

from flexlink_control.core.actuator import TORQUE, Actuator
from flexlink_control.core.errors import ModelError
from flexlink_control.core.validation import check_finite_array, check_nonnegative, check_positive

__all__ = [
    "PhysicalParams",
    "ModalData",
    "StateSpace",
    "characteristic_determinant",
    "compute_modes",
    "modal_from_table",
    "state_space",
    "root_strain_row",
    "TIP_SENSORS",
    "tip_sensor",
]

#: What the model's second output can measure (``ModalData.tip_sensor``; a deflection sensor's
#: alpha is read as the tip angle theta_c + alpha, so it is ``angle`` here).
TIP_SENSORS = ("angle", "root_strain", "tip_acceleration")

#: Number of Gauss-Legendre nodes used for the mass inner product.
_QUAD_NODES = 400


@dataclass(frozen=True)
class PhysicalParams:
    """Physical parameters of the link (SI units).

    Parameters
    ----------
    rho : float
        Linear mass density [kg/m], > 0.
    length : float
        Link length l [m], > 0.
    EI : float
        Flexural rigidity [N m^2], > 0.
    J0 : float
        Hub inertia [kg m^2], >= 0 (``inf`` gives a clamped root).
    m_p : float
        Payload mass [kg], >= 0.
    J_p : float
        Payload inertia [kg m^2], >= 0.
    zeta : float
        Modal damping ratio [-], >= 0.
    """

    rho: float
    length: float
    EI: float
    J0: float = 0.0
    m_p: float = 0.0
    J_p: float = 0.0
    zeta: float = 0.0

    def __post_init__(self) -> None:
        """Check the modal data (ModelError)."""
        check_positive("rho", self.rho)
        check_positive("length", self.length)
        check_positive("EI", self.EI)
        check_nonnegative("J0", self.J0, allow_inf=True)
        check_nonnegative("m_p", self.m_p)
        check_nonnegative("J_p", self.J_p)
        check_nonnegative("zeta", self.zeta)

    @property
    def total_inertia(self) -> float:
        """J = J0 + rho l^3 / 3 + J_p + m_p l^2 (the paper's eq. 1b)."""
        return self.J0 + self.rho * self.length**3 / 3.0 + self.J_p + self.m_p * self.length**2


@dataclass(frozen=True)
class ModalData:
    """Modal description used by the state-space model.

    Attributes
    ----------
    omega : ndarray, shape (n,)
        Natural frequencies [rad/s], increasing.
    phi_prime_0 : ndarray, shape (n,)
        Mode-shape slopes at the hub phi_i'(0) [1/(m sqrt(kg))].
    phi_tip : ndarray, shape (n,)
        Mode-shape values at the tip phi_i(l).
    J : float
        Total inertia [kg m^2].
    length : float
        Link length [m] (the tip angle is theta + sum phi_i(l) p_i / l).
    zeta : float or ndarray, shape (n,)
        Modal damping ratio: one for every mode, or one per mode.
    beta : ndarray or None
        Spatial frequencies [1/m] when computed from physics.
    source : str
        ``"physics"`` or ``"table"``.
    actuator : Actuator
        What the command drives (:mod:`flexlink_control.core.actuator`): the hub torque, or a DC
        motor's voltage (its gain and back-EMF damping enter :func:`state_space`).
    tip_sensor : {"angle", "root_strain", "tip_acceleration"}
        What the model's second output measures: the tip angle, a strain gauge at the root
        (:func:`root_strain_row`), or a tip accelerometer's tangential acceleration l theta_t''
        [m/s^2] (with the command's feedthrough, :attr:`StateSpace.feedthrough`);
        :attr:`StateSpace.tip_row` is the tip angle either way.
    """

    omega: np.ndarray
    phi_prime_0: np.ndarray
    phi_tip: np.ndarray
    J: float
    length: float
    zeta: float | np.ndarray
    beta: np.ndarray | None = None
    source: str = "table"
    coeffs: np.ndarray | None = field(default=None, repr=False)
    actuator: Actuator = TORQUE
    tip_sensor: str = "angle"

    @property
    def nmodes(self) -> int:
        """Number of flexible modes."""
        return int(self.omega.size)

    @property
    def J_command(self) -> float:
        """J / b: the rigid inertia per command unit (J for a torque actuator), so that the
        rigid time-optimal move of ``theta`` at the limit ``u_max`` takes 2 sqrt(theta
        J_command / u_max) (a DC motor's back-EMF only lengthens it).
        """
        return self.J / self.actuator.gain

    def truncated(self, n: int) -> "ModalData":
        """The first ``n`` modes.

        Parameters
        ----------
        n : int
            Modes kept (1..nmodes).
        """
        if not 1 <= n <= self.nmodes:
            raise ModelError(
                f"number of modes must be between 1 and {self.nmodes} for this modal source; got "
                f"{n}"
            )
        return ModalData(
            omega=self.omega[:n].copy(),
            phi_prime_0=self.phi_prime_0[:n].copy(),
            phi_tip=self.phi_tip[:n].copy(),
            J=self.J,
            length=self.length,
            zeta=self.zeta[:n].copy() if np.ndim(self.zeta) else self.zeta,
            beta=None if self.beta is None else self.beta[:n].copy(),
            source=self.source,
            coeffs=None if self.coeffs is None else self.coeffs[:n].copy(),
            actuator=self.actuator,
            tip_sensor=self.tip_sensor,
        )

    def with_frequency_scale(self, scale: float) -> "ModalData":
        """A copy with every omega multiplied by ``scale`` (robustness studies).

        Parameters
        ----------
        scale : float
            The factor (> 0).
        """
        check_positive("frequency scale", scale)
        return ModalData(
            omega=self.omega * scale,
            phi_prime_0=self.phi_prime_0.copy(),
            phi_tip=self.phi_tip.copy(),
            J=self.J,
            length=self.length,
            zeta=self.zeta,
            beta=self.beta,
            source=self.source,
            actuator=self.actuator,
            tip_sensor=self.tip_sensor,
        )


@dataclass(frozen=True)
class StateSpace:
    """Continuous-time model x' = A x + B u, y = C x.

    State ``x = [theta, p_1..p_n, theta_dot, p_1_dot..p_n_dot]``, input the command (the hub
    torque [N m], or a DC motor's voltage [V]), output ``y = [theta_c, theta_t]`` [rad].
    ``gain`` is the actuator's torque per command unit (1 for a torque).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    gain: float = 1.0
    #: the tip angle's row when C's second row measures something else (a root strain, a tip
    #: accelerometer); None: C[1] is the tip angle
    tip: np.ndarray | None = None
    #: a tip accelerometer's lever l (its channel l theta_t'' = l t (A x + B u): C[1] = l t A,
    #: the command's feedthrough l t B); 0: no accelerometer
    accel: float = 0.0

    @property
    def feedthrough(self) -> float:
        """D of the tip channel, y_t = C[1] x + D u: l t' B for an accelerometer (t' the tip
        angle's row moved onto the velocities), else 0.
        """
        return float(self.accel * (self.tip_rate_row() @ self.B[:, 0])) if self.accel else 0.0

    def tip_rate_row(self) -> np.ndarray:
        """The row with theta_t' = row x (the tip angle's row moved onto the velocities)."""
        return self._rate_row(self.tip_row)

    def _rate_row(self, row: np.ndarray) -> np.ndarray:
        """An angle's row (acting on the positions) moved onto the velocities: its rate's."""
        nq = self.nmodes + 1
        r = np.zeros(self.nstates)
        r[nq : 2 * nq] = row[:nq]
        return r

    def _accel_row(self, A: np.ndarray) -> np.ndarray:
        """An accelerometer's row l t' A for the dynamics A (the feedthrough is l t' B)."""
        return self.accel * (self.tip_rate_row() @ A)

    @property
    def tip_row(self) -> np.ndarray:
        """The row t with theta_t = t x (the true tip angle, whatever the tip channel is)."""
        return self.C[1] if self.tip is None else self.tip

    @property
    def nstates(self) -> int:
        """Number of states (2 nmodes + 2)."""
        return int(self.A.shape[0])

    @property
    def nmodes(self) -> int:
        """Number of flexible modes."""
        return (self.nstates - 2) // 2  # (an augmented model's extra state is not a mode)

    def with_input_disturbance(self) -> "StateSpace":
        """The model augmented with a constant disturbance d on the input (d' = 0):
        state [x; d], ``x' = A x + B (u + d)``, the same outputs.
        """
        nx = self.nstates
        A = np.zeros((nx + 1, nx + 1))
        A[:nx, :nx] = self.A
        A[:nx, nx:] = self.B
        B = np.vstack([self.B, np.zeros((1, self.B.shape[1]))])
        C = np.hstack([self.C, np.zeros((self.C.shape[0], 1))])
        tip = None if self.tip is None else np.append(self.tip, 0.0)
        if self.accel:  # the disturbance accelerates the tip as the command does
            C[1, nx] = self.feedthrough
        return StateSpace(A=A, B=B, C=C, gain=self.gain, tip=tip, accel=self.accel)

    def hub_velocity_row(self) -> np.ndarray:
        """The row c with theta_c' = c x (the hub angle's rate: its output row shifted onto the
        velocities).
        """
        return self._rate_row(self.C[0])

    def with_hub_damping(self, c: float) -> "StateSpace":
        """The model with viscous hub friction ``-c theta_c'`` added to the torque [N m s/rad]
        (a torque: B / gain is the input of a unit torque).

        Parameters
        ----------
        c : float
            The damping [N m s/rad].
        """
        if c == 0.0:
            return self
        A = self.A - (c / self.gain) * np.outer(self.B[:, 0], self.hub_velocity_row())
        C = self.C
        if self.accel:  # the accelerometer reads the damped model's acceleration
            C = C.copy()
            C[1] = self._accel_row(A)
        return StateSpace(A=A, B=self.B, C=C, gain=self.gain, tip=self.tip, accel=self.accel)

    def discretize(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """(Ad, Bd): exact zero-order hold at period ``dt`` (as python-control's
        ``StateSpace.sample(dt, 'zoh')``).

        Parameters
        ----------
        dt : float
            The period [s].
        """
        return zoh(self.A, self.B, dt)


def zoh(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order hold of x' = A x + B u over ``dt``: the matrix exponential of
    [[A, B], [0, 0]] dt.
    """
    check_positive("dt", dt)
    nx, nu = B.shape
    M = np.zeros((nx + nu, nx + nu))
    M[:nx, :nx] = A
    M[:nx, nx:] = B
    E = linalg.expm(M * dt)
    return E[:nx, :nx], E[:nx, nx:]


# ----------------------------------------------------------------------------
# Boundary-value problem
# ----------------------------------------------------------------------------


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


def modal_from_table(
    omega: Sequence[float],
    phi_prime_0: Sequence[float],
    phi_tip: Sequence[float],
    *,
    J: float,
    length: float,
    zeta: float,
) -> ModalData:
    """Modal data given as a table (for instance the paper's Table 1).

    Parameters
    ----------
    omega : sequence of float
        The modes' frequencies [rad/s].
    phi_prime_0 : sequence of float
        The mode shapes' slopes at the hub.
    phi_tip : sequence of float
        The mode shapes' values at the tip [m].
    J : float
        The arm's inertia about the hub [kg m^2].
    length : float
        The link's length [m].
    zeta : float
        The modes' damping ratio (one for all).
    """
    om = check_finite_array("omega", omega, ndim=1)
    d0 = check_finite_array("phi_prime_0", phi_prime_0, ndim=1)
    pl = check_finite_array("phi_tip", phi_tip, ndim=1)
    if om.size < 1:
        raise ModelError("omega must hold at least one natural frequency")
    if not (om.size == d0.size == pl.size):
        raise ModelError(
            f"omega, phi_prime_0 and phi_tip must have the same length; got {om.size}, {d0.size} "
            f"and {pl.size}"
        )
    if np.any(om <= 0.0):
        raise ModelError(f"omega must be positive; got {om.tolist()}")
    check_positive("J", J)
    check_positive("length", length)
    check_nonnegative("zeta", zeta)
    return ModalData(
        omega=om, phi_prime_0=d0, phi_tip=pl, J=float(J), length=float(length), zeta=float(zeta)
    )


def state_space(modal: ModalData, n: int | None = None) -> StateSpace:
    """The paper's state-space model (eq. 8-10) with the first n modes, driven through the
    modal data's actuator: a DC motor scales B by its gain and adds its back-EMF damping; an
    actuator's own viscous damping (``actuator.viscous``) is added for either kind.

    Parameters
    ----------
    modal : ModalData
        The modes.
    n : int, optional
        Modes in the model (default: all).
    """
    m = modal if n is None else modal.truncated(n)
    k = m.nmodes
    nq = k + 1
    Om = m.omega
    Minv = np.concatenate(([1.0 / m.J], np.ones(k)))
    Kd = np.concatenate(([0.0], Om**2))
    Dd = np.concatenate(([0.0], 2.0 * m.zeta * Om))
    A = np.zeros((2 * nq, 2 * nq))
    A[:nq, nq:] = np.eye(nq)
    A[nq:, :nq] = -np.diag(Minv * Kd)
    A[nq:, nq:] = -np.diag(Minv * Dd)
    B = np.zeros((2 * nq, 1))
    B[nq:, 0] = Minv * np.concatenate(([1.0], m.phi_prime_0))
    C = np.zeros((2, 2 * nq))
    C[0, 0] = 1.0
    C[0, 1:nq] = m.phi_prime_0
    C[1, 0] = 1.0
    C[1, 1:nq] = m.phi_tip / m.length
    tip = None
    if m.tip_sensor == "root_strain":  # the tip channel measures the root strain
        tip = C[1].copy()
        C[1] = 0.0
        C[1, 1:nq] = root_strain_row(m)
    ss = StateSpace(A=A, B=B, C=C, tip=tip)
    act = m.actuator
    ss = ss.with_hub_damping(act.damping)
    if act.motor:
        ss = StateSpace(A=ss.A, B=ss.B * act.gain, C=ss.C, gain=act.gain, tip=ss.tip)
    if m.tip_sensor == "tip_acceleration":  # l theta_t'' = l t' (A x + B u), A, B as driven
        t = ss.C[1].copy()
        ss = StateSpace(A=ss.A, B=ss.B, C=ss.C.copy(), gain=ss.gain, tip=t, accel=m.length)
        ss.C[1] = ss._accel_row(ss.A)
    return ss


def tip_sensor(tip_signal: str) -> str:
    """The model's tip output for a node's ``tip_signal``: itself when the model measures it
    (:data:`TIP_SENSORS`), else the tip angle (a deflection is read as theta_c + alpha).

    Parameters
    ----------
    tip_signal : str
        A node's joints.tip_signal.
    """
    return tip_signal if tip_signal in TIP_SENSORS else "angle"


def root_strain_row(m: "ModalData") -> np.ndarray:
    """The tip channel of a strain gauge at the root, per modal coordinate: s = sum_i c_i p_i.

    The strain at the hub is proportional to the curvature w''(0) = sum_i phi_i''(0) p_i, and the
    hub's boundary condition EI phi_i''(0) = -J0 omega_i^2 phi_i'(0) gives c_i proportional to
    omega_i^2 phi_i'(0) for any modal source. The gain calibrates the gauge to an angle, as
    Quanser calibrates its strain gauge: the first mode reads as its deflection alpha = theta_t -
    theta_c (c_1 = phi_1(l) / l - phi_1'(0)); a higher mode, with more curvature at the root per
    unit deflection, reads larger than its alpha.

    Parameters
    ----------
    m : ModalData
        The modes.
    """
    w2d = m.omega**2 * m.phi_prime_0
    alpha_1 = m.phi_tip[0] / m.length - m.phi_prime_0[0]
    return w2d * (alpha_1 / w2d[0])

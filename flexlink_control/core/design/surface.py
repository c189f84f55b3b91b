"""The sliding surface sigma = Gamma (x - x_d) and the functional matrix F it defines.

Regular form after Edwards and Spurgeon, "Sliding Mode Control: Theory and Applications",
1998, ch. 3.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from scipy import signal

from flexlink_control.core.errors import DesignError
from flexlink_control.core.validation import check_matrix, check_nonnegative, check_positive

__all__ = [
    "SlidingSurface",
    "functional_matrix",
    "disturbance_functional",
    "surface_from_poles",
    "optimal_surface",
    "auto_surface_speed",
    "sliding_poles",
]


@dataclass(frozen=True)
class SlidingSurface:
    """sigma = Gamma (x - x_d) with gains k1 > 0 (linear) and k2 >= 0 (switching)."""

    Gamma: np.ndarray
    k1: float
    k2: float

    @staticmethod
    def make(Gamma: Sequence[float], k1: float, k2: float, B: np.ndarray) -> "SlidingSurface":
        """A surface from Gamma (a sequence), k1, k2, checked against the input matrix B.

        Parameters
        ----------
        Gamma : sequence of float
            The surface's row.
        k1, k2 : float
            The reaching law's gains (k1 > 0, k2 >= 0).
        B : ndarray
            The input matrix (Gamma B must not vanish).
        """
        nx = B.shape[0]
        G = check_matrix("surface.gamma", Gamma, (1, nx), exc=DesignError)
        k1 = check_positive("surface.k1", k1, exc=DesignError)
        k2 = check_nonnegative("surface.k2", k2, exc=DesignError)
        gb = float((G @ B).item())
        if abs(gb) < 1e-9 * max(1.0, float(np.linalg.norm(G)) * float(np.linalg.norm(B))):
            raise DesignError(
                f"surface.gamma gives Gamma B = {gb:.3g}: the sliding surface must satisfy Gamma "
                "B != 0"
            )
        return SlidingSurface(Gamma=G, k1=k1, k2=k2)

    def GB(self, B: np.ndarray) -> float:
        """Gamma B for the input matrix ``B`` (nonzero for a valid surface).

        Parameters
        ----------
        B : ndarray
            The input matrix.
        """
        return float((self.Gamma @ B).item())


def functional_matrix(A: np.ndarray, B: np.ndarray, surface: SlidingSurface) -> np.ndarray:
    """F = [-(Gamma B)^-1 (Gamma A + k1 Gamma); Gamma], shape (2, nstates).

    Parameters
    ----------
    A, B : ndarray
        The design model's state and input matrices.
    surface : SlidingSurface
        The surface.
    """
    G = surface.Gamma
    F1 = -(G @ A + surface.k1 * G) / surface.GB(B)
    return np.vstack([F1, G])


def disturbance_functional(F: np.ndarray) -> np.ndarray:
    """F for the model augmented with an input disturbance d: ``[F1 -1; Gamma 0]``.

    With ``x' = A x + B (u + d)`` the equivalent control is ``F1 x - d``: an observer of this
    functional hands the law the disturbance to cancel (a matched disturbance is rejected).

    Parameters
    ----------
    F : ndarray
        The functional matrix of the model without the disturbance.
    """
    return np.hstack([F, np.array([[-1.0], [0.0]])])


def surface_from_poles(
    A: np.ndarray, B: np.ndarray, poles: Sequence[complex], k1: float, k2: float
) -> SlidingSurface:
    """Sliding surface whose sliding-mode dynamics have the given poles (regular form).

    With an orthogonal ``Tr`` such that ``Tr B = [0; b2]`` the state splits into
    ``z1`` (nstates - 1) and ``z2`` (1).  On ``sigma = 0`` with
    ``sigma = S2 (K z1 + z2)`` the reduced dynamics are ``z1' = (A11 - A12 K) z1``,
    so ``K`` places the ``nstates - 1`` poles, and ``Gamma = [K 1] Tr`` scaled
    to ``Gamma B = 1``.  Closed-loop eigenvalues of ``A + B F1`` are the poles
    and ``-k1``.

    Parameters
    ----------
    A, B : ndarray
        The design model's state and input matrices.
    poles : sequence of complex
        The sliding motion's poles (nstates - 1 of them).
    k1, k2 : float
        The reaching law's gains.
    """
    nx = A.shape[0]
    p = np.asarray(poles, dtype=complex)
    if p.size != nx - 1:
        raise DesignError(
            f"surface.poles must hold {nx - 1} poles for a model with {nx} states; got {p.size}"
        )
    if not np.all(np.isfinite(p)) or np.any(p.real >= 0.0):
        raise DesignError(f"surface.poles must all have negative real parts; got {p.tolist()}")
    # Orthogonal transform bringing B to [0 ... 0 b2].
    Q, _ = np.linalg.qr(np.hstack([B, np.eye(nx)]))
    Tr = np.roll(Q.T, -1, axis=0)  # last row is along B
    Ar = Tr @ A @ Tr.T
    A11, A12 = Ar[:-1, :-1], Ar[:-1, -1:]
    try:
        K = signal.place_poles(A11, A12, p).gain_matrix
    except (ValueError, np.linalg.LinAlgError) as exc:
        raise DesignError(f"surface.poles cannot be placed: {exc}") from None
    Gamma = np.hstack([K, np.ones((1, 1))]) @ Tr
    Gamma = Gamma / float((Gamma @ B).item())
    return SlidingSurface.make(Gamma, k1, k2, B)


def auto_surface_speed(J: float, u_max: float, move: float, speed: float) -> float:
    """The rate lambda = speed / T_rigid, T_rigid = 2 sqrt(move J / u_max): the rigid time-optimal
    time of ``move`` rad at torque ``u_max`` sets the surface's time scale.

    Parameters
    ----------
    J : float
        The arm's rigid inertia [kg m^2].
    u_max : float
        The command limit.
    move : float
        The move [rad].
    speed : float
        The factor on 1 / T_rigid.
    """
    return speed / (2.0 * math.sqrt(move * J / u_max))


def optimal_surface(
    A: np.ndarray, B: np.ndarray, C: np.ndarray, lam: float, k1: float, k2: float
) -> SlidingSurface:
    """The sliding surface that minimises a quadratic cost of the sliding motion.

    Utkin and Young, 1978: in regular form z = [z1; z2] (``z2`` along B) the sliding motion is z1'
    = A11 z1 + A12 z2 with z2 = -K z1 on sigma = 0, an LQR problem for K with z2 as its input
    (python-control's ``lqr`` with the cross term). The cost, all in rad^2 of the tip:

        integral of  theta_t^2 + theta_t'^2 / lam^2 + sum_i (q_i^2 + q_i'^2 / omega_i^2)

    with q_i = phi_i(l) p_i / l the tip angle of mode i: the tip converges at about ``lam`` and
    every mode's tip motion and energy is penalised alike, whatever the arm's units. Gamma =
    [K 1] Tr, scaled to Gamma B = 1.

    Parameters
    ----------
    A, B : ndarray
        The design model's state and input matrices.
    C : ndarray
        The output matrix (its tip row weighs the cost).
    lam : float
        The cost's rate weight 1 / lam^2 [1/s].
    k1, k2 : float
        The reaching law's gains.
    """
    import control  # python-control's LQR (continuous Riccati equation), not written here

    nx = A.shape[0]
    nq = nx // 2
    n = nq - 1
    ct = C[1]
    ctv = np.zeros(nx)
    ctv[nq:] = ct[:nq]
    Q = np.outer(ct, ct) + np.outer(ctv, ctv) / lam**2
    omega2 = -np.diag(A[nq:, :nq])[1:]
    for i in range(n):
        ci = np.zeros(nx)
        ci[1 + i] = ct[1 + i]
        cv = np.zeros(nx)
        cv[nq + 1 + i] = ct[1 + i]
        Q += np.outer(ci, ci) + np.outer(cv, cv) / omega2[i]
    Qf, _ = np.linalg.qr(np.hstack([B, np.eye(nx)]))
    Tr = np.roll(Qf.T, -1, axis=0)  # last row is along B
    Ar = Tr @ A @ Tr.T
    Qr = Tr @ Q @ Tr.T
    Qr = 0.5 * (Qr + Qr.T)
    try:
        K, _, _ = control.lqr(Ar[:-1, :-1], Ar[:-1, -1:], Qr[:-1, :-1], Qr[-1:, -1:], Qr[:-1, -1:])
    except Exception as exc:  # noqa: BLE001 - python-control raises several kinds
        raise DesignError(
            f"surface.mode auto: the optimal surface has no solution ({exc})"
        ) from None
    Gamma = np.hstack([np.asarray(K), np.ones((1, 1))]) @ Tr
    Gamma = Gamma / float((Gamma @ B).item())
    return SlidingSurface.make(Gamma, k1, k2, B)


def sliding_poles(A: np.ndarray, B: np.ndarray, surface: SlidingSurface) -> np.ndarray:
    """Eigenvalues of the ideal closed loop A + B F1 without -k1 (sorted by real part).

    Parameters
    ----------
    A, B : ndarray
        The design model's state and input matrices.
    surface : SlidingSurface
        The surface.
    """
    F = functional_matrix(A, B, surface)
    ev = np.linalg.eigvals(A + B @ F[:1])
    i = int(np.argmin(np.abs(ev + surface.k1)))
    ev = np.delete(ev, i)
    return ev[np.argsort(-ev.real)]

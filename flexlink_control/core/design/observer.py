"""The functional observer of theorem 1: its matrices, their completion from the free
parameters (N, L), the residuals of the five conditions, and the observer's start.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import linalg

from flexlink_control.core.errors import DesignError
from flexlink_control.core.validation import check_matrix

__all__ = [
    "RESIDUAL_TOL",
    "FunctionalObserver",
    "Verification",
    "verify_observer",
    "observer_from_free",
    "rest_state_map",
]

#: Relative tolerance of the theorem's equality conditions.
RESIDUAL_TOL = 1e-9


@dataclass(frozen=True)
class FunctionalObserver:
    """eta_{k+1} = N eta_k + L y_k + H u_k,  g_hat_k = G y_k + D eta_k  (discrete, period dt).

    ``dt = None`` marks a continuous-time observer (as printed in the paper).
    """

    N: np.ndarray
    L: np.ndarray
    H: np.ndarray
    G: np.ndarray
    D: np.ndarray
    T: np.ndarray
    dt: float | None

    @property
    def order(self) -> int:
        """The observer's order v."""
        return int(self.N.shape[0])


@dataclass(frozen=True)
class Verification:
    """Residuals of the theorem's conditions and stability figures of one design."""

    order: int
    n_stability: float  # spectral radius of N (discrete) or max real part (continuous)
    sylvester: float  # ||T A - N T - L C|| relative
    input: float  # ||H - T B|| relative
    output: float  # ||F - G C - D T|| relative
    rank_F_minus_GC: int
    cond_CT: float
    discrete: bool

    def failures(self, tol: float = RESIDUAL_TOL) -> list[str]:
        """The theorem's conditions that fail at tolerance ``tol``, one message each.

        Parameters
        ----------
        tol : float
            The largest relative residual accepted.
        """
        out = []
        if self.discrete and not self.n_stability < 1.0:
            out.append(
                f"condition 1 (N Schur) fails: spectral radius of N is {self.n_stability:.6g} >= 1"
            )
        if not self.discrete and not self.n_stability < 0.0:
            out.append(
                "condition 1 (N Hurwitz) fails: max real part of eig(N) is "
                f"{self.n_stability:.6g} >= 0"
            )
        if not self.sylvester <= tol:
            out.append(
                f"condition 2 (T A - N T - L C = 0) fails: relative residual {self.sylvester:.3g}"
            )
        if not self.input <= tol:
            out.append(f"condition 3 (H = T B) fails: relative residual {self.input:.3g}")
        if not self.output <= tol:
            out.append(f"condition 4 (F = G C + D T) fails: relative residual {self.output:.3g}")
        if self.order < self.rank_F_minus_GC:
            out.append(
                f"condition 5 (v >= rank(F - G C)) fails: v = {self.order} < "
                f"{self.rank_F_minus_GC}"
            )
        return out

    def as_dict(self) -> dict:
        """The residuals and figures by name, for JSON."""
        d = {
            "order": self.order,
            "condition_1_N_"
            + ("spectral_radius" if self.discrete else "max_real_eig"): self.n_stability,
            "condition_2_sylvester_residual": self.sylvester,
            "condition_3_input_residual": self.input,
            "condition_4_output_residual": self.output,
            "condition_5_rank_F_minus_GC": self.rank_F_minus_GC,
            "cond_C_T": self.cond_CT,
        }
        return d


def _rel(res: np.ndarray, *terms: np.ndarray) -> float:
    scale = sum(float(np.linalg.norm(t)) for t in terms)
    r = float(np.linalg.norm(res))
    return r / scale if scale > 0 else r


def verify_observer(
    obs: FunctionalObserver, A: np.ndarray, B: np.ndarray, C: np.ndarray, F: np.ndarray
) -> Verification:
    """Residuals of the five conditions; A, B continuous or ZOH matrices to match ``obs.dt``.

    Parameters
    ----------
    obs : FunctionalObserver
        The observer.
    A, B : ndarray
        The plant's state and input matrices (continuous, or ZOH ones for a discrete observer).
    C : ndarray
        The output matrix.
    F : ndarray
        The functional the observer estimates.
    """
    N, L, H, G, D, T = obs.N, obs.L, obs.H, obs.G, obs.D, obs.T
    ev = np.linalg.eigvals(N)
    stab = float(np.max(np.abs(ev))) if obs.dt is not None else float(np.max(ev.real))
    FGC = F - G @ C
    s = np.linalg.svd(FGC, compute_uv=False)
    rank = int(np.sum(s > 1e-9 * max(1.0, float(np.linalg.norm(F)))))
    CT = np.vstack([C, T])
    sv = np.linalg.svd(CT, compute_uv=False)
    cond = float(sv[0] / sv[-1]) if sv[-1] > 0 else math.inf
    return Verification(
        order=obs.order,
        n_stability=stab,
        sylvester=_rel(T @ A - N @ T - L @ C, T @ A, N @ T, L @ C),
        input=_rel(H - T @ B, H, T @ B),
        output=_rel(F - G @ C - D @ T, F, G @ C, D @ T),
        rank_F_minus_GC=rank,
        cond_CT=cond,
        discrete=obs.dt is not None,
    )


def observer_from_free(
    Ad: np.ndarray,
    Bd: np.ndarray,
    C: np.ndarray,
    F: np.ndarray,
    N: np.ndarray,
    L: np.ndarray,
    dt: float,
) -> FunctionalObserver:
    """Complete a discrete observer from its free parameters N (v x v) and L (v x p).

    Parameters
    ----------
    Ad, Bd : ndarray
        The plant's ZOH state and input matrices.
    C : ndarray
        The output matrix.
    F : ndarray
        The functional to estimate.
    N : ndarray
        The observer's dynamics (v x v, Schur stable).
    L : ndarray
        The observer's output gain (v x p).
    dt : float
        The period [s].

    Raises
    ------
    DesignError
        If T is not unique (N and Ad share an eigenvalue) or F is not in the
        row space of [C; T] (condition 4 cannot hold).
    """
    v = N.shape[0]
    p = C.shape[0]
    N = check_matrix("observer.N", N, (v, v), exc=DesignError)
    L = check_matrix("observer.L", L, (v, p), exc=DesignError)
    evN = np.linalg.eigvals(N)
    evA = np.linalg.eigvals(Ad)
    gap = float(np.min(np.abs(evN[:, None] - evA[None, :])))
    if gap < 1e-9:
        raise DesignError(
            f"observer.N shares an eigenvalue with the plant (distance {gap:.2g}): T A - N T = L "
            "C has no unique solution"
        )
    T = linalg.solve_sylvester(-N, Ad, L @ C)
    CT = np.vstack([C, T])
    GD, *_ = np.linalg.lstsq(CT.T, F.T, rcond=None)
    GD = GD.T
    G, D = GD[:, :p], GD[:, p:]
    res = _rel(F - GD @ CT, F, GD @ CT)
    if not res <= RESIDUAL_TOL:
        raise DesignError(
            "condition 4 (F = G C + D T) cannot hold for this N and L: F is not in the row space "
            f"of [C; T] (relative residual {res:.3g})"
        )
    return FunctionalObserver(N=N, L=L, H=T @ Bd, G=G, D=D, T=T, dt=dt)


def rest_state_map(C: np.ndarray) -> np.ndarray:
    """Map a measurement y = [theta_c, y_t] to the state at rest with the least deflection.

    Of all states x = [theta, p, 0, 0] with C x = y, the one with the least sum p_i^2: with
    theta = y_c - c_1 . p eliminated (c_1, c_2 the rows of C over the modal coordinates, r the
    tip channel's weight of theta: 1 for a tip angle, 0 for a root strain), a = c_2 - r c_1,
    p = a (y_t - r y_c) / |a|^2. A link at rest and undeformed (y_c = y_t for a tip angle, a
    zero strain) is estimated exactly, which is what matters when the observer restarts after a
    watchdog trip. Shape (nstates, 2).

    Parameters
    ----------
    C : ndarray
        The output matrix (2 x (2 n + 2)).
    """
    nx = C.shape[1]
    nq = nx // 2
    c1, c2, r = C[0, 1:nq], C[1, 1:nq], float(C[1, 0])
    a = c2 - r * c1
    aa = float(a @ a)
    M = np.zeros((nx, 2))
    if aa > 0.0:
        M[1:nq, 0] = -r * a / aa
        M[1:nq, 1] = a / aa
    M[0, :] = np.array([1.0, 0.0]) - c1 @ M[1:nq, :]
    return M

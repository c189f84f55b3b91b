"""Does a functional observer of a given order exist? Darouach's exact test for order
rank F, and a search for the orders between it and nstates - outputs.

M. Darouach, "Existence and design of functional observers for linear systems", IEEE Trans.
Autom. Control 45(5), 2000, pp. 940-943.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import linalg

from flexlink_control.core.design.observer import RESIDUAL_TOL, _rel

__all__ = ["DarouachTest", "darouach_order_q", "smallest_feasible_order"]


@dataclass(frozen=True)
class DarouachTest:
    """Darouach's test for an observer of order ``order`` = rank F.

    ``feasible`` is None where the test does not settle it (N not unique);
    ``N_eigenvalues`` are those of the unique N when ``exact``.
    """

    order: int
    rank_condition_1: bool
    exact: bool
    N_eigenvalues: np.ndarray | None
    unstable_eigenvalues: np.ndarray
    feasible: bool | None


def darouach_order_q(
    A: np.ndarray, C: np.ndarray, F: np.ndarray, *, discrete: bool
) -> DarouachTest:
    """Darouach (2000) existence test for an observer of order q = rank F.

    Conditions: (i) rank [F A; C A; C; F] = rank [C A; C; F] and
    (ii) rank [s F - F A; C A; C] = rank [C A; C; F] for every s in the
    closed unstable region (Re s >= 0, or |s| >= 1 in discrete time).  When
    [C A; C; F] is square and invertible, (ii) can only fail at the
    eigenvalues of the unique N, which are returned.

    Parameters
    ----------
    A : ndarray
        The state matrix (continuous, or discrete with discrete).
    C : ndarray
        The output matrix.
    F : ndarray
        The functional to estimate.
    discrete : bool
        A discrete-time A (the unstable region is then |s| >= 1).
    """
    R = np.vstack([C @ A, C, F])
    rR = np.linalg.matrix_rank(R)
    r1 = bool(np.linalg.matrix_rank(np.vstack([F @ A, R])) == rR)
    order = int(np.linalg.matrix_rank(F))
    if R.shape[0] == R.shape[1] and rR == R.shape[0]:
        # Unique solution [Gk K N] [C A; C; F] = F A gives N (Darouach's eq. 10);
        # condition (ii) fails exactly at its unstable eigenvalues.
        X = np.linalg.solve(R.T, (F @ A).T).T
        N = X[:, 2 * C.shape[0] :]
        ev = np.linalg.eigvals(N)
        unstable = ev[np.abs(ev) >= 1.0] if discrete else ev[ev.real >= 0.0]
        return DarouachTest(order, r1, True, ev, unstable, bool(r1 and unstable.size == 0))
    # N is not unique; the rank test alone does not settle it here.
    return DarouachTest(order, r1, False, None, np.array([]), None)


def smallest_feasible_order(
    Ad: np.ndarray, C: np.ndarray, F: np.ndarray, *, tries: int = 200, seed: int = 0
) -> dict:
    """Smallest observer order v with a stable design, order by order.

    * v = rank F: the exact Darouach test;
    * rank F < v < nstates - outputs: a randomised search (N random Schur,
      L random) for F in the row space of [C; T]; a failure is evidence, not
      proof, and is reported as such;
    * v = nstates - outputs: feasible whenever [C; T] is invertible, checked
      with a random stable N.

    Parameters
    ----------
    Ad : ndarray
        The discrete state matrix.
    C : ndarray
        The output matrix.
    F : ndarray
        The functional to estimate.
    tries : int
        Random designs tried per order above rank F.
    seed : int
        Seed of the random search.
    """
    nx, p = Ad.shape[0], C.shape[0]
    q = int(np.linalg.matrix_rank(F))
    report: dict = {"orders": {}}
    d = darouach_order_q(Ad, C, F, discrete=True)
    report["orders"][q] = {
        "method": "Darouach 2000 rank conditions (exact)",
        "feasible": d.feasible,
        "unstable_N_eigenvalues": [complex(z) for z in d.unstable_eigenvalues],
    }
    if d.feasible:
        report["smallest"] = q
        return report
    rng = np.random.default_rng(seed)
    for v in range(q + 1, nx - p + 1):
        best = math.inf
        for _ in range(tries):
            z = rng.uniform(0.5, 0.99, v)
            N = np.diag(z)
            L = rng.standard_normal((v, p))
            try:
                T = linalg.solve_sylvester(-N, Ad, L @ C)
            except Exception:  # pragma: no cover
                continue
            CT = np.vstack([C, T])
            GD, *_ = np.linalg.lstsq(CT.T, F.T, rcond=None)
            best = min(best, _rel(F - GD.T @ CT, F, GD.T @ CT))
        ok = best <= RESIDUAL_TOL
        report["orders"][v] = {
            "method": "randomised search"
            if v < nx - p
            else "full-rank [C; T] (reduced-order bound)",
            "feasible": ok,
            "best_relative_residual": best,
        }
        if ok:
            report["smallest"] = v
            return report
    report["smallest"] = None
    return report

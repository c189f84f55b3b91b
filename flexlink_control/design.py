"""FO-SMC design: sliding surface, functional matrix F, functional observer.

Notation follows the seed paper (Sharma & Janardhanan, section III):

* sliding variable ``sigma = Gamma (x - x_d)``;
* ``F = [F1; F2]`` with ``F1 = -(Gamma B)^-1 (Gamma A + k1 Gamma)`` and ``F2 = Gamma``;
* functional observer ``eta' = N eta + L y + H u``, ``g_hat = G y + D eta``
  estimating ``g = F x`` when (theorem 1, after Darouach 2000)

  1. N is Hurwitz (Schur in discrete time),
  2. ``T A - N T - L C = 0``,
  3. ``H = T B``,
  4. ``F = G C + D T``,
  5. ``v >= rank(F - G C)``.

The observer runs in discrete time at the control rate: ``A`` and ``B`` in the
conditions are then the zero-order-hold matrices ``Ad = exp(A h)`` and
``Bd = int_0^h exp(A s) ds B``.  With ``N`` and ``L`` free, condition 2 is a
Sylvester equation for ``T``; condition 4 then fixes ``[G D] = F [C; T]^+``
and holds exactly when ``F`` lies in the row space of ``[C; T]`` -- always for
order ``v = nstates - outputs`` with ``[C; T]`` invertible.

References
----------
M. Darouach, "Existence and design of functional observers for linear
systems", IEEE Trans. Autom. Control 45(5), 2000, pp. 940-943.
C. Edwards and S. K. Spurgeon, "Sliding Mode Control: Theory and
Applications", Taylor & Francis, 1998 (regular form, ch. 3).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
from scipy import linalg, signal

from .errors import DesignError
from .validation import check_matrix, check_nonnegative, check_positive

__all__ = [
    "SlidingSurface",
    "FunctionalObserver",
    "Verification",
    "discretize",
    "functional_matrix",
    "surface_from_poles",
    "darouach_order_q",
    "observer_from_free",
    "verify_observer",
    "closed_loop_matrix",
    "spectral_radius",
    "gain_reduction_scan",
    "GAIN_GRID",
    "smallest_feasible_order",
    "rest_state_map",
    "composite_matrix",
    "sliding_poles",
]

#: Relative tolerance of the theorem's equality conditions.
RESIDUAL_TOL = 1e-9


@dataclass(frozen=True)
class SlidingSurface:
    """sigma = Gamma (x - x_d) with gains k1 > 0 (linear) and k2 >= 0 (switching)."""

    Gamma: np.ndarray
    k1: float
    k2: float

    @staticmethod
    def make(Gamma: Sequence[float], k1: float, k2: float, B: np.ndarray) -> "SlidingSurface":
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
        return float((self.Gamma @ B).item())


def discretize(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation (matrix exponential of the augmented matrix)."""
    check_positive("dt", dt, exc=DesignError)
    nx, nu = B.shape
    M = np.zeros((nx + nu, nx + nu))
    M[:nx, :nx] = A
    M[:nx, nx:] = B
    E = linalg.expm(M * dt)
    return E[:nx, :nx], E[:nx, nx:]


def functional_matrix(A: np.ndarray, B: np.ndarray, surface: SlidingSurface) -> np.ndarray:
    """F = [-(Gamma B)^-1 (Gamma A + k1 Gamma); Gamma], shape (2, nstates)."""
    G = surface.Gamma
    F1 = -(G @ A + surface.k1 * G) / surface.GB(B)
    return np.vstack([F1, G])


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


def sliding_poles(A: np.ndarray, B: np.ndarray, surface: SlidingSurface) -> np.ndarray:
    """Eigenvalues of the ideal closed loop A + B F1 without -k1 (sorted by real part)."""
    F = functional_matrix(A, B, surface)
    ev = np.linalg.eigvals(A + B @ F[:1])
    i = int(np.argmin(np.abs(ev + surface.k1)))
    ev = np.delete(ev, i)
    return ev[np.argsort(-ev.real)]


# ----------------------------------------------------------------------------
# Functional observer
# ----------------------------------------------------------------------------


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
    extra: dict = field(default_factory=dict)

    def failures(self, tol: float = RESIDUAL_TOL) -> list[str]:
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
        d.update(self.extra)
        return d


def _rel(res: np.ndarray, *terms: np.ndarray) -> float:
    scale = sum(float(np.linalg.norm(t)) for t in terms)
    r = float(np.linalg.norm(res))
    return r / scale if scale > 0 else r


def verify_observer(
    obs: FunctionalObserver, A: np.ndarray, B: np.ndarray, C: np.ndarray, F: np.ndarray
) -> Verification:
    """Residuals of the five conditions; A, B continuous or ZOH matrices to match ``obs.dt``."""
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


def darouach_order_q(A: np.ndarray, C: np.ndarray, F: np.ndarray, *, discrete: bool) -> dict:
    """Darouach (2000) existence test for an observer of order q = rank F.

    Conditions: (i) rank [F A; C A; C; F] = rank [C A; C; F] and
    (ii) rank [s F - F A; C A; C] = rank [C A; C; F] for every s in the
    closed unstable region (Re s >= 0, or |s| >= 1 in discrete time).  When
    [C A; C; F] is square and invertible, (ii) can only fail at the
    eigenvalues of the unique N, which are returned.
    """
    R = np.vstack([C @ A, C, F])
    rR = np.linalg.matrix_rank(R)
    r1 = np.linalg.matrix_rank(np.vstack([F @ A, R]))
    out: dict = {"order": int(np.linalg.matrix_rank(F)), "rank_condition_1": bool(r1 == rR)}
    if R.shape[0] == R.shape[1] and rR == R.shape[0]:
        # Unique solution [Gk K N] [C A; C; F] = F A gives N (Darouach's eq. 10);
        # condition (ii) fails exactly at its unstable eigenvalues.
        X = np.linalg.solve(R.T, (F @ A).T).T
        N = X[:, 2 * C.shape[0] :]
        ev = np.linalg.eigvals(N)
        unstable = ev[np.abs(ev) >= 1.0] if discrete else ev[ev.real >= 0.0]
        out.update(
            exact=True,
            N_eigenvalues=ev,
            unstable_eigenvalues=unstable,
            feasible=bool(out["rank_condition_1"] and unstable.size == 0),
        )
    else:
        # N is not unique; the rank test alone does not settle it here.
        out.update(
            exact=False, N_eigenvalues=None, unstable_eigenvalues=np.array([]), feasible=None
        )
    return out


def rest_state_map(C: np.ndarray) -> np.ndarray:
    """Map a measurement y = [theta_c, theta_t] to the state at rest with the least deflection.

    Of all states x = [theta, p, 0, 0] with C x = y, the one with the least sum p_i^2:
    with a = c_1 - c_2 (the rows of C over the modal coordinates),
    p = a (y_c - y_t) / |a|^2 and theta = y_c - c_1 . p.  A link at rest and
    undeformed (y_c = y_t) is estimated exactly, which is what matters when the
    observer restarts after a watchdog trip.  Shape (nstates, 2).
    """
    nx = C.shape[1]
    nq = nx // 2
    c1, c2 = C[0, 1:nq], C[1, 1:nq]
    a = c1 - c2
    aa = float(a @ a)
    M = np.zeros((nx, 2))
    if aa > 0.0:
        M[1:nq, 0] = a / aa
        M[1:nq, 1] = -a / aa
    M[0, :] = np.array([1.0, 0.0]) - c1 @ M[1:nq, :]
    return M


def closed_loop_matrix(
    obs: FunctionalObserver, Ad_t: np.ndarray, Bd_t: np.ndarray, C_t: np.ndarray, gain: float = 1.0
) -> np.ndarray:
    """Discrete closed loop of the observer-based controller and a (truth) plant.

    Linear part only (no switching term, no saturation): ``u = gain [1 0] g_hat``,
    the same torque applied to the plant and fed to the observer. ``gain < 1`` is
    what a saturated actuator does to the loop (see ``gain_reduction_scan``).
    """
    Ky = gain * (obs.G[:1] @ C_t)
    Ke = gain * obs.D[:1]
    top = np.hstack([Ad_t + Bd_t @ Ky, Bd_t @ Ke])
    bot = np.hstack([obs.L @ C_t + obs.H @ Ky, obs.N + obs.H @ Ke])
    return np.vstack([top, bot])


def spectral_radius(M: np.ndarray) -> float:
    return float(np.max(np.abs(np.linalg.eigvals(M))))


#: Loop-gain factors of the saturation scan: 0.02 .. 1, log-spaced (a linear command 50x the torque
#: limit maps to ~0.025).
GAIN_GRID = tuple(float(g) for g in np.logspace(math.log10(0.02), 0.0, 25))


def gain_reduction_scan(
    obs: FunctionalObserver,
    Ad_t: np.ndarray,
    Bd_t: np.ndarray,
    C_t: np.ndarray,
    gains: Sequence[float] = GAIN_GRID,
) -> dict:
    """Spectral radius of the closed loop with the control scaled by each factor in ``gains``.

    A saturation ``sat(u)`` acts on a large command like a gain between 0 and 1
    (its describing function). A loop stable at gain 1 but unstable for some
    smaller gain is *conditionally stable*: once the torque saturates it can lock
    into a saturated oscillation although its linearisation is stable. The
    full-state SMC with the paper's surface is stable for every gain in (0, 1];
    an observer-based loop need not be. Returns ``{"gains", "rho", "unstable_gains",
    "stable_down_to"}`` where ``stable_down_to`` is the smallest grid gain g such that
    the loop is stable for every grid gain in [g, 1] (None if unstable at 1).
    """
    gs = [float(g) for g in sorted(gains)]
    rho = [spectral_radius(closed_loop_matrix(obs, Ad_t, Bd_t, C_t, g)) for g in gs]
    low = None
    for g, r in zip(reversed(gs), reversed(rho)):
        if r >= 1.0:
            break
        low = g
    return {
        "gains": gs,
        "rho": rho,
        "unstable_gains": [g for g, r in zip(gs, rho) if r >= 1.0],
        "stable_down_to": low,
    }


def composite_matrix(
    A: np.ndarray, B: np.ndarray, F: np.ndarray, obs: FunctionalObserver
) -> np.ndarray:
    """The paper's composite A_C = [[A + B[1 0]F, -B[1 0]D], [0, N]] (eq. 24)."""
    nx, v = A.shape[0], obs.order
    top = np.hstack([A + B @ F[:1], -B @ obs.D[:1]])
    bot = np.hstack([np.zeros((v, nx)), obs.N])
    return np.vstack([top, bot])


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
    """
    nx, p = Ad.shape[0], C.shape[0]
    q = int(np.linalg.matrix_rank(F))
    report: dict = {"orders": {}}
    d = darouach_order_q(Ad, C, F, discrete=True)
    report["orders"][q] = {
        "method": "Darouach 2000 rank conditions (exact)",
        "feasible": d["feasible"],
        "unstable_N_eigenvalues": [complex(z) for z in d["unstable_eigenvalues"]],
    }
    if d["feasible"]:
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

"""Choosing the observer's free parameters (N, L) against spillover.

With N and L free, every order ``v = nstates - outputs`` observer meets the
theorem's conditions exactly; they decide only how the closed loop behaves
with the modes the design model leaves out.  ``tune_observer`` searches them
(N diagonal with poles ``exp(-exp(z_i) h)``, L free) with restarted
Nelder-Mead, minimising

    rho(1.0) + w_r * sum_s max(0, rho(s) - rho_max) + w_c * log10(cond [C; T])
             + w_g * sum_{t, g} max(0, rho_t(g) - rho_max_gain)
             + w_cm * max(0, log10(cond [C; T] / cond_max))
             + w_o * max(0, |offset| - offset_max)
             + w_d * max(0, rho_delay - rho_max_delay)
             + w_n * sigma_u(noise_std)
             + w_f * sum_c max(0, rho_c - 1)

where ``rho(s)`` is the spectral radius of the discrete closed loop with the
truth model whose natural frequencies are scaled by ``s`` (default
0.9, 0.95, 1.0, 1.05, 1.1): stability is required across +-10 % frequency
errors, speed is bought at the nominal model, and [C; T] is kept well
conditioned so that noise is not amplified.  ``rho_t(g)`` is the same loop
with the control scaled by ``g`` (``gains``, 0.02..0.9) on the truths
``t`` (frequencies x 0.9, 1, 1.1 and the nominal frequencies with each
damping ratio in ``zetas``): a saturated actuator lowers the loop gain, and a
loop that is unstable at a lower gain can lock into a saturated oscillation
(``design.gain_reduction_scan``).  ``offset`` is the steady tip offset per
N m of constant disturbance torque (``disturbance_offset``; rad per N m). ``rho_delay`` is
the nominal loop with the command one period late (``design.delayed_closed_loop_matrix``);
``sigma_u`` the command std under white noise of ``noise_std`` on the two channels (1 mrad on
both unless told), from the H2 norm of the nominal loop (``design.command_noise_std``; weight
``w_noise``, 0 by default; :func:`noise_weighting` is ``flexlink tune``'s policy).
``rho_c`` is the nominal loop with viscous hub damping c (``design.hub_damping_scan``, every
other point of its grid; weight ``w_friction``, 0 by default): a loop unstable for some c hunts
under Coulomb friction.

The bounds and weights are one :class:`TuneObjective` (``TuneObjective.for_design`` makes it
from a design's ``verify.*`` requirements: the policy ``flexlink tune`` follows), how the search
runs one :class:`SearchOptions`; :func:`warm_start` is the first restart's start from a
config's N and L.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace
from typing import Callable, Sequence

import numpy as np
from scipy import linalg, optimize

from flexlink_control.core.design import (
    DAMPING_GRID,
    FunctionalObserver,
    closed_loop_matrix,
    command_noise_std,
    delayed_closed_loop_matrix,
    hub_damping_truths,
    observer_from_free,
    rest_state_map,
    spectral_radii,
    spectral_radius,
    verify_observer,
)
from flexlink_control.core.errors import DesignError, FlexlinkError
from flexlink_control.core.laws.controller import FOSMC
from flexlink_control.core.model import ModalData, state_space
from flexlink_control.core.planning.reference import Reference
from flexlink_control.sim.plant import PAPER_X0, Plant
from flexlink_control.sim.simulate import run_closed_loop

__all__ = [
    "NLCodec",
    "TuneResult",
    "tune_observer",
    "polish_observer",
    "disturbance_offset",
    "TUNE_GAINS",
]

#: Loop-gain factors the tuning keeps stable (what saturation does to the loop; 0.02 ~ a command
#: 50x the limit).
TUNE_GAINS = tuple(float(g) for g in np.logspace(math.log10(0.02), math.log10(0.9), 12))


#: ``flexlink tune``'s default weight of the command noise at the sensors' own noise
#: (``verify.sensor_noise``) as a fraction of u_max, chosen on the arms of docs/design.md,
#: "Noise-aware tuning" (at 1e-5 rad and 0.5 N m it equals ``--noise-weight 0.05``).
SENSOR_NOISE_WEIGHT = 2.5


@dataclass(frozen=True)
class NoiseWeighting:
    """The cost's noise term: ``weight`` times the command's std under white noise of
    ``noise_std`` (hub, tip channel) on the measurements.
    """

    weight: float = 0.0
    noise_std: tuple[float, float] = (1e-3, 1e-3)
    why: str = "no noise term (ideal sensors: verify.sensor_noise is 0)"


def noise_weighting(
    sensor_noise: tuple[float, float], u_max: float, weight: float | None = None
) -> NoiseWeighting:
    """The noise term of the tuning cost: an explicit ``weight`` on the command std under
    1 mrad on both channels (``--noise-weight``); by default, the command std at the sensors' own
    noise as a fraction of ``u_max``, weighted :data:`SENSOR_NOISE_WEIGHT` (none for ideal
    sensors: an arm without noise keeps the speed a noise term would cost it).
    """
    if weight is not None:
        return NoiseWeighting(float(weight), (1e-3, 1e-3), f"--noise-weight {weight:g}")
    sn = (float(sensor_noise[0]), float(sensor_noise[1]))
    if not any(v > 0.0 for v in sn):
        return NoiseWeighting()
    return NoiseWeighting(
        SENSOR_NOISE_WEIGHT / float(u_max),
        sn,
        f"the command noise at the sensors' noise (verify.sensor_noise {sn[0]:.3g}, {sn[1]:.3g}) "
        f"as a fraction of u_max, weight {SENSOR_NOISE_WEIGHT:g}",
    )


@dataclass(frozen=True)
class TuneObjective:
    """What the search minimises (the module's cost): the bounds and weights of its terms.
    :meth:`for_design` makes it from a design's verification requirements, so that what the
    result is verified on is in the cost.
    """

    scales: tuple[float, ...] = (0.9, 0.95, 1.0, 1.05, 1.1)
    rho_max: float = 0.997
    w_robust: float = 20.0
    w_cond: float = 1e-4
    gains: tuple[float, ...] = TUNE_GAINS
    zetas: tuple[float, ...] = (0.02,)
    rho_max_gain: float = 0.9998
    w_gain: float = 50.0
    cond_max: float = 6e3
    w_cond_max: float = 1.0
    offset_max: float = math.inf
    w_offset: float = 1.0
    rho_max_delay: float = 0.9995
    w_delay: float = 50.0
    noise: NoiseWeighting = NoiseWeighting()
    w_friction: float = 0.0

    @classmethod
    def for_design(
        cls,
        verify,
        u_max: float,
        *,
        noise_weight: float | None = None,
        friction_weight: float | None = None,
        offset_max: float = math.inf,
        rho_max: float | None = None,
    ) -> "TuneObjective":
        """The objective for a design's ``verify.*`` requirements (a
        :class:`~flexlink_control.core.parameters.config.VerifyConfig`): the viscous-damping term
        weighted :data:`FRICTION_WEIGHT` when ``require_friction_stable`` is set (without it the
        search ended, on an arm whose own start passed, on a design the verification then
        refused),
        the noise term from the sensors' noise (:func:`noise_weighting`). Explicit weights win.

        Parameters
        ----------
        verify : VerifyConfig
            The design's verification requirements.
        u_max : float
            The command limit.
        noise_weight : float, optional
            Weight of the command noise (default: from the sensors' noise).
        friction_weight : float, optional
            Weight of the viscous-damping term.
        offset_max : float
            Bound on the steady tip offset per unit disturbance [rad per command unit].
        rho_max : float, optional
            The spectral radius every scaled truth is held below (default 0.997): lower holds
            the loop's slowest decay on a truth with other frequencies nearer the nominal one
            (the planned designs, docs/design.md).
        """
        if friction_weight is None:
            friction_weight = FRICTION_WEIGHT if verify.require_friction_stable else 0.0
        return cls(
            noise=noise_weighting(verify.sensor_noise, u_max, noise_weight),
            w_friction=float(friction_weight),
            offset_max=float(offset_max),
            **({} if rho_max is None else {"rho_max": float(rho_max)}),
        )


@dataclass(frozen=True)
class SearchOptions:
    """How the search runs: restarts of Nelder-Mead, the first from ``start`` when given, the
    rest from points drawn with ``seed``; stop after ``time_budget`` seconds (each restart's cap
    in :func:`tune_distributed`).
    """

    restarts: int = 20
    seed: int = 0
    start: np.ndarray | None = None
    time_budget: float = math.inf
    maxiter: int = 5000
    heartbeat_every: float = 15.0


#: the weight of the viscous-damping term when the design must be friction-stable
FRICTION_WEIGHT = 50.0


def warm_start(observer, dt: float) -> tuple[np.ndarray | None, str | None]:
    """The first restart's start from a config's N and L (an ``ObserverConfig``), what the
    shipped designs were refined from: ``(z, None)``, or ``(None, why)`` when its N cannot seed
    the search (discrete, not diagonal, another order).
    """
    from flexlink_control.core.validation import check_matrix

    if observer.time_domain != "continuous":
        return None, "its observer.N is discrete-time"
    v0 = observer.order
    try:
        N0 = check_matrix("observer.N", list(observer.N), (v0, v0), exc=FlexlinkError)
        return NLCodec(v0, dt).encode(N0, observer.L), None
    except (FlexlinkError, DesignError) as exc:
        return None, str(exc)


@dataclass(frozen=True)
class NLCodec:
    """The one encoding of the observer's free parameters as the search vector z.

    ``z = [log(-lambda_1) .. log(-lambda_v), L row-major]`` with the continuous poles
    ``lambda_i < 0`` of a diagonal N: every z is a Hurwitz (continuous) and Schur (discrete,
    ``N_d = exp(N dt)``) observer, so the search needs no constraint on stability.
    """

    order: int
    dt: float
    outputs: int = 2

    def decode(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(N_d, L): the discrete diagonal N and the gain L of ``z``.

        Parameters
        ----------
        z : ndarray
            The search vector.
        """
        v = self.order
        z = np.asarray(z, dtype=float)
        return np.diag(np.exp(-np.exp(z[:v]) * self.dt)), z[v:].reshape(v, self.outputs)

    def encode(self, N_continuous: np.ndarray, L: np.ndarray) -> np.ndarray:
        """``z`` of a diagonal, Hurwitz continuous-time N and L.

        Parameters
        ----------
        N_continuous : ndarray
            A diagonal Hurwitz N (continuous time).
        L : ndarray
            The gain L.
        """
        N = np.asarray(N_continuous, dtype=float)
        if N.shape != (self.order, self.order) or np.count_nonzero(N - np.diag(np.diag(N))):
            raise DesignError(f"the tuner's N must be diagonal {self.order} x {self.order}")
        if np.any(np.diag(N) >= 0.0):
            raise DesignError("the tuner's N must be Hurwitz (negative diagonal)")
        return np.concatenate([np.log(-np.diag(N)), np.asarray(L, dtype=float).ravel()])

    def encode_observer(self, o: FunctionalObserver) -> np.ndarray:
        """``z`` of a discrete observer with a diagonal N (for instance a tuning result).

        Parameters
        ----------
        o : FunctionalObserver
            A discrete observer with a diagonal N.
        """
        return self.encode(np.diag(np.log(np.diag(o.N)) / self.dt), o.L)

    @staticmethod
    def to_params(o: FunctionalObserver) -> dict:
        """The observer.* parameters of a discrete observer: continuous N = log(N_d) / dt, L,
        G, D, H, T left to be computed.

        Parameters
        ----------
        o : FunctionalObserver
            A discrete observer.
        """
        N = np.real(linalg.logm(o.N)) / o.dt
        out = {
            "observer.order": o.order,
            "observer.time_domain": "continuous",
            "observer.N": N.ravel().tolist(),
            "observer.L": o.L.ravel().tolist(),
        }
        out.update({f"observer.{k}": [] for k in "GDHT"})
        return out


@dataclass
class TuneResult:
    """The tuned observer: its cost, spectral radii by frequency scale, cond([C; T]), the
    evaluations and seconds the search took.
    """

    observer: FunctionalObserver
    cost: float
    rho: dict
    cond_CT: float
    evaluations: int
    seconds: float


def tune_observer(  # noqa: C901 - the cost closure's terms inline, for its ~50 000 calls
    modal: ModalData,
    design_modes: int,
    truth_modes: int,
    F: np.ndarray,
    dt: float,
    objective: TuneObjective = TuneObjective(),
    search: SearchOptions = SearchOptions(),
    *,
    order: int | None = None,
    disturbance: bool = False,
    progress: Callable[[int, float, float], None] | None = None,
    heartbeat: Callable[[int, float, float, int], None] | None = None,
) -> TuneResult:
    """Search N (diagonal, Schur) and L for the most robust fast closed loop.

    Parameters
    ----------
    modal : ModalData
        Must hold at least ``truth_modes`` modes.
    design_modes, truth_modes : int
        Modes of the design model and of the truth the loop is checked on.
    F : ndarray (2, 2 design_modes + 2)
        Functional matrix of the sliding surface.
    dt : float
        The period [s].
    order : int
        Observer order; defaults to nstates - 2, the order for which any
        (N, L) yields an exact observer.
    objective : TuneObjective
        The cost's bounds and weights.
    search : SearchOptions
        Restarts, seed, start, time budget.
    disturbance : bool
        The observer estimates a constant input disturbance (F is the augmented functional).
    progress : callable, optional
        Called after each restart with (index, its cost, the best cost so far).
    heartbeat : callable, optional
        Called inside a restart at most every ``search.heartbeat_every`` seconds with (restart
        index, seconds so far, lowest cost so far over all restarts, evaluations so far):
        progress for a search whose restarts take minutes.
    """
    ob, se = objective, search
    scales, gains, zetas = ob.scales, ob.gains, ob.zetas
    rho_max, w_robust, w_cond = ob.rho_max, ob.w_robust, ob.w_cond
    rho_max_gain, w_gain, cond_max, w_cond_max = (
        ob.rho_max_gain,
        ob.w_gain,
        ob.cond_max,
        ob.w_cond_max,
    )
    offset_max, w_offset, rho_max_delay, w_delay = (
        ob.offset_max,
        ob.w_offset,
        ob.rho_max_delay,
        ob.w_delay,
    )
    w_noise, noise_std, w_friction = ob.noise.weight, ob.noise.noise_std, ob.w_friction
    restarts, seed, start, time_budget = se.restarts, se.seed, se.start, se.time_budget
    maxiter, heartbeat_every = se.maxiter, se.heartbeat_every
    dm = state_space(modal, design_modes)
    if disturbance:  # F is then the augmented functional [F1 -1; Gamma 0]
        dm = dm.with_input_disturbance()
    nx = dm.nstates
    v = nx - 2 if order is None else int(order)
    if truth_modes > modal.nmodes:
        raise DesignError(
            f"the modal source has {modal.nmodes} modes; the truth model needs {truth_modes}"
        )
    Ad, Bd = dm.discretize(dt)
    truths = {
        float(s): _discrete_plant(modal.truncated(truth_modes).with_frequency_scale(s), dt)
        for s in scales
    }
    nominal = min(truths, key=lambda s: abs(s - 1.0))
    gain_truths = _gain_truths(modal.truncated(truth_modes), dt, zetas)
    gains = tuple(float(g) for g in gains)
    A1, B1, C1 = truths[nominal]
    damped = []
    if w_friction:
        tm = state_space(modal.truncated(truth_modes))
        scale = float(modal.J * modal.omega[0])
        damped = [
            t[1:] for t in hub_damping_truths(tm, dt, scale, DAMPING_GRID)
        ]  # the check's grid
    evals = 0

    codec = NLCodec(v, dt)

    def build(z: np.ndarray) -> FunctionalObserver:
        return observer_from_free(Ad, Bd, dm.C, F, *codec.decode(z), dt)

    lowest = math.inf  # over every evaluation, for the heartbeat

    def cost(z: np.ndarray) -> float:
        nonlocal lowest
        f = _cost(z)
        lowest = min(lowest, f)
        return f

    def _cost(z: np.ndarray) -> float:
        nonlocal evals
        evals += 1
        try:
            o = build(z)
        except (DesignError, np.linalg.LinAlgError, ValueError):
            return 10.0
        ver = verify_observer(o, Ad, Bd, dm.C, F)
        rs = dict(
            zip(truths, spectral_radii(o, list(truths.values()))[:, 0].tolist(), strict=True)
        )
        pen = sum(max(0.0, r - rho_max) for s, r in rs.items() if s != nominal)
        lc = math.log10(max(ver.cond_CT, 1.0))
        return (
            rs[nominal]
            + w_robust * pen
            + w_cond * lc
            + w_gain * _gain_penalty(o, gain_truths, gains, rho_max_gain)
            + w_cond_max * max(0.0, lc - math.log10(cond_max))
            + w_delay
            * max(0.0, spectral_radius(delayed_closed_loop_matrix(o, A1, B1, C1)) - rho_max_delay)
            + (w_noise * _noise_std(o, A1, B1, C1, noise_std, rs[nominal]) if w_noise else 0.0)
            + w_friction * _friction_penalty(o, damped)
            + (
                w_offset * max(0.0, abs(disturbance_offset(o, A1, B1, C1)) - offset_max)
                if math.isfinite(offset_max)
                else 0.0
            )
        )

    rng = np.random.default_rng(seed)
    t0 = time.perf_counter()
    deadline = t0 + time_budget

    restart = 0
    beat = t0

    def stop_at_deadline(*_):
        nonlocal beat
        now = time.perf_counter()
        if heartbeat is not None and now - beat >= heartbeat_every:
            beat = now
            heartbeat(restart, now - t0, lowest, evals)
        if now > deadline:
            raise StopIteration  # scipy ends the search and returns its best point so far

    best_x, best_f = None, math.inf
    for i in range(restarts):
        if i > 0 and time.perf_counter() > deadline:
            break
        restart = i
        if i == 0 and start is not None:
            z0 = np.asarray(start, dtype=float)
        else:
            z0 = np.concatenate(
                [
                    rng.uniform(math.log(5.0), math.log(150.0), v),
                    rng.standard_normal(2 * v) * rng.choice([0.3, 1.0, 3.0]),
                ]
            )
        x = z0
        for _ in range(2):
            res = optimize.minimize(
                cost,
                x,
                method="Nelder-Mead",
                options=dict(maxiter=maxiter, xatol=1e-7, fatol=1e-10, adaptive=True),
                callback=stop_at_deadline,
            )
            x = res.x
        if res.fun < best_f:
            best_x, best_f = res.x, float(res.fun)
        if progress is not None:
            progress(i, float(res.fun), best_f)
    o = build(best_x)
    rs = {s: spectral_radius(closed_loop_matrix(o, *t)) for s, t in truths.items()}
    return TuneResult(
        observer=o,
        cost=best_f,
        rho=rs,
        cond_CT=verify_observer(o, Ad, Bd, dm.C, F).cond_CT,
        evaluations=evals,
        seconds=time.perf_counter() - t0,
    )


def _one_restart(job: tuple) -> TuneResult:
    """One restart of :func:`tune_observer` (a job of :func:`tune_distributed`)."""
    (args, objective, search, kwargs), seed, start = job
    one = replace(search, restarts=1, seed=seed, start=start)
    return tune_observer(*args, objective, one, **kwargs)


def tune_distributed(
    pool,
    *args,
    objective: TuneObjective = TuneObjective(),
    search: SearchOptions = SearchOptions(),
    progress: Callable[[int, int], None] | None = None,
    **kwargs,
) -> TuneResult:
    """:func:`tune_observer`'s restarts as jobs of their own on ``pool`` (a
    :class:`~flexlink_control.sim.parallel.WorkPool`: the local pool or a Dask cluster).

    Restart i starts from a point drawn with the seed (``seed``, i) (restart 0 from ``start``
    when given) and runs to convergence, ``time_budget`` being each restart's cap, not the
    study's; the lowest cost wins (the lowest index on a tie). So the result depends only on
    ``seed`` and ``restarts``, not on where or how fast the jobs run (unless a restart hits its
    cap). ``progress(done, restarts)`` after each finished restart. ``evaluations`` sums the
    restarts'; ``seconds`` is the wall time.
    """
    t0 = time.perf_counter()
    seed, start = search.seed, search.start
    jobs = [
        ((args, objective, search, kwargs), [int(seed), i], start if i == 0 else None)
        for i in range(search.restarts)
    ]
    results = pool.map(_one_restart, jobs, chunksize=1, progress=progress)
    best = min(range(len(results)), key=lambda i: (results[i].cost, i))
    return replace(
        results[best],
        evaluations=sum(r.evaluations for r in results),
        seconds=time.perf_counter() - t0,
    )


def disturbance_offset(
    o: FunctionalObserver, Ad_t: np.ndarray, Bd_t: np.ndarray, C_t: np.ndarray
) -> float:
    """Steady tip offset [rad] per N m of constant input disturbance (no integral action).

    Parameters
    ----------
    o : FunctionalObserver
        The observer of the law.
    Ad_t, Bd_t, C_t : ndarray
        The (truth) plant's ZOH matrices and output matrix.
    """
    M = closed_loop_matrix(o, Ad_t, Bd_t, C_t)
    nx = Ad_t.shape[0]
    rhs = np.zeros(M.shape[0])
    rhs[:nx] = Bd_t[:, 0]
    z = np.linalg.solve(np.eye(M.shape[0]) - M, rhs)
    return float(C_t[1] @ z[:nx])


def _discrete_plant(m: ModalData, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(Ad, Bd, C) of the full state-space model of ``m``, ZOH at ``dt``: a truth for
    closed_loop_matrix.
    """
    tm = state_space(m)
    A_, B_ = tm.discretize(dt)
    return A_, B_, tm.C


def _gain_truths(truth: ModalData, dt: float, zetas: Sequence[float]) -> list:
    """Discrete truth models for the gain scan: frequencies x 0.9, 1, 1.1, and nominal with other
    damping.
    """
    models = [truth.with_frequency_scale(s) for s in (0.9, 1.0, 1.1)] + [
        replace(truth, zeta=float(z)) for z in zetas
    ]
    return [_discrete_plant(m, dt) for m in models]


def _noise_std(o: FunctionalObserver, A, B, C, noise_std, rho: float) -> float:
    """Command std under white noise of ``noise_std`` (hub, tip) on the measurements (H2 of the
    nominal loop), capped at 10: an unstable loop has an infinite norm, which a simplex cannot
    compare.
    """
    if not rho < 1.0:
        return 10.0
    v = command_noise_std(o, A, B, C, noise_std)
    return min(v, 10.0) if math.isfinite(v) else 10.0


def _friction_penalty(o: FunctionalObserver, damped: list) -> float:
    """How far the loops with viscous hub damping are from stable (0 when all are)."""
    if not damped:
        return 0.0
    return float(np.sum(np.maximum(0.0, spectral_radii(o, damped) - (1.0 - 1e-9))))


def _gain_penalty(
    o: FunctionalObserver, truths: list, gains: Sequence[float], rho_max: float
) -> float:
    return float(np.sum(np.maximum(0.0, spectral_radii(o, truths, gains) - rho_max)))


def polish_observer(
    modal: ModalData,
    design_modes: int,
    truth_modes: int,
    surface,
    F: np.ndarray,
    dt: float,
    start: FunctionalObserver,
    *,
    u_max: float = 0.5,
    x0=None,
    disturbance: bool = False,
    scales: Sequence[float] = (0.9, 0.95, 1.05, 1.1),
    rho_max_robust: float = 0.996,
    rho_max_nominal: float = 0.9912,
    cond_max: float = 5e3,
    gains: Sequence[float] = TUNE_GAINS,
    zetas: Sequence[float] = (0.02,),
    rho_max_gain: float = 0.9998,
    rounds: int = 4,
    maxiter: int = 400,
    progress: Callable[[int, float], None] | None = None,
) -> TuneResult:
    """Second stage: minimise the simulated late tip error of the paper's two scenarios.

    Cost: sum over regulation (2.5 s) and tracking (3.5 s) of
    ``sum_k t_k max(|theta_t - theta_d| - 0.4 mrad, 0) h`` (x 1000), with
    penalties keeping every off-nominal spectral radius below
    ``rho_max_robust``, the nominal one below ``rho_max_nominal`` and
    cond([C; T]) below ``cond_max``.  Starts from ``start`` (a stage-one result).

    Parameters
    ----------
    modal : ModalData
        The modes (at least truth_modes of them).
    design_modes, truth_modes : int
        Modes of the design and truth models.
    surface : SlidingSurface
        The sliding surface.
    F : ndarray
        The functional matrix.
    dt : float
        The period [s].
    start : FunctionalObserver
        The stage-one observer.
    u_max : float
        The torque limit [N m].
    x0 : sequence of float, optional
        The scenarios' initial state (default: the paper's X(0)).
    disturbance : bool
        The observer estimates a constant input disturbance.
    scales : sequence of float
        Frequency scales of the off-nominal truths.
    rho_max_robust, rho_max_nominal : float
        The largest spectral radii off and at nominal.
    cond_max : float
        The largest cond([C; T]).
    gains : sequence of float
        Loop gains (saturation) checked.
    zetas : sequence of float
        Damping ratios of the gain checks' truths.
    rho_max_gain : float
        The largest spectral radius over those gains.
    rounds : int
        Rounds of Nelder-Mead.
    maxiter : int
        Iterations per round.
    progress : callable, optional
        Called with (round, cost).
    """
    dm = state_space(modal, design_modes)
    GB = surface.GB(dm.B)
    nq = design_modes + 1
    Cp = rest_state_map(dm.C)
    if disturbance:  # F is then the augmented functional [F1 -1; Gamma 0]
        dm = dm.with_input_disturbance()
        Cp = np.vstack([Cp, np.zeros((1, 2))])
    Ad, Bd = dm.discretize(dt)
    truth = modal.truncated(truth_modes)
    Adn, Bdn, Cn = _discrete_plant(truth, dt)
    off = [_discrete_plant(truth.with_frequency_scale(s), dt) for s in scales]
    x0 = PAPER_X0 if x0 is None else x0
    gain_truths = _gain_truths(truth, dt, zetas)
    v = start.order

    codec = NLCodec(v, dt)

    def build(z):
        return observer_from_free(Ad, Bd, dm.C, F, *codec.decode(z), dt)

    def late_error(o):
        J = 0.0
        for mode, dur in (("regulation", 2.5), ("tracking", 3.5)):
            c = FOSMC(o, surface, GB, nq, u_max=u_max, x0_map=o.T @ Cp)
            tr = run_closed_loop(c, Plant(truth, dt, x0, u_max=u_max), Reference(mode), dur)
            e = np.abs(tr.tip_true - tr.theta_d)
            if not np.all(np.isfinite(e)):
                return 1e3
            J += float(np.sum(tr.t * np.maximum(e - 0.4e-3, 0.0))) * dt * 1e3
        return J

    def cost(z):
        try:
            o = build(z)
        except (DesignError, np.linalg.LinAlgError, ValueError):
            return 1e4
        pen = 1e5 * sum(
            max(0.0, spectral_radius(closed_loop_matrix(o, *t)) - rho_max_robust) for t in off
        )
        pen += 1e5 * max(
            0.0, spectral_radius(closed_loop_matrix(o, Adn, Bdn, Cn)) - rho_max_nominal
        )
        pen += 1e5 * _gain_penalty(o, gain_truths, gains, rho_max_gain)
        pen += 1e5 * max(
            0.0, spectral_radius(delayed_closed_loop_matrix(o, Adn, Bdn, Cn)) - rho_max_gain
        )
        lc = math.log10(verify_observer(o, Ad, Bd, dm.C, F).cond_CT)
        if pen > 50:
            return 1e3 + pen
        return late_error(o) + pen + 0.5 * lc + 200.0 * max(0.0, lc - math.log10(cond_max))

    z = codec.encode_observer(start)
    t0 = time.perf_counter()
    f = cost(z)
    n_eval = 0
    for i in range(rounds):
        res = optimize.minimize(
            cost,
            z,
            method="Nelder-Mead",
            options=dict(maxiter=maxiter, adaptive=True, xatol=1e-6, fatol=1e-6),
        )
        z, f = res.x, float(res.fun)
        n_eval += res.nfev
        if progress is not None:
            progress(i, f)
    o = build(z)
    rho = {1.0: spectral_radius(closed_loop_matrix(o, Adn, Bdn, Cn))}
    rho.update(
        {
            float(s): spectral_radius(closed_loop_matrix(o, *t))
            for s, t in zip(scales, off, strict=True)
        }
    )
    return TuneResult(
        observer=o,
        cost=f,
        rho=rho,
        cond_CT=verify_observer(o, Ad, Bd, dm.C, F).cond_CT,
        evaluations=n_eval,
        seconds=time.perf_counter() - t0,
    )

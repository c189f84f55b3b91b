"""From a validated configuration to verified objects: the design, the control law, the reference.

``build_design`` assembles and verifies an FO-SMC design (once) and refuses an invalid one with
a :class:`DesignError` naming the failed condition; ``build_controller`` and
``build_reference`` make the objects the nodes and the offline tools run. Each takes a
:class:`~flexlink_control.core.parameters.config.ControllerConfig` or, at an edge, the flat
parameters it is validated from.
"""

from __future__ import annotations

import math
from typing import Mapping

import numpy as np
from scipy import linalg

from flexlink_control.core.assembly.verified import LATE_PERIODS, Design
from flexlink_control.core.design import (
    FunctionalObserver,
    SlidingSurface,
    auto_surface_speed,
    closed_loop_matrix,
    composite_matrix,
    darouach_order_q,
    delay_radii,
    disturbance_functional,
    functional_matrix,
    gain_reduction_scan,
    hub_damping_scan,
    hub_damping_truths,
    noise_gain,
    observer_from_free,
    optimal_surface,
    sliding_poles,
    spectral_radius,
    surface_from_poles,
    verify_observer,
)
from flexlink_control.core.errors import ConfigError, DesignError
from flexlink_control.core.guards.monitor import ConsistencyMonitor, MonitorConfig
from flexlink_control.core.laws.controller import FOSMC, dither_table
from flexlink_control.core.model import StateSpace, state_space
from flexlink_control.core.parameters.config import (
    ControlConfig,
    ControllerConfig,
    ObserverConfig,
    SurfaceConfig,
)
from flexlink_control.core.planning.reference import Reference
from flexlink_control.core.validation import check_matrix

__all__ = [
    "Design",
    "build_surface",
    "build_observer",
    "build_design",
    "build_controller",
    "build_reference",
    "build_monitor",
]


def _matrix(name: str, values, shape: tuple[int, int]) -> np.ndarray:
    return check_matrix(name, list(values), shape, exc=DesignError)


def build_surface(
    cfg: SurfaceConfig, dm: StateSpace, *, J: float | None = None, u_max: float | None = None
) -> SlidingSurface:
    """The sliding surface of ``cfg`` for the design model ``dm`` (``auto`` needs the arm's rigid
    inertia J and the torque limit).

    Parameters
    ----------
    cfg : SurfaceConfig
        The surface section.
    dm : StateSpace
        The design model.
    J : float, optional
        The arm's rigid inertia (surface.mode auto).
    u_max : float, optional
        The command limit (surface.mode auto).
    """
    if cfg.mode == "auto":
        if J is None or u_max is None:
            raise DesignError("surface.mode auto needs the rigid inertia J and control.u_max")
        lam = auto_surface_speed(J, u_max, cfg.auto_move, cfg.auto_speed)
        return optimal_surface(dm.A, dm.B, np.vstack([dm.C[0], dm.tip_row]), lam, cfg.k1, cfg.k2)
    if cfg.mode == "poles":
        return surface_from_poles(dm.A, dm.B, np.array(cfg.poles), cfg.k1, cfg.k2)
    return SlidingSurface.make(cfg.gamma, cfg.k1, cfg.k2, dm.B)


def build_observer(
    cfg: ObserverConfig, dm: StateSpace, Ad: np.ndarray, Bd: np.ndarray, F: np.ndarray, dt: float
) -> FunctionalObserver:
    """The discrete observer that runs, from the free parameters (or all matrices) of ``cfg``.

    A continuous-time N (Hurwitz, 1/s) becomes N_d = exp(N dt) with the same L; T, G, D, H are
    then solved for the discrete conditions, so the discrete observer is exact. Not verified
    here: :func:`build_design` verifies the result once.

    Parameters
    ----------
    cfg : ObserverConfig
        The observer section.
    dm : StateSpace
        The design model (its output matrix).
    Ad, Bd : ndarray
        The design model's ZOH matrices (augmented with the disturbance state where estimated).
    F : ndarray
        The functional the observer estimates.
    dt : float
        The period [s].
    """
    v = cfg.order
    N = _matrix("observer.N", cfg.N, (v, v))
    L = _matrix("observer.L", cfg.L, (v, 2))
    continuous = cfg.time_domain == "continuous"
    if cfg.explicit:
        given = FunctionalObserver(
            N=N,
            L=L,
            H=_matrix("observer.H", cfg.H, (v, 1)),
            G=_matrix("observer.G", cfg.G, (2, 2)),
            D=_matrix("observer.D", cfg.D, (2, v)),
            T=_matrix("observer.T", cfg.T, (v, dm.nstates)),
            dt=None if continuous else dt,
        )
        if not continuous:  # (a continuous one meets the theorem before it goes discrete)
            return given
        fails = verify_observer(given, dm.A, dm.B, dm.C, F).failures()
        if fails:
            raise DesignError("invalid observer: " + "; ".join(fails))
    elif continuous:
        ev = np.linalg.eigvals(N)
        if np.max(ev.real) >= 0.0:
            raise DesignError(
                "condition 1 (N Hurwitz) fails: max real part of eig(N) is "
                f"{np.max(ev.real):.6g} >= 0"
            )
    else:
        rho = float(np.max(np.abs(np.linalg.eigvals(N))))
        if rho >= 1.0:
            raise DesignError(
                f"condition 1 (N Schur) fails: spectral radius of observer.N is {rho:.6g} >= 1"
            )
    return observer_from_free(Ad, Bd, dm.C, F, linalg.expm(N * dt) if continuous else N, L, dt)


def design_problem(cfg: ControllerConfig, truth_modes: int | None = None):
    """(modal data with max(design, truth) modes, the design model, its sliding surface, the
    functional F): what :func:`build_design` and ``flexlink tune`` start from. ``truth_modes``
    None: ``verify.truth_modes``.
    """
    n = cfg.design_modes
    nt = cfg.verify.truth_modes if truth_modes is None else truth_modes
    md_all = cfg.model.modal(max(n, nt))
    dm = state_space(md_all, n)
    surface = build_surface(cfg.surface, dm, J=md_all.J_command, u_max=cfg.control.u_max)
    return md_all, dm, surface, functional_matrix(dm.A, dm.B, surface)


def build_design(cfg: ControllerConfig | Mapping, *, check_truth: bool | None = None) -> Design:
    """Assemble and verify the design described by a controller config (or fo_smc parameters).

    Parameters
    ----------
    cfg : ControllerConfig or mapping
        The controller config, or fo_smc's parameters.
    check_truth : bool, optional
        Verify on the truth model too (default: the config's verify.check_truth).

    Raises
    ------
    DesignError
        Naming the failed condition and its residual, when the design is invalid.
    ConfigError
        For parameters outside the schema.
    """
    cfg = ControllerConfig.coerce(cfg)
    dt, truth_modes = cfg.dt, cfg.verify.truth_modes
    md_all, dm, surface, F = design_problem(cfg)
    Ad, Bd = dm.discretize(dt)
    om, Fo = (dm, F)
    if cfg.observer.disturbance:
        om, Fo = dm.with_input_disturbance(), disturbance_functional(F)
    Ado, Bdo = om.discretize(dt)
    obs = build_observer(cfg.observer, om, Ado, Bdo, Fo, dt)
    ver = verify_observer(obs, Ado, Bdo, om.C, Fo)
    fails = ver.failures()
    if fails:
        raise DesignError("invalid observer: " + "; ".join(fails))

    rho_d = spectral_radius(closed_loop_matrix(obs, Ad, Bd, dm.C))
    if not rho_d < 1.0:
        raise DesignError(
            f"the closed loop on the design model is unstable: spectral radius {rho_d:.6g} >= 1"
        )
    rho_t = None
    if truth_modes:
        tm = state_space(md_all, truth_modes)
        truth = (*tm.discretize(dt), tm.C)
        rho_t = spectral_radius(closed_loop_matrix(obs, *truth))
        need = cfg.verify.require_truth_stable if check_truth is None else check_truth
        if need and not rho_t < 1.0:
            raise DesignError(
                f"the closed loop with the {truth_modes}-mode truth model is unstable (spectral "
                f"radius {rho_t:.6g} >= 1): observation spillover; re-tune the observer with "
                "'flexlink tune'"
            )
    else:
        truth = (Ad, Bd, dm.C)
    rho_delays = delay_radii(obs, *truth, LATE_PERIODS)
    rho_delay = rho_delays[0]
    if cfg.verify.require_delay_stable and not rho_delay < 1.0 and check_truth is not False:
        raise DesignError(
            f"the closed loop is unstable when the command reaches the plant one period late "
            f"(spectral radius {rho_delay:.6g} >= 1): a realtime loop has such a transport delay; "
            "re-tune the observer, or set verify.require_delay_stable: false to accept it"
        )
    damped = hub_damping_truths(tm if truth_modes else dm, dt, float(md_all.J * md_all.omega[0]))
    fscan = hub_damping_scan(obs, damped)
    if cfg.verify.require_friction_stable and not fscan.stable and check_truth is not False:
        bad = fscan.unstable_damping
        raise DesignError(
            f"the closed loop is unstable with viscous hub damping {min(bad):.3g}..{max(bad):.3g} "
            f"N m s/rad (spectral radius up to {fscan.worst:.6g}): Coulomb friction on "
            "the hub would make it hunt; re-tune with 'flexlink tune --friction-weight', or set "
            "verify.require_friction_stable: false to accept it"
        )
    # The paper's composite matrix (continuous, with a continuous N = log(Nd)/dt).
    Nc = np.real(linalg.logm(obs.N)) / dt
    cont = FunctionalObserver(Nc, obs.L, obs.H, obs.G, obs.D, obs.T, None)
    comp = np.linalg.eigvals(composite_matrix(dm.A, dm.B, F, cont))
    return Design(
        dt=dt,
        design_model=dm,
        Ad=Ad,
        Bd=Bd,
        surface=surface,
        F=F,
        observer=obs,
        verification=ver,
        rho_design=rho_d,
        rho_truth=rho_t,
        truth_modes=truth_modes,
        composite_eigs=comp[np.argsort(-comp.real)],
        sliding_poles=sliding_poles(dm.A, dm.B, surface),
        darouach=darouach_order_q(Ado, om.C, Fo, discrete=True),
        gain_scan=gain_reduction_scan(obs, *truth),
        rho_delays=rho_delays,
        friction_scan=fscan,
        noise=noise_gain(obs, *truth, dt),
        observer_model=om,
        Fo=Fo,
    )


def reference_state_map(dm: StateSpace, feedforward: str = "rigid") -> np.ndarray:
    """Mx with x_d = Mx [theta_d, theta_d', theta_d'', theta_d^(3)] for the design model ``dm``.

    ``rigid`` is the paper's x_d = [theta_d, 0.., theta_d', 0..]: the link straight on the
    reference. A reference that accelerates needs the torque J theta_d'', which bends the link;
    that x_d is then not a trajectory of the model, and the difference acts on the sliding motion
    as an unmatched disturbance on the modes (on the physical preset the paper's tracking problem
    ends 2 to 7 mrad off for seconds). ``quasi_static`` puts in x_d the modes' static deflection
    under that torque, q_i = b_i J theta_d'' / omega_i^2 (b_i the mode's input gain, from the
    design model's A and B), and shifts the rigid angle so that the reference state's tip angle
    is theta_d: at constant acceleration x_d is then exactly a trajectory of the model (with the
    torque J theta_d''), otherwise the residual is of the order of theta_d^(3) and theta_d^(4)
    over omega_i^2. Regulation is unchanged (the derivatives vanish).
    """
    if feedforward not in ("rigid", "quasi_static"):
        raise ConfigError(
            f"reference.feedforward must be rigid or quasi_static; got {feedforward!r}"
        )
    nq = dm.nmodes + 1
    Mx = np.zeros((2 * nq, 4))
    Mx[0, 0] = Mx[nq, 1] = 1.0
    if feedforward == "rigid":
        return Mx
    A, B, T = dm.A, dm.B[:, 0], dm.tip_row
    J = 1.0 / B[nq]
    for i in range(1, nq):
        q = B[nq + i] * J / -A[nq + i, i]  # static deflection per unit theta_d''
        Mx[i, 2] = Mx[nq + i, 3] = q
        tip = T[i] * q  # the tip angle this deflection adds
        Mx[0, 2] -= tip
        Mx[nq, 3] -= tip
    return Mx


def reference_gains(design: Design, feedforward: str = "rigid") -> tuple[float, ...]:
    """(r0, r1, r2, r3) with Gamma x_d = sum_k r_k theta_d^(k), the k-th derivative of theta_d,
    for the reference state of :func:`reference_state_map`.
    """
    Mx = reference_state_map(design.design_model, feedforward)
    return tuple(float(v) for v in design.surface.Gamma[0] @ Mx)


def measurement_offsets(cfg: ControllerConfig) -> tuple[float, float]:
    """(theta_c, theta_t) per unit theta_d'' from the modes the config knows beyond the design
    model (``verify.truth_modes``), in their static deflection under J theta_d'', with
    ``reference.feedforward: quasi_static``; (0, 0) otherwise. The measurement carries them while
    the reference accelerates; a design model without them would read them as a state error
    (with ``observer.disturbance``, as a disturbance: on the physical preset the paper's tracking
    took 2.332 s with them uncorrected, 1.143 s corrected).
    """
    n, nt = cfg.design_modes, cfg.verify.truth_modes
    if cfg.reference.feedforward != "quasi_static" or nt <= n:
        return 0.0, 0.0
    md = cfg.model.modal(nt)
    k = slice(n, md.nmodes)
    q = md.phi_prime_0[k] * md.J / md.omega[k] ** 2  # static deflection per unit theta_d''
    C = state_space(md).C[:, 1 : md.nmodes + 1][:, k]  # what each channel reads of the modes
    return float(C[0] @ q), float(C[1] @ q)


def build_controller(design: Design, cfg: ControllerConfig | ControlConfig | Mapping) -> FOSMC:
    """The discrete FO-SMC law of ``design`` with the control settings of ``cfg`` (and its
    ``reference.feedforward`` when ``cfg`` is a whole controller config).

    Parameters
    ----------
    design : Design
        A verified design.
    cfg : ControllerConfig, ControlConfig or mapping
        The control settings (the whole config for the reference's feedforward).
    """
    feedforward, offsets, planned = "rigid", (0.0, 0.0), False
    if not isinstance(cfg, ControlConfig):
        full = ControllerConfig.coerce(cfg)
        cfg = full.control
        planned = full.reference.mode == "planned"
        if not planned:  # a plan carries its own reference state and offsets
            feedforward = full.reference.feedforward
            offsets = measurement_offsets(full)
    return FOSMC(
        design.observer,
        design.surface,
        design.GB,
        design.nq,
        u_max=cfg.u_max,
        boundary_layer=cfg.boundary_layer,
        rate_limit=cfg.rate_limit,
        dither=dither_table(cfg.dither_amplitude, cfg.dither_frequency, full.rate_hz),
        friction=friction_compensation(design, full),
        delay_periods=max(cfg.delay_periods, 0),  # auto (-1): 0 until a node resolves it
        x0_map=design.x0_map(),
        reference_gains=reference_gains(design, feedforward),
        measurement_offsets=offsets,
        planned=planned,
        feedthrough=design.design_model.feedthrough,
    )


def friction_compensation(design: Design, cfg: ControllerConfig) -> tuple | None:
    """``control.friction_compensation``'s terms (F, n, W) for :class:`FOSMC`: the window n is
    the dither's period in samples, W the hub's rate amplitude under the dither on the design
    verify.truth_modes' model, A |s G_hub(j omega_d)|; None without compensation.

    Parameters
    ----------
    design : Design
        A verified design.
    cfg : ControllerConfig
        Its configuration.

    Raises
    ------
    ConfigError
        Compensation without a dither (it hunts: docs/design.md).
    """
    c = cfg.control
    if not c.friction_compensation > 0.0:
        return None
    table = dither_table(c.dither_amplitude, c.dither_frequency, cfg.rate_hz)
    if table is None:
        raise ConfigError(
            "control.friction_compensation needs a dither (control.dither_amplitude > 0): "
            "without one the compensated loop hunts (docs/design.md, 'Friction: dither')"
        )
    n = table.size
    nt = max(cfg.design_modes, cfg.verify.truth_modes)  # the truth's modes: the hub's own
    m = state_space(cfg.model.modal(nt), nt)  # fast motion is more than the design model's
    w = 2.0 * math.pi * cfg.rate_hz / n  # the dither's frequency as sampled
    g = m.hub_velocity_row() @ np.linalg.solve(1j * w * np.eye(m.A.shape[0]) - m.A, m.B[:, 0])
    return c.friction_compensation, n, float(c.dither_amplitude * abs(g))


def build_reference(cfg: ControllerConfig | Mapping, design: Design | None = None):
    """The reference generator (``topic`` mode: regulation until a reference arrives; ``planned``:
    the plan of ``reference.plan_file`` bound to ``design``, built from ``cfg`` when None).

    Parameters
    ----------
    cfg : ControllerConfig or mapping
        The controller config, or fo_smc's parameters.
    design : Design, optional
        The design a plan is bound to (built from cfg when None).
    """
    cfg = ControllerConfig.coerce(cfg)
    r = cfg.reference
    if r.mode == "planned":
        from flexlink_control.core.planning import PlannedReference, load_plan

        if not r.plan_file:
            raise ConfigError(
                "reference.mode planned needs reference.plan_file offline (make one with "
                "'flexlink plan'); fo_smc without one plans a move per goal on ~/goal"
            )
        return PlannedReference(load_plan(r.plan_file), design or build_design(cfg))
    return Reference(
        mode="regulation" if r.mode == "topic" else r.mode,
        target=r.target,
        initial=r.initial,
        step_time=r.step_time,
        rate=r.rate,
    )


def build_monitor(cfg: ControllerConfig | Mapping, monitor: MonitorConfig, q=None):
    """The :class:`ConsistencyMonitor` of a controller config: its Kalman filter runs on the
    richest model the config knows (``verify.truth_modes`` when more than the design's modes),
    so that modes the law ignores are not read as a disturbance.

    Parameters
    ----------
    cfg : ControllerConfig or mapping
        The controller config, or fo_smc's parameters.
    monitor : MonitorConfig
        The monitor's thresholds.
    q : float, optional
        The filter's disturbance process noise (None: from ``monitor.response_time``).
    """
    cfg = ControllerConfig.coerce(cfg)
    n = max(cfg.design_modes, cfg.verify.truth_modes)
    model = state_space(cfg.model.modal(n), n)
    return ConsistencyMonitor(model, cfg.dt, cfg.control.u_max, monitor, q)

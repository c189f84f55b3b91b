"""From flat parameters (a ROS parameters file or a node's parameters) to verified objects.

``build_design`` assembles and verifies an FO-SMC design and refuses an
invalid one with a :class:`DesignError` naming the failed condition;
``build_controller`` and ``build_plant`` make the objects the nodes and the
offline tools run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import linalg

from .controller import FOSMC
from .design import (
    FunctionalObserver,
    SlidingSurface,
    Verification,
    closed_loop_matrix,
    composite_matrix,
    darouach_order_q,
    discretize,
    functional_matrix,
    gain_reduction_scan,
    observer_from_free,
    rest_state_map,
    sliding_poles,
    spectral_radius,
    surface_from_poles,
    verify_observer,
)
from .errors import ConfigError, DesignError
from .model import (
    ModalData,
    PhysicalParams,
    StateSpace,
    compute_modes,
    modal_from_table,
    state_space,
)
from .params import FO_SMC_PARAMS, PLANT_PARAMS, merge_defaults
from .reference import Reference
from .validation import check_matrix

__all__ = [
    "Design",
    "modal_from_params",
    "build_design",
    "build_controller",
    "build_reference",
    "build_plant",
]


def _physical(params: dict) -> PhysicalParams:
    return PhysicalParams(
        rho=params["model.rho"],
        length=params["model.length"],
        EI=params["model.EI"],
        J0=params["model.J0"],
        m_p=params["model.m_p"],
        J_p=params["model.J_p"],
        zeta=params["model.zeta"],
    )


def modal_from_params(params: dict, nmodes: int) -> ModalData:
    """Modal data with at least ``nmodes`` modes from the model.* parameters."""
    if isinstance(nmodes, bool) or not isinstance(nmodes, int) or nmodes < 1:
        raise ConfigError(f"number of modes must be an integer >= 1; got {nmodes!r}")
    src = params["model.source"]
    phys = _physical(params)
    if src == "physics":
        return compute_modes(phys, nmodes)
    if src == "table":
        J = params["model.J"] or phys.total_inertia
        md = modal_from_table(
            params["model.omega"],
            params["model.phi_prime_0"],
            params["model.phi_tip"],
            J=J,
            length=phys.length,
            zeta=phys.zeta,
        )
        if md.nmodes < nmodes:
            raise ConfigError(f"model.omega lists {md.nmodes} modes but {nmodes} are needed")
        return md.truncated(nmodes)
    raise ConfigError(f"model.source must be 'table' or 'physics'; got {src!r}")


@dataclass
class Design:
    """A verified FO-SMC design and its figures of merit."""

    dt: float
    design_model: StateSpace
    Ad: np.ndarray
    Bd: np.ndarray
    surface: SlidingSurface
    F: np.ndarray
    observer: FunctionalObserver  # discrete, the one that runs
    verification: Verification
    rho_design: float  # spectral radius of the discrete closed loop on the design model
    rho_truth: float | None  # ... on the truth model
    truth_modes: int
    composite_eigs: np.ndarray  # eig(A_C) of the paper's eq. 24 (continuous, design model)
    sliding_poles: np.ndarray
    darouach: dict = field(default_factory=dict)
    gain_scan: dict = field(
        default_factory=dict
    )  # closed loop (truth if checked) with the control scaled by 0.02..1
    source_observer: FunctionalObserver | None = None  # as given (continuous), if any

    @property
    def GB(self) -> float:
        return self.surface.GB(self.design_model.B)

    @property
    def nq(self) -> int:
        return self.design_model.nmodes + 1

    @property
    def conditionally_stable(self) -> bool:
        """Stable at full gain but unstable for some smaller loop gain (saturation can then lock it
        into oscillation).
        """
        return bool(self.gain_scan.get("unstable_gains"))

    def gain_scan_summary(self) -> str:
        g = self.gain_scan
        if not g:
            return "saturation gain scan not run"
        if not g["unstable_gains"]:
            return (
                f"stable for every loop gain {min(g['gains']):g}..1 "
                "(no saturation-induced oscillation predicted)"
            )
        bad = g["unstable_gains"]
        return (
            f"conditionally stable: unstable for loop gains {min(bad):.3g}..{max(bad):.3g} "
            "(saturation can lock the loop into "
            "a saturated oscillation from large errors; docs/design.md)"
        )

    def x0_map(self) -> np.ndarray:
        """eta_0 = T x_rest(y): the observer's start from the first measurement."""
        return self.observer.T @ rest_state_map(self.design_model.C)

    def report(self) -> dict:
        """Everything ``flexlink design --json`` prints."""
        o = self.observer

        def m(a):
            return np.asarray(a).tolist()

        return {
            "valid": True,
            "dt": self.dt,
            "observer_order": o.order,
            "design_modes": self.design_model.nmodes,
            "Gamma": m(self.surface.Gamma[0]),
            "Gamma_B": self.GB,
            "k1": self.surface.k1,
            "k2": self.surface.k2,
            "sliding_poles": {
                "real": m(self.sliding_poles.real),
                "imag": m(self.sliding_poles.imag),
            },
            "F": m(self.F),
            "N": m(o.N),
            "L": m(o.L),
            "H": m(o.H[:, 0]),
            "G": m(o.G),
            "D": m(o.D),
            "T": m(o.T),
            "residuals": self.verification.as_dict(),
            "spectral_radius_design": self.rho_design,
            "spectral_radius_truth": self.rho_truth,
            "truth_modes": self.truth_modes,
            "decay_rate_truth_per_s": (math.log(self.rho_truth) / self.dt)
            if self.rho_truth
            else None,
            "composite_eigenvalues": {
                "real": m(self.composite_eigs.real),
                "imag": m(self.composite_eigs.imag),
            },
            "saturation_gain_scan": {
                "model": f"{self.truth_modes}-mode truth"
                if self.rho_truth is not None
                else "design model",
                "stable_down_to_gain": self.gain_scan.get("stable_down_to"),
                "unstable_gains": self.gain_scan.get("unstable_gains", []),
                "conditionally_stable": self.conditionally_stable,
            },
            "order_q_darouach": {
                "feasible": self.darouach.get("feasible"),
                "unstable_N_eigenvalues": [
                    [z.real, z.imag]
                    for z in np.atleast_1d(self.darouach.get("unstable_eigenvalues", []))
                ],
            },
        }


def _array_param(params: dict, name: str, shape: tuple[int, int]) -> np.ndarray:
    return check_matrix(name, params[name], shape, exc=DesignError)


def build_design(params: dict, *, check_truth: bool | None = None) -> Design:
    """Assemble and verify the design described by fo_smc parameters.

    Raises
    ------
    DesignError
        Naming the failed condition and its residual, when the design is invalid.
    """
    params = merge_defaults(FO_SMC_PARAMS, params)
    rate = params["rate_hz"]
    if not (rate > 0.0 and math.isfinite(rate)):
        raise ConfigError(f"rate_hz must be positive; got {rate!r}")
    dt = 1.0 / rate
    n = params["model.design_modes"]
    if n < 1:
        raise ConfigError(f"model.design_modes must be >= 1; got {n}")
    truth_modes = params["verify.truth_modes"]
    md_all = modal_from_params(params, max(n, truth_modes))
    dm = state_space(md_all, n)
    nx = dm.nstates
    Ad, Bd = discretize(dm.A, dm.B, dt)

    if params["surface.mode"] == "given":
        surface = SlidingSurface.make(
            params["surface.gamma"], params["surface.k1"], params["surface.k2"], dm.B
        )
    elif params["surface.mode"] == "poles":
        pr, pi = params["surface.poles_real"], params["surface.poles_imag"]
        if len(pr) != len(pi):
            raise DesignError(
                "surface.poles_real and surface.poles_imag must have the same length"
            )
        surface = surface_from_poles(
            dm.A,
            dm.B,
            np.asarray(pr) + 1j * np.asarray(pi),
            params["surface.k1"],
            params["surface.k2"],
        )
    else:
        raise ConfigError(
            f"surface.mode must be 'given' or 'poles'; got {params['surface.mode']!r}"
        )
    F = functional_matrix(dm.A, dm.B, surface)

    v = params["observer.order"]
    if v < 1:
        raise DesignError(f"observer.order must be >= 1; got {v}")
    N = _array_param(params, "observer.N", (v, v))
    L = _array_param(params, "observer.L", (v, 2))
    explicit = [bool(params[f"observer.{k}"]) for k in "GDHT"]
    domain = params["observer.time_domain"]
    if domain not in ("discrete", "continuous"):
        raise ConfigError(
            f"observer.time_domain must be 'discrete' or 'continuous'; got {domain!r}"
        )
    source_obs = None
    if any(explicit):
        if not all(explicit):
            raise DesignError(
                "observer.G, observer.D, observer.H and observer.T must be given together (or all "
                "left empty)"
            )
        obs = FunctionalObserver(
            N=N,
            L=L,
            H=_array_param(params, "observer.H", (v, 1)),
            G=_array_param(params, "observer.G", (2, 2)),
            D=_array_param(params, "observer.D", (2, v)),
            T=_array_param(params, "observer.T", (v, nx)),
            dt=dt if domain == "discrete" else None,
        )
        A_, B_ = (Ad, Bd) if domain == "discrete" else (dm.A, dm.B)
        ver = verify_observer(obs, A_, B_, dm.C, F)
        fails = ver.failures()
        if fails:
            raise DesignError("invalid observer: " + "; ".join(fails))
        if domain == "continuous":
            source_obs = obs
            obs = _discretize_observer(obs, Ad, Bd, dm.C, F, dt)
    else:
        if domain == "continuous":
            Nd = linalg.expm(N * dt)
            ev = np.linalg.eigvals(N)
            if np.max(ev.real) >= 0.0:
                raise DesignError(
                    "condition 1 (N Hurwitz) fails: max real part of eig(N) is "
                    f"{np.max(ev.real):.6g} >= 0"
                )
            N = Nd
        ev = np.linalg.eigvals(N)
        if np.max(np.abs(ev)) >= 1.0:
            raise DesignError(
                "condition 1 (N Schur) fails: spectral radius of observer.N is "
                f"{np.max(np.abs(ev)):.6g} >= 1"
            )
        obs = observer_from_free(Ad, Bd, dm.C, F, N, L, dt)
    ver = verify_observer(obs, Ad, Bd, dm.C, F)
    fails = ver.failures()
    if fails:
        raise DesignError("invalid observer: " + "; ".join(fails))

    rho_d = spectral_radius(closed_loop_matrix(obs, Ad, Bd, dm.C))
    if not rho_d < 1.0:
        raise DesignError(
            f"the closed loop on the design model is unstable: spectral radius {rho_d:.6g} >= 1"
        )
    rho_t = None
    if not truth_modes:
        scan = gain_reduction_scan(obs, Ad, Bd, dm.C)
    else:
        tm = state_space(md_all, truth_modes)
        Adt, Bdt = discretize(tm.A, tm.B, dt)
        rho_t = spectral_radius(closed_loop_matrix(obs, Adt, Bdt, tm.C))
        scan = gain_reduction_scan(obs, Adt, Bdt, tm.C)
        need = params["verify.require_truth_stable"] if check_truth is None else check_truth
        if need and not rho_t < 1.0:
            raise DesignError(
                f"the closed loop with the {truth_modes}-mode truth model is unstable (spectral "
                f"radius {rho_t:.6g} >= 1): "
                "observation spillover; re-tune the observer with 'flexlink tune'"
            )
    # The paper's composite matrix (continuous, with a continuous N = log(Nd)/dt).
    Nc = np.real(linalg.logm(obs.N)) / dt
    comp = np.linalg.eigvals(
        composite_matrix(
            dm.A, dm.B, F, FunctionalObserver(Nc, obs.L, obs.H, obs.G, obs.D, obs.T, None)
        )
    )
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
        darouach=darouach_order_q(Ad, dm.C, F, discrete=True),
        gain_scan=scan,
        source_observer=source_obs,
    )


def _discretize_observer(obs: FunctionalObserver, Ad, Bd, C, F, dt) -> FunctionalObserver:
    """A valid continuous observer mapped to the discrete one with N_d = exp(N dt), same L.

    T, G, D, H are re-solved for the discrete conditions, so the discrete
    observer is exact (the continuous one is only the source of N and L).
    """
    return observer_from_free(Ad, Bd, C, F, linalg.expm(obs.N * dt), obs.L, dt)


def build_controller(design: Design, params: dict) -> FOSMC:
    params = merge_defaults(FO_SMC_PARAMS, params)
    rl = params["control.rate_limit"]
    return FOSMC(
        design.observer,
        design.surface,
        design.GB,
        design.nq,
        u_max=params["control.u_max"],
        boundary_layer=params["control.boundary_layer"],
        rate_limit=rl if rl > 0.0 else math.inf,
        x0_map=design.x0_map(),
    )


def build_reference(params: dict) -> Reference:
    params = merge_defaults(FO_SMC_PARAMS, params)
    mode = params["reference.mode"]
    return Reference(
        mode="regulation" if mode == "topic" else mode,
        target=params["reference.target"],
        initial=params["reference.initial"],
        step_time=params["reference.step_time"],
        rate=params["reference.rate"],
    )


def build_plant(params: dict):
    from flexlink_sim.plant import Plant

    params = merge_defaults(PLANT_PARAMS, params)
    rate = params["rate_hz"]
    if not (rate > 0.0 and math.isfinite(rate)):
        raise ConfigError(f"rate_hz must be positive; got {rate!r}")
    n = params["model.modes"]
    md = modal_from_params(params, n)
    return Plant(
        md,
        1.0 / rate,
        params["initial_state"],
        u_max=params["u_max"],
        noise_std=tuple(params["noise_std"]),
        quantization=params["quantization"],
        disturbance=params["disturbance"],
        seed=params["seed"],
    )

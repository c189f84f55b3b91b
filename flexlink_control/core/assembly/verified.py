"""A verified FO-SMC design and its figures of merit (what :func:`~flexlink_control.core.
assembly.builder.build_design` returns and ``flexlink design`` prints).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flexlink_control.core.design import (
    DampingScan,
    DarouachTest,
    FunctionalObserver,
    GainScan,
    NoiseGain,
    SlidingSurface,
    Verification,
    rest_state_map,
)
from flexlink_control.core.model import StateSpace

__all__ = ["Design", "LATE_PERIODS"]


#: The command delays [periods] a design is checked with (the loop's hold allows the answers as
#: late as the design is stable with: :attr:`Design.late_periods`)
LATE_PERIODS = 3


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
    darouach: DarouachTest
    gain_scan: GainScan  # closed loop (truth if checked) with the control scaled by 0.02..1
    rho_delays: tuple  # spectral radius (truth if checked), the command 1..3 periods late
    friction_scan: DampingScan  # ... with viscous hub damping 1e-3..1e4 J omega_1 added
    noise: NoiseGain  # torque std per rad of measurement noise (truth if checked)
    observer_model: StateSpace  # what the observer is designed on (with d if it estimates one)
    Fo: np.ndarray  # the functional the observer estimates (F, or [F1 -1; Gamma 0] with d)

    @property
    def rho_delay(self) -> float:
        """The spectral radius with the command one period late."""
        return self.rho_delays[0]

    @property
    def late_periods(self) -> int:
        """The most periods the command may act late, every delay up to it stable (0: none)."""
        return next(
            (d for d, r in enumerate(self.rho_delays) if not r < 1.0), len(self.rho_delays)
        )

    @property
    def estimates_disturbance(self) -> bool:
        """Whether the observer estimates a constant input disturbance."""
        return self.observer_model.nstates > self.design_model.nstates

    @property
    def GB(self) -> float:
        """Gamma B of the design model (the law divides by it)."""
        return self.surface.GB(self.design_model.B)

    @property
    def nq(self) -> int:
        """Generalised coordinates of the design model (modes + 1)."""
        return self.design_model.nmodes + 1

    @property
    def conditionally_stable(self) -> bool:
        """Stable at full gain but unstable for some smaller loop gain (saturation can then lock
        it into oscillation).
        """
        return bool(self.gain_scan.unstable_gains)

    def gain_scan_summary(self) -> str:
        """One line: the loop gains (saturation) for which the loop is unstable, if any."""
        g = self.gain_scan
        if not g.unstable_gains:
            return (
                f"stable for every loop gain {min(g.gains):g}..1 "
                "(no saturation-induced oscillation predicted)"
            )
        bad = g.unstable_gains
        return (
            f"conditionally stable: unstable for loop gains {min(bad):.3g}..{max(bad):.3g} "
            "(saturation can lock the loop into a saturated oscillation from large errors; "
            "docs/design.md)"
        )

    def friction_scan_summary(self) -> str:
        """One line: the viscous hub dampings for which the loop is unstable, if any."""
        f = self.friction_scan
        lo, hi = min(f.damping), max(f.damping)
        if f.stable:
            return (
                f"stable for every viscous hub damping {lo:.3g}..{hi:.3g} N m s/rad "
                "(no limit cycle predicted while the hub slides)"
            )
        bad = f.unstable_damping
        return (
            f"unstable for viscous hub damping {min(bad):.3g}..{max(bad):.3g} N m s/rad "
            f"(spectral radius up to {f.worst:.6f}): Coulomb friction on the hub is predicted to "
            "make it hunt (a limit cycle; docs/design.md)"
        )

    def x0_map(self) -> np.ndarray:
        """eta_0 = T x_rest(y): the observer's start from the first measurement (d = 0)."""
        rest = rest_state_map(self.design_model.C)
        if self.estimates_disturbance:
            rest = np.vstack([rest, np.zeros((1, rest.shape[1]))])
        return self.observer.T @ rest

    def report(self) -> dict:
        """Everything ``flexlink design --json`` prints."""
        o = self.observer

        def m(a):
            return np.asarray(a).tolist()

        return {
            "valid": True,
            "dt": self.dt,
            "observer_order": o.order,
            "estimates_disturbance": self.estimates_disturbance,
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
            "spectral_radius_one_sample_delay": self.rho_delay,
            "spectral_radius_command_late_periods": list(self.rho_delays),
            "hub_friction_scan": {
                "damping_N_m_s_per_rad": list(self.friction_scan.damping),
                "spectral_radius": list(self.friction_scan.rho),
                "unstable_damping": list(self.friction_scan.unstable_damping),
                "hunting_predicted": not self.friction_scan.stable,
            },
            "noise_to_torque_h2": {
                "hub": self.noise.hub,
                "tip": self.noise.tip,
                "both": self.noise.both,
                "torque_std_at_1mrad": self.noise.torque_std(1e-3),
            },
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
                "stable_down_to_gain": self.gain_scan.stable_down_to,
                "unstable_gains": list(self.gain_scan.unstable_gains),
                "conditionally_stable": self.conditionally_stable,
            },
            "order_q_darouach": {
                "feasible": self.darouach.feasible,
                "unstable_N_eigenvalues": [
                    [z.real, z.imag] for z in np.atleast_1d(self.darouach.unstable_eigenvalues)
                ],
            },
        }

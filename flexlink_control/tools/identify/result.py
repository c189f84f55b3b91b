"""The identified table model: values, standard errors, fit quality, the model file."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from flexlink_control.core.model import ModalData, modal_from_table
from flexlink_control.core.model.actuator import TORQUE, Actuator
from flexlink_control.tools.identify.recording import white_noise_std


@dataclass
class Identification:
    """The identified table model, its standard errors and the fit quality."""

    J: float
    omega: np.ndarray
    zeta: np.ndarray
    phi_prime_0: np.ndarray
    phi_tip: np.ndarray
    length: float
    stderr: dict
    vaf: dict  # variance accounted for per output [%]
    fit_modes: int  # modes in the fit (the requested ones and those above them)
    rms_residual: dict  # per output [rad]
    decimation: int
    band_hz: tuple[float, float]
    seconds: float
    samples: int
    dt: float
    extra: dict = field(default_factory=dict)
    #: the fit's residuals per output (theta_c, theta_t) [rad], for the figures
    residuals: dict = field(default_factory=dict, repr=False)
    #: a voltage-driven arm's equivalent motor (R_m 1 Ohm, k_t the gain, k_m the damping per
    #: unit gain, no gears): the identified gain and damping, not the motor's parts
    actuator: Actuator = TORQUE
    #: the fitted modes above the requested ones that the recording determines (omega, zeta,
    #: phi_prime_0, phi_tip and their ``stderr``, lowest first; empty: none): left out of the
    #: model asked for, a plan or a prediction on it misses what they do (:meth:`with_above`)
    above: dict = field(default_factory=dict)
    #: what :func:`~flexlink_control.tools.identify.validation.validate` needs of the fit (its
    #: modes, nonlinear and linear parameters, delay, motor and friction terms); not saved
    fit_state: dict | None = field(default=None, repr=False)

    @property
    def nmodes(self) -> int:
        """Number of identified modes."""
        return int(self.omega.size)

    @property
    def nabove(self) -> int:
        """Number of determined modes above the requested ones."""
        return int(np.size(self.above.get("omega", ())))

    def with_above(self) -> Identification:
        """The model with the determined modes above the requested ones appended (the arm's
        model for its plant file and the design's truth); the same when there are none.
        """
        if not self.nabove:
            return self
        a = self.above

        def cat(x, y):
            return np.concatenate([np.asarray(x, dtype=float), np.asarray(y, dtype=float)])

        stderr = dict(self.stderr)
        for k, v in a["stderr"].items():
            stderr[k] = cat(self.stderr[k], v)
        return dataclasses.replace(
            self,
            omega=cat(self.omega, a["omega"]),
            zeta=cat(self.zeta, a["zeta"]),
            phi_prime_0=cat(self.phi_prime_0, a["phi_prime_0"]),
            phi_tip=cat(self.phi_tip, a["phi_tip"]),
            stderr=stderr,
            above={},
            extra=dict(self.extra, requested_modes=self.nmodes),
        )

    def sensor_noise(self, tip_signal: str = "angle") -> tuple[float, float]:
        """The sensors' noise std (hub, tip channel), apart from what the model misses: the
        white part of the fit's residuals (:func:`white_noise_std`, their second difference:
        friction, drift and a slow misfit hardly reach it), and for a quantised channel at
        least its step / sqrt(12) (the encoder's quantisation counted as noise). With a
        deflection sensor the tip angle was theta_c + alpha, so alpha's residual is the
        difference of the two. Without residuals, their rms (an upper bound).

        Parameters
        ----------
        tip_signal : str
            What the tip channel measured: angle, or deflection.
        """
        r = self.residuals
        if not r:
            return float(self.rms_residual["theta_c"]), float(self.rms_residual["theta_t"])
        q = self.extra.get("quantum_rad", {})
        hub = max(white_noise_std(r["theta_c"]), q.get("theta_c", 0.0) / math.sqrt(12.0))
        res_t = r["theta_t"] - r["theta_c"] if tip_signal == "deflection" else r["theta_t"]
        tip = max(white_noise_std(res_t), q.get("theta_t", 0.0) / math.sqrt(12.0))
        return float(hub), float(tip)

    def modal(self) -> ModalData:
        """The identified model as the package's modal data (table source)."""
        md = modal_from_table(
            self.omega, self.phi_prime_0, self.phi_tip, J=self.J, length=self.length, zeta=0.0
        )
        return ModalData(
            omega=md.omega,
            phi_prime_0=md.phi_prime_0,
            phi_tip=md.phi_tip,
            J=md.J,
            length=md.length,
            zeta=np.asarray(self.zeta, dtype=float).copy(),
            actuator=self.actuator,
        )

    def params(self) -> dict:
        """The parameters-file fragment (flat ``model.*`` keys)."""
        return {
            "model.source": "table",
            "model.modes": self.nmodes,
            "model.J": float(self.J),
            "model.length": float(self.length),
            "model.omega": [float(v) for v in self.omega],
            "model.zeta": [float(v) for v in self.zeta],
            "model.phi_prime_0": [float(v) for v in self.phi_prime_0],
            "model.phi_tip": [float(v) for v in self.phi_tip],
            **(self.actuator.params() if self.actuator.motor else {}),
        }

    def to_json(self) -> dict:
        """The same keys without the prefix, lists per mode, with uncertainties and fit quality."""
        return {
            "J": float(self.J),
            "omega": [float(v) for v in self.omega],
            "zeta": [float(v) for v in self.zeta],
            "phi_prime_0": [float(v) for v in self.phi_prime_0],
            "phi_tip": [float(v) for v in self.phi_tip],
            "length": float(self.length),
            "stderr": {
                k: (float(v) if np.ndim(v) == 0 else [float(x) for x in v])
                for k, v in self.stderr.items()
            },
            "vaf_percent": {k: float(v) for k, v in self.vaf.items()},
            "rms_residual_rad": {k: float(v) for k, v in self.rms_residual.items()},
            "fit_modes": int(self.fit_modes),
            "modes_above": {
                k: (
                    {kk: [float(x) for x in vv] for kk, vv in v.items()}
                    if k == "stderr"
                    else [float(x) for x in v]
                )
                for k, v in self.above.items()
            },
            "decimation": int(self.decimation),
            "excited_band_hz": [float(self.band_hz[0]), float(self.band_hz[1])],
            "samples": int(self.samples),
            "dt": float(self.dt),
            "seconds": float(self.seconds),
            **self.extra,
        }


#: how each estimate scales with the time base: a period taken (1 + e) too long gives omega /
#: (1 + e), J (1 + e)^2 (J theta'' = u), phi'(0) and phi(l) / (1 + e) (residues / (1 + e)^2)
_TIME_BASE_POWER = {"J": 2.0, "omega": 1.0, "phi_prime_0": 1.0, "phi_tip": 1.0}


def _with_time_base(stderr: dict, values: dict, rel: float) -> dict:
    """The fit's standard errors with the period's relative standard error ``rel`` added in
    quadrature (independent of the fit's noise); zeta does not depend on the time base.
    """
    if not rel > 0.0:
        return stderr
    out = dict(stderr)
    for k, pw in _TIME_BASE_POWER.items():
        v = np.abs(np.asarray(values[k], dtype=float)) * pw * rel
        se = np.hypot(np.asarray(stderr[k], dtype=float), v)
        out[k] = float(se) if np.ndim(se) == 0 else se
    return out

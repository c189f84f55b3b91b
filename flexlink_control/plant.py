"""The plant: exact zero-order-hold simulation of the n-mode flexible link.

``x_{k+1} = Ad x_k + Bd (sat(u_k) + d_k)`` with ``Ad = exp(A h)``; the
measurement is ``y_k = C x_k`` plus optional Gaussian noise and quantisation.
Exact for a torque held constant over each sample, as a hardware amplifier
driven at the control rate does.  Nothing here imports ROS.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import paper
from .errors import ConfigError
from .model import ModalData, state_space

__all__ = ["Plant", "GroundTruth", "PAPER_X0"]

#: The paper's initial state X(0) for the 5-mode simulation (section IV).
PAPER_X0 = paper.X0


@dataclass
class GroundTruth:
    theta: float
    p: np.ndarray
    tip_deflection: float  # w(l, t) = sum phi_i(l) p_i [m]
    theta_c: float  # noise-free
    theta_t: float  # noise-free


class Plant:
    """n-mode flexible link with torque saturation, noise, quantisation and disturbance.

    Parameters
    ----------
    modal : ModalData
        Modal source; all its modes are simulated unless ``nmodes`` is given.
    dt : float
        Sample period [s].
    x0 : sequence of float
        Initial state (2 n + 2 values); shorter sequences are zero-padded,
        longer ones are an error.
    u_max : float
        Torque saturation [N m].
    noise_std : (float, float)
        Standard deviation of the measurement noise on theta_c, theta_t [rad].
    quantization : float
        Encoder resolution [rad]; 0 for none.
    disturbance : float
        Constant disturbance torque [N m] added after saturation.
    seed : int
        Seed of the noise generator.
    """

    def __init__(
        self,
        modal: ModalData,
        dt: float,
        x0=PAPER_X0,
        *,
        nmodes: int | None = None,
        u_max: float = 0.5,
        noise_std: tuple[float, float] = (0.0, 0.0),
        quantization: float = 0.0,
        disturbance: float = 0.0,
        seed: int = 0,
    ) -> None:
        self.modal = modal if nmodes is None else modal.truncated(nmodes)
        self.ss = state_space(self.modal)
        nx = self.ss.nstates
        if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0.0):
            raise ConfigError(f"plant dt must be positive; got {dt!r}")
        x0 = np.asarray(x0, dtype=float).ravel()
        if x0.size > nx:
            raise ConfigError(f"initial_state has {x0.size} values but the plant has {nx} states")
        if not np.all(np.isfinite(x0)):
            raise ConfigError("initial_state must hold only finite numbers")
        if not u_max > 0.0:
            raise ConfigError(f"u_max must be positive; got {u_max!r}")
        ns = np.asarray(noise_std, dtype=float)
        if ns.shape != (2,) or np.any(ns < 0.0) or not np.all(np.isfinite(ns)):
            raise ConfigError(f"noise_std must be two non-negative numbers; got {noise_std!r}")
        if not (quantization >= 0.0 and math.isfinite(quantization)):
            raise ConfigError(f"quantization must be >= 0; got {quantization!r}")
        if not math.isfinite(disturbance):
            raise ConfigError(f"disturbance must be finite; got {disturbance!r}")
        self.dt = float(dt)
        self.Ad, self.Bd = self.ss.discretize(self.dt)
        self._b = np.ascontiguousarray(self.Bd[:, 0])
        self._x0 = np.zeros(nx)
        self._x0[: x0.size] = x0
        self.x = self._x0.copy()
        self._xn = np.zeros(nx)
        self.u_max = float(u_max)
        self.noise_std = ns
        self.quantization = float(quantization)
        self.disturbance = float(disturbance)
        self._seed = seed
        self._rng = np.random.default_rng(seed)
        self._c0 = np.ascontiguousarray(self.ss.C[0])
        self._c1 = np.ascontiguousarray(self.ss.C[1])
        self.k = 0

    @property
    def nstates(self) -> int:
        return self.ss.nstates

    @property
    def t(self) -> float:
        return self.k * self.dt

    @classmethod
    def from_config(cls, cfg) -> "Plant":
        """The plant of a :class:`~flexlink_control.config.PlantConfig`."""
        return cls(
            cfg.model.modal(cfg.modes),
            cfg.dt,
            cfg.initial_state,
            u_max=cfg.u_max,
            noise_std=cfg.noise_std,
            quantization=cfg.quantization,
            disturbance=cfg.disturbance,
            seed=cfg.seed,
        )

    def reset(self) -> None:
        """Back to the initial state, with the noise generator re-seeded (a run repeats)."""
        self.x[:] = self._x0
        self.k = 0
        self._rng = np.random.default_rng(self._seed)

    def noise_samples(self, n: int) -> np.ndarray:
        """The next n measurement-noise pairs (n x 2), as n calls of measure() would draw them."""
        return self._rng.standard_normal((int(n), 2)) * self.noise_std

    @property
    def noisy(self) -> bool:
        return bool(self.noise_std[0] > 0.0 or self.noise_std[1] > 0.0)

    def quantize(self, y: float) -> float:
        """An angle as the encoder reports it (``quantization`` 0: unchanged)."""
        q = self.quantization
        return q * round(y / q) if q > 0.0 else y

    def saturate(self, u: float) -> float:
        """The torque the actuator applies for a command ``u``."""
        um = self.u_max
        return um if u > um else (-um if u < -um else float(u))

    def load_state(self, x: np.ndarray, samples: int) -> None:
        """Set the state after ``samples`` more samples were simulated elsewhere (fused loop)."""
        self.x[:] = x
        self.k += int(samples)

    def measure(self) -> tuple[float, float]:
        """theta_c, theta_t at the current sample (noise and quantisation applied)."""
        yc = float(self._c0 @ self.x)
        yt = float(self._c1 @ self.x)
        if self.noisy:
            nz = self._rng.standard_normal(2) * self.noise_std
            yc += float(nz[0])
            yt += float(nz[1])
        return self.quantize(yc), self.quantize(yt)

    def step(self, u: float) -> float:
        """Advance one sample with torque u held; returns the torque applied (saturated)."""
        ua = self.saturate(u)
        np.dot(self.Ad, self.x, out=self._xn)
        self._xn += self._b * (ua + self.disturbance)
        self.x, self._xn = self._xn, self.x
        self.k += 1
        return ua

    def truth(self) -> GroundTruth:
        n = self.modal.nmodes
        p = self.x[1 : n + 1].copy()
        return GroundTruth(
            theta=float(self.x[0]),
            p=p,
            tip_deflection=float(self.modal.phi_tip @ p),
            theta_c=float(self._c0 @ self.x),
            theta_t=float(self._c1 @ self.x),
        )

"""The excitation law for identification: a collocated PD on the hub plus a test torque.

Per sample k (time ``t = k h`` from the first measurement):

* ``u_pd = kp (theta_set - theta_c) - kd w_c`` with ``w_c`` the hub rate from a first-order
  filtered difference (cut-off ``derivative_cutoff_hz``);
* during ``[hold_before, hold_before + duration)`` the test torque is added: a logarithmic chirp
  (``scipy.signal.chirp``) or a multisine (log-spaced lines with Schroeder phases, Schroeder
  1970) over ``[f_low, f_high]`` Hz, scaled to the peak ``amplitude``;
* ``u_applied = clip(u, -u_max, u_max)``; after ``hold_after`` more seconds of the PD alone the
  sequence is ``finished`` (the node then stops).

The collocated PD (torque and angle at the same place, positive gains) is passive and keeps any
arm of this kind stable; it need not be known to identify the arm (the torque is recorded).

The class has the control-law interface of :class:`~flexlink_control.core.laws.controller.FOSMC`
(``initialised``, ``reset``, ``step``, ``u_max``), so the same safety loop and node shell run it.
Nothing here imports ROS.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import signal

from flexlink_control.core.errors import ConfigError
from flexlink_control.core.laws.controller import StepResult
from flexlink_control.core.params import section

__all__ = ["ExcitationConfig", "Excitation", "excitation_torque"]


@dataclass(frozen=True)
class ExcitationConfig:
    """``excite.*`` and ``control.u_max`` (SI units)."""

    kp: float = 1.0
    kd: float = 0.2
    derivative_cutoff_hz: float = 50.0
    set_angle: float = 0.0
    relative: bool = True  # set_angle about the first measured hub angle
    waveform: str = "chirp"  # chirp | multisine
    f_low: float = 0.2
    f_high: float = 100.0
    amplitude: float = 0.3
    duration: float = 20.0
    hold_before: float = 1.0
    hold_after: float = 2.0
    lines: int = 200  # multisine lines
    # the friction experiment (waveform: friction, flexlink_control.core.laws.frictiontest)
    friction_speeds: tuple = (0.08, 0.16, 0.24)
    friction_cruise_time: float = 3.0
    friction_accel_time: float = 1.0
    friction_settle: float = 1.5
    friction_kp: float = 3.0
    friction_kd: float = 1.0
    friction_cutoff_hz: float = 5.0
    friction_repeats: int = 2
    breakaway_rate: float = 0.003
    breakaway_motion: float = 0.0002
    breakaway_quiet: float = 1.0
    breakaway_max: float = 0.1
    seed: int = 0
    u_max: float = 0.5

    @classmethod
    def from_params(cls, p) -> "ExcitationConfig":
        """``excite.*`` (every field but the seed) and ``control.u_max`` of validated flat
        parameters (excite's node schema).

        Parameters
        ----------
        p : mapping
            Validated flat parameters.
        """
        return section(cls, p, "excite.", u_max=p["control.u_max"])

    def __post_init__(self) -> None:
        """Check the excitation's parameters (ConfigError)."""
        for name in ("kp", "kd", "derivative_cutoff_hz", "f_low", "f_high", "duration", "u_max"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise ConfigError(f"excite.{name} must be positive; got {v!r}")
        for name in ("hold_before", "hold_after"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ConfigError(f"excite.{name} must be >= 0; got {v!r}")
        if self.waveform not in ("chirp", "multisine", "friction"):
            raise ConfigError(
                "excite.waveform must be 'chirp', 'multisine' or 'friction'; got "
                f"{self.waveform!r}"
            )
        if self.waveform == "friction":
            self._check_friction()
        if not self.f_low < self.f_high:
            raise ConfigError(
                f"excite.f_low ({self.f_low:g} Hz) must be below excite.f_high "
                f"({self.f_high:g} Hz)"
            )
        if not (math.isfinite(self.amplitude) and 0.0 < self.amplitude < self.u_max):
            raise ConfigError(
                f"excite.amplitude must be in (0, control.u_max = {self.u_max:g}) N m, leaving "
                f"room for the holding PD; got {self.amplitude!r}"
            )
        if self.lines < 1:
            raise ConfigError(f"excite.lines must be >= 1; got {self.lines!r}")

    def _check_friction(self) -> None:
        """The friction experiment's parameters (ConfigError)."""
        if not self.friction_speeds or min(self.friction_speeds) <= 0.0:
            raise ConfigError(
                f"excite.friction_speeds must be positive speeds; got {list(self.friction_speeds)}"
            )
        positive = (
            "friction_cruise_time",
            "friction_accel_time",
            "friction_kp",
            "friction_kd",
            "friction_cutoff_hz",
            "breakaway_rate",
            "breakaway_motion",
            "breakaway_quiet",
        )
        for name in positive:
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise ConfigError(f"excite.{name} must be positive; got {v!r}")
        if not self.breakaway_max < self.u_max:
            raise ConfigError(
                f"excite.breakaway_max ({self.breakaway_max:g} N m) must be below control.u_max "
                f"({self.u_max:g} N m)"
            )

    def check_rate(self, dt: float) -> None:
        """The band must lie below the Nyquist frequency of the loop rate.

        Parameters
        ----------
        dt : float
            The loop's period [s].
        """
        nyq = 0.5 / dt
        if self.waveform != "friction" and self.f_high >= nyq:
            raise ConfigError(
                f"excite.f_high ({self.f_high:g} Hz) must be below the Nyquist frequency "
                f"{nyq:g} Hz of rate_hz"
            )

    @property
    def total(self) -> float:
        """Seconds from the first measurement to the end of the sequence."""
        return self.hold_before + self.duration + self.hold_after


def excitation_torque(cfg: ExcitationConfig, dt: float) -> np.ndarray:
    """The test torque of every sample of the excitation window (peak ``amplitude``).

    Parameters
    ----------
    cfg : ExcitationConfig
        The sequence.
    dt : float
        The period [s].
    """
    n = int(round(cfg.duration / dt))
    t = np.arange(n) * dt
    if cfg.waveform == "chirp":
        x = signal.chirp(t, cfg.f_low, cfg.duration, cfg.f_high, method="logarithmic", phi=-90)
    else:
        f = np.geomspace(cfg.f_low, cfg.f_high, cfg.lines)
        k = np.arange(1, cfg.lines + 1)
        ph = -math.pi * k * (k - 1) / cfg.lines  # Schroeder phases: a low crest factor
        x = np.zeros(n)
        for fi, pi in zip(f, ph, strict=True):
            x += np.cos(2.0 * math.pi * fi * t + pi)
    peak = float(np.max(np.abs(x))) if n else 1.0
    return cfg.amplitude * x / (peak if peak > 0.0 else 1.0)


class Excitation:
    """PD hold plus test torque, one step per sample (see the module docstring).

    Parameters
    ----------
    cfg : ExcitationConfig
        The sequence.
    dt : float
        The period [s].
    """

    def __init__(self, cfg: ExcitationConfig, dt: float) -> None:
        cfg.check_rate(dt)
        self.cfg = cfg
        self.dt = float(dt)
        self.u_max = float(cfg.u_max)
        self._test = excitation_torque(cfg, dt)
        self._k0 = int(round(cfg.hold_before / dt))
        self._kend = int(round(cfg.total / dt))
        a = math.exp(-2.0 * math.pi * cfg.derivative_cutoff_hz * dt)
        self._a = a
        self.k = 0
        self.set_angle: float | None = None
        self._prev = 0.0
        self._w = 0.0
        self.initialised = False

    @property
    def finished(self) -> bool:
        """Whether the sequence has ended."""
        return self.k >= self._kend

    @property
    def phase(self) -> str:
        """The part of the sequence now: hold_before, test, hold_after or done."""
        if self.k < self._k0:
            return "hold_before"
        if self.k < self._k0 + self._test.size:
            return "excite"
        return "hold_after" if not self.finished else "finished"

    def reset(self, y=None) -> None:
        """Restart the rate filter from measurement y; the sequence and set angle continue.

        Parameters
        ----------
        y : (float, float), optional
            The first measurement (not used: the sequence starts from its beginning).
        """
        self._w = 0.0
        if y is None:
            self.initialised = False
            return
        yc = float(y[0])
        if self.set_angle is None:
            self.set_angle = self.cfg.set_angle + (yc if self.cfg.relative else 0.0)
        self._prev = yc
        self.initialised = True

    def step(
        self,
        theta_c: float,
        theta_t: float,
        theta_d: float = 0.0,
        dtheta_d: float = 0.0,
        ddtheta_d: float = 0.0,
        *higher: float,
    ) -> StepResult:
        """One sample; the reference arguments are ignored (the set angle is the reference).

        Parameters
        ----------
        theta_c, theta_t : float
            The measured hub and tip angles [rad].
        theta_d, dtheta_d, ddtheta_d : float
            The reference and its first two derivatives.
        higher : float
            Further derivatives of the reference (not used).
        """
        if not self.initialised:
            self.reset((theta_c, theta_t))
        a = self._a
        self._w = a * self._w + (1.0 - a) * (theta_c - self._prev) / self.dt
        self._prev = theta_c
        e = self.set_angle - theta_c
        u_pd = self.cfg.kp * e - self.cfg.kd * self._w
        j = self.k - self._k0
        u_test = float(self._test[j]) if 0 <= j < self._test.size else 0.0
        u = u_pd + u_test
        um = self.u_max
        ua = um if u > um else (-um if u < -um else u)
        if self.finished:
            u = ua = 0.0
        self.k += 1
        return StepResult(u=u, u_applied=ua, sigma=u_test, g0=u_pd, g1=self.set_angle)

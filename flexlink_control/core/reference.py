"""Reference generators: theta_d(t) with its first and second derivatives [rad, rad/s, rad/s^2].

* ``regulation``: theta_d = target (the paper uses pi/4);
* ``tracking``: the paper's theta_d(t) = exp(-t/2) sin t + 1 - exp(-t/2);
* ``step``: ``initial`` until ``step_time``, then ``target``;
* ``ramp``: from ``initial`` at ``rate`` rad/s until ``target`` is reached.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from flexlink_control.core.errors import ConfigError

__all__ = ["Reference", "REFERENCE_MODES"]

REFERENCE_MODES = ("regulation", "tracking", "step", "ramp")
#: Seconds of a reference that its envelope scans (every shipped move is over well before).
ENVELOPE_HORIZON = 20.0


@dataclass(frozen=True)
class Reference:
    """A step or a smooth move of theta_d with its derivatives, as the law reads it."""

    mode: str = "regulation"
    target: float = math.pi / 4
    initial: float = 0.0
    step_time: float = 0.0
    rate: float = 0.5

    def __post_init__(self) -> None:
        """Check the reference's parameters (ConfigError)."""
        if self.mode not in REFERENCE_MODES:
            raise ConfigError(
                f"reference.mode must be one of {', '.join(REFERENCE_MODES)}; got {self.mode!r}"
            )
        for name in ("target", "initial", "step_time", "rate"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v):
                raise ConfigError(f"reference.{name} must be a finite number; got {v!r}")
        if self.mode == "ramp" and self.rate <= 0.0:
            raise ConfigError(f"reference.rate must be positive for a ramp; got {self.rate!r}")

    def __call__(self, t: float) -> tuple[float, float, float]:
        """(theta_d, theta_d', theta_d'') at t."""
        m = self.mode
        if m == "regulation":
            return self.target, 0.0, 0.0
        if m == "tracking":
            return self.full(t)[:3]
        if m == "step":
            return (self.target if t >= self.step_time else self.initial), 0.0, 0.0
        # ramp
        span = self.target - self.initial
        dur = abs(span) / self.rate
        if t >= dur:
            return self.target, 0.0, 0.0
        return (
            self.initial + math.copysign(self.rate, span) * t,
            math.copysign(self.rate, span),
            0.0,
        )

    def full(self, t: float) -> tuple[float, float, float, float, float]:
        """theta_d and its first four derivatives at t (the quasi-static feedforward of
        ``reference.feedforward`` needs the third and fourth). The tracking reference
        1 + exp(-t/2) (sin t - 1): its k-th derivative is exp(-t/2) g_k(t) with g_0 = sin t - 1
        and g_{k+1} = g_k' - g_k / 2. Step and ramp: their derivatives between the corners
        (zero beyond the rate).

        Parameters
        ----------
        t : float
            Time from the start [s].
        """
        if self.mode != "tracking":
            th, d1, d2 = self(t)
            return th, d1, d2, 0.0, 0.0
        e = math.exp(-0.5 * t)
        s, c = math.sin(t), math.cos(t)
        return (
            e * s + 1.0 - e,
            e * (c - 0.5 * s) + 0.5 * e,
            e * (-s - c + 0.25 * s) - 0.25 * e,
            e * (1.375 * s - 0.25 * c + 0.125),
            e * (1.5 * c - 0.4375 * s - 0.0625),
        )

    def envelope(self) -> tuple[float, float, float]:
        """(lowest, highest, fastest |theta_d'|) of the reference over its first
        :data:`ENVELOPE_HORIZON` seconds: the move it asks for (the consistency monitor's
        runaway limits).
        """
        dt = 0.001
        n = int(round(ENVELOPE_HORIZON / dt)) + 1
        lo = hi = self(0.0)[0]
        vmax = 0.0
        for k in range(0, n, 10):
            th, v, _ = self(k * dt)
            lo, hi, vmax = min(lo, th), max(hi, th), max(vmax, abs(v))
        return lo, hi, vmax

"""What a running loop does that nobody asked for: a torque at its limit for long, and an
oscillation after it had settled (a limit cycle).

The guards of :mod:`flexlink_control.core.guards.safety` stop the arm on faults; these are not
faults (a long move may saturate, friction may make a loop hunt by a mrad), but a user at the rig
wants to hear of them while they happen: fo_smc says them once each at WARNING and on
/diagnostics (docs/safety.md, "Nodes that speak"). Cheap per sample: a few comparisons.
"""

from __future__ import annotations

__all__ = ["LoopWatch"]


class LoopWatch:
    """Per sample: the tip's error from its reference and the command; :meth:`step` returns a
    message when something starts (None otherwise), :attr:`active` what is going on now.

    * **saturated**: ``|u|`` at ``u_max`` for ``sat_time`` seconds without a break;
    * **limit cycle**: once within ``settle_tol`` of the reference for ``settle_time``, the
      error swings beyond ``cycle_amp`` on both sides ``cycle_swings`` times (half-cycles) within
      ``cycle_time``; the frequency and amplitude are said. It ends when the loop settles again.

    Parameters
    ----------
    dt : float
        The control period [s].
    u_max : float
        The command limit.
    settle_tol : float
        Settled: within this of the reference [rad] ...
    settle_time : float
        ... for this long [s].
    cycle_amp : float
        A swing of the error beyond this [rad] on either side counts.
    cycle_swings : int
        Half-cycles (beyond ``cycle_amp``, alternating sides) that make a limit cycle ...
    cycle_time : float
        ... within this long [s].
    sat_time : float
        At u_max this long [s] without a break is said.
    """

    def __init__(
        self,
        dt: float,
        u_max: float,
        *,
        settle_tol: float = 1e-3,
        settle_time: float = 0.5,
        cycle_amp: float = 5e-3,
        cycle_swings: int = 4,
        cycle_time: float = 3.0,
        sat_time: float = 1.0,
    ) -> None:
        self.dt = float(dt)
        self.u_sat = 0.999 * float(u_max)
        self.settle_tol = float(settle_tol)
        self.settle_n = max(1, int(round(settle_time / dt)))
        self.cycle_amp = float(cycle_amp)
        self.cycle_swings = int(cycle_swings)
        self.cycle_n = max(1, int(round(cycle_time / dt)))
        self.sat_n = max(1, int(round(sat_time / dt)))
        self.reset()

    def reset(self) -> None:
        """A new move or a new run: nothing settled, nothing going on."""
        self.k = 0
        self.settled_at: int | None = None  # sample at which it first settled
        self._within = 0
        self._sat = 0
        self._side = 0  # the side of the last swing beyond cycle_amp (+1 / -1)
        self._swings: list[int] = []  # samples of the recent half-cycles
        self._peak = 0.0
        self.active: dict[str, str] = {}
        self.events = 0

    def step(self, err: float, u: float) -> str | None:
        """One sample: the tip's error from its reference [rad] and the command.

        Parameters
        ----------
        err : float
            theta_t minus the reference's tip angle [rad].
        u : float
            The command sent.
        """
        k = self.k = self.k + 1
        said = self._saturation(u)
        a = -err if err < 0.0 else err
        if a <= self.settle_tol:
            self._within += 1
            if self._within >= self.settle_n:
                if self.settled_at is None:
                    self.settled_at = k
                self.active.pop("limit_cycle", None)
                self._swings.clear()
                self._side = 0
        else:
            self._within = 0
        if self.settled_at is None:
            return said
        return self._swing(k, err, a) or said

    def _saturation(self, u: float) -> str | None:
        """At the limit for long: said once per stretch at the limit."""
        if u >= self.u_sat or u <= -self.u_sat:
            self._sat += 1
            if self._sat == self.sat_n and "saturated" not in self.active:
                return self._start(
                    "saturated",
                    f"the command has been at u_max for {self.sat_n * self.dt:.2g} s without a "
                    "break (a move too fast for this arm, a blocked arm, or a loop that is not "
                    "held)",
                )
            return None
        if self._sat >= self.sat_n:
            self.active.pop("saturated", None)
        self._sat = 0
        return None

    def _swing(self, k: int, err: float, a: float) -> str | None:
        """After having settled: half-cycles beyond cycle_amp on alternating sides."""
        if a > self._peak:
            self._peak = a
        if a <= self.cycle_amp:
            return None
        side = 1 if err > 0.0 else -1
        if side == self._side:
            return None
        self._side = side
        sw = self._swings
        sw.append(k)
        while sw and k - sw[0] > self.cycle_n:
            sw.pop(0)
        said = None
        if len(sw) >= self.cycle_swings and "limit_cycle" not in self.active:
            span = (sw[-1] - sw[0]) * self.dt
            f = (len(sw) - 1) / (2.0 * span) if span > 0 else float("nan")
            said = self._start(
                "limit_cycle",
                f"oscillating by +-{self._peak * 1e3:.3g} mrad at {f:.2g} Hz after having "
                f"settled at t = {self.settled_at * self.dt:.2f} s (a limit cycle: hub friction, "
                "a gap, or a design at its margin; docs/design.md)",
            )
        self._peak = a
        return said

    def _start(self, key: str, text: str) -> str:
        self.active[key] = text
        self.events += 1
        return text

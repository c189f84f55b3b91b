"""Safety logic around the control law, free of ROS (the fo_smc node is a shell around it).

:class:`SafeLoop` wraps one :class:`~flexlink_control.controller.FOSMC` and decides,
sample by sample, what may be commanded:

* every measurement is checked (finite, stamps strictly increasing, jumps
  plausible); a rejected sample is counted by reason, never reaches the
  observer, and the last command is repeated (a lockstep plant proceeds, a
  hardware driver that expects one command per cycle gets one);
* a watchdog: no valid measurement for ``watchdog_timeout`` seconds makes the
  command the safe torque; when measurements return after more than
  ``reinit_after`` seconds the observer is re-initialised from the first one
  (the rest state), after a shorter gap it simply continues;
* position limits on the tip and hub angles latch a safe stop (the safe
  torque) until :meth:`clear_stop`;
* a non-finite torque is never returned: the safe torque is, and the
  observer is re-initialised.

:class:`SourceLock` decides which publisher of the measurement topic is *the*
sensor: the first one whose messages carry the hub or tip joint. Messages of
other publishers without those joints (other drivers' joints on a shared
/joint_states) are ignored; those with them are refused as a foreign source.
When the locked source has been silent for ``silence`` (fo_smc:
``safety.source_timeout``) and another source speaks, the lock moves to it (a
restarted driver gets a new identity).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from .controller import FOSMC, StepResult

__all__ = ["SafetyConfig", "SafeLoop", "SourceLock", "REJECT_REASONS"]

REJECT_REASONS = (
    "non_finite",
    "missing_joint",
    "stamp_repeated",
    "stamp_out_of_order",
    "implausible_jump",
    "foreign_source",
)


@dataclass(frozen=True)
class SafetyConfig:
    watchdog_timeout: float = 0.01  # s
    reinit_after: float = 0.1  # s: a longer gap restarts the observer from the rest state
    safe_torque: float = 0.0  # N m
    max_jump: float = 0.5  # rad per sample
    tip_limits: tuple[float, float] = (-math.pi, math.pi)
    hub_limits: tuple[float, float] = (-1000.0, 1000.0)  # as the schema: effectively none


@dataclass
class Counters:
    steps: int = 0
    rejected: dict = field(default_factory=lambda: {r: 0 for r in REJECT_REASONS})
    watchdog_trips: int = 0
    non_finite_torque: int = 0
    limit_stops: int = 0
    reinitialisations: int = 0
    resumed_without_reinit: int = 0


class SafeLoop:
    """The control law with its guards; times are seconds on a monotonic clock."""

    def __init__(self, controller: FOSMC, config: SafetyConfig = SafetyConfig()) -> None:
        self.controller = controller
        self.config = config
        self.count = Counters()
        self.last_stamp: int | None = None  # ns
        self.last_y: tuple[float, float] | None = None
        self.last_valid_time: float | None = None
        self.last_valid_time_before: float | None = None
        self.last_command = 0.0
        self.watchdog_tripped = False
        self.stopped: str | None = None  # reason of a latched safe stop
        self.last_result: StepResult | None = None
        self.last_reject: str | None = None
        self.last_reject_time = -math.inf
        self.conflict: str | None = None  # the last foreign-source conflict, for /diagnostics
        self.conflict_time = -math.inf
        self._now = 0.0

    # ------------------------------------------------------------------
    def reject(self, reason: str) -> float:
        self.count.rejected[reason] += 1
        self.last_reject = reason
        self.last_reject_time = self._now
        return self.last_command

    def now_conflicted(self, now: float) -> bool:
        """Whether a foreign-source conflict was seen in the last second."""
        return now - self.conflict_time < 1.0

    def refuse_foreign(self, now: float, conflict: str) -> None:
        """Count a measurement of a foreign source; nothing is commanded in answer to it."""
        self.count.rejected["foreign_source"] += 1
        self.conflict = conflict
        self.conflict_time = now

    def on_measurement(
        self, now: float, stamp_ns: int, yc: float, yt: float, ref: tuple[float, float, float]
    ) -> tuple[float, bool]:
        """Returns (torque to command, whether the controller stepped)."""
        self._now = now
        if not (math.isfinite(yc) and math.isfinite(yt)):
            return self.reject("non_finite"), False
        if self.last_stamp is not None:
            if stamp_ns == self.last_stamp:
                self.count.rejected["stamp_repeated"] += 1
                return self.last_command, False
            if stamp_ns < self.last_stamp:
                return self.reject("stamp_out_of_order"), False
        fresh = self.watchdog_tripped or not self.controller.initialised
        if not fresh and self.last_y is not None:
            mj = self.config.max_jump
            if abs(yc - self.last_y[0]) > mj or abs(yt - self.last_y[1]) > mj:
                return self.reject("implausible_jump"), False
        self.last_stamp = stamp_ns
        self.last_y = (yc, yt)
        self.last_valid_time_before = self.last_valid_time
        self.last_valid_time = now
        if self.watchdog_tripped:
            self.watchdog_tripped = False
            if (
                self.last_valid_time_before is None
                or now - self.last_valid_time_before > self.config.reinit_after
            ):
                self.controller.reset((yc, yt))
                self.count.reinitialisations += 1
            else:
                # A short gap (a stalled process, a hiccup): the observer's state is still close;
                # restarting it from rest would kick a moving arm.
                self.count.resumed_without_reinit += 1
        lo, hi = self.config.tip_limits
        hlo, hhi = self.config.hub_limits
        if self.stopped is None and not (lo <= yt <= hi and hlo <= yc <= hhi):
            self.stopped = f"position limit: theta_t = {yt:.4g} rad, theta_c = {yc:.4g} rad"
            self.count.limit_stops += 1
        if self.stopped is not None:
            self.last_command = self.config.safe_torque
            return self.last_command, False
        r = self.controller.step(yc, yt, *ref)
        self.last_result = r
        self.count.steps += 1
        if not math.isfinite(r.u_applied):
            self.count.non_finite_torque += 1
            self.controller.reset((yc, yt))
            self.count.reinitialisations += 1
            self.last_command = self.config.safe_torque
            return self.last_command, True
        self.last_command = r.u_applied
        return self.last_command, True

    def check_watchdog(self, now: float) -> bool:
        """True when the watchdog has (just or already) tripped: the command is the safe torque."""
        if self.last_valid_time is None:
            return False  # not armed before the first valid measurement
        if not self.watchdog_tripped and now - self.last_valid_time > self.config.watchdog_timeout:
            self.watchdog_tripped = True
            self.count.watchdog_trips += 1
            self.last_command = self.config.safe_torque
        return self.watchdog_tripped

    def rearm(self) -> None:
        """On (re-)activation: no latched stop, the watchdog disarmed until the next sample."""
        self.clear_stop()
        self.watchdog_tripped = False
        self.last_valid_time = None

    def replace_controller(self, controller: FOSMC) -> None:
        """Run ``controller`` from now on, its observer started from the last measurement."""
        controller.reset(self.last_y)
        self.controller = controller

    def clear_stop(self) -> None:
        """Clear a latched safe stop; the observer restarts from the next measurement."""
        self.stopped = None
        self.controller.reset(None)
        self.last_y = None

    def status(self, now: float) -> tuple[int, str]:
        """(level, message) in diagnostic_msgs terms: 0 OK, 1 WARN, 2 ERROR."""
        if self.stopped is not None:
            return 2, f"safe stop: {self.stopped}"
        if self.now_conflicted(now):
            return 2, f"measurement conflict: {self.conflict}"
        if self.watchdog_tripped:
            return (
                2,
                "watchdog: no valid measurement for more than "
                f"{self.config.watchdog_timeout * 1e3:.0f} ms; commanding "
                f"{self.config.safe_torque} N m",
            )
        if self.last_valid_time is None:
            return 1, "waiting for measurements"
        if now - self.last_reject_time < 1.0:
            return 1, f"rejected a measurement in the last second ({self.last_reject})"
        return 0, "running"


class SourceLock:
    """Which publisher of the measurement topic is the sensor (see the module docstring).

    ``silence`` is the time [s] after which a silent locked source may be replaced
    (fo_smc: ``safety.source_timeout``). Sources are compared by an opaque identity (the
    publisher GID); ``None`` means "unknown" and is treated as one source.
    """

    ACCEPT, IGNORE, FOREIGN = "accept", "ignore", "foreign"

    def __init__(self, silence: float) -> None:
        self.silence = silence
        self.source: bytes | None = None
        self.locked = False
        self.last_heard = -math.inf
        self.moves = 0

    def classify(self, source: bytes | None, carries_joints: bool, now: float) -> str:
        """ACCEPT (process it), IGNORE (drop silently) or FOREIGN (refuse and count)."""
        if self.locked and source == self.source:
            self.last_heard = now
            return self.ACCEPT
        if not carries_joints:
            return self.IGNORE
        if not self.locked:
            self.source, self.locked, self.last_heard = source, True, now
            return self.ACCEPT
        if now - self.last_heard > self.silence:
            self.source, self.last_heard = source, now
            self.moves += 1
            return self.ACCEPT
        return self.FOREIGN

    def reset(self) -> None:
        self.source, self.locked, self.last_heard = None, False, -math.inf


def short_id(source: bytes | None) -> str:
    """A publisher GID in hex (all of it: two processes' publishers differ in the prefix, two
    publishers of one process in the suffix)."""
    return "unknown" if source is None else source.hex()

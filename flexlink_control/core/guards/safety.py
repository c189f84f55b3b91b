"""Safety logic around the control law, free of ROS (the fo_smc node is a shell around it).

:class:`SafeLoop` wraps one :class:`~flexlink_control.core.laws.controller.FOSMC` and decides,
sample by sample, what may be commanded:

* every measurement is checked (finite, stamps strictly increasing, jumps plausible); a rejected
  sample is counted by reason, never reaches the observer, and the last command is repeated (a
  lockstep plant proceeds, a driver that expects one command per cycle gets one);
* a watchdog: no valid measurement for ``watchdog_timeout`` seconds makes the command the safe
  torque; when measurements return after more than ``reinit_after`` seconds the observer is
  re-initialised from the first one (the rest state), after a shorter gap it simply continues;
* position limits on the tip and hub angles (measured, and as the consistency monitor predicts
  them) latch a controlled stop until :meth:`clear_stop`: with a
  :class:`~flexlink_control.core.guards.monitor.ConsistencyMonitor`, the hub is braked within
  u_max until the arm is at rest, then the safe torque is commanded (without one, the safe
  torque at once);
* the monitor's own trips latch the same stop: a source that does not answer the commands or
  is frozen (braked on the model, open loop: its measurements are not to be trusted) and a
  runaway (braked on the measurements); so does :meth:`fault` (a second source while running);
* a non-finite torque is never returned: the safe torque is, and the observer re-initialised.

Which publisher is the sensor is :mod:`flexlink_control.core.guards.sourcelock`'s question.
"""

from __future__ import annotations

import math

from flexlink_control.core.guards.brake import Brake
from flexlink_control.core.guards.confirm import DriverCheck
from flexlink_control.core.guards.counts import REJECT_REASONS, Counters, SafetyConfig
from flexlink_control.core.guards.monitor import ConsistencyMonitor
from flexlink_control.core.laws.controller import StepResult
from flexlink_control.core.laws.protocols import ControlLaw

__all__ = ["SafetyConfig", "SafeLoop", "REJECT_REASONS"]


class SafeLoop:
    """The control law with its guards; times are seconds on a monotonic clock.

    Parameters
    ----------
    controller : ControlLaw
        The law (or a baseline with the same ``reset`` / ``step``).
    config : SafetyConfig, optional
        The guards' limits and timeouts (default: the defaults).
    monitor : ConsistencyMonitor, optional
        The consistency monitor (a runaway, a frozen or a foreign source); None for none.
    move : (float, float, float), optional
        The reference's (lowest angle, highest angle [rad], largest speed [rad/s])
        (:meth:`~flexlink_control.core.planning.reference.Reference.envelope`) for the
        monitor's runaway limits; None when the reference is not known in advance (a topic).
    defer_feed : bool
        True: the monitor is fed a step's command only by :meth:`feed_monitor`, which the node
        calls once the command is sent (the monitor's filter is not on the way to the command).
    """

    def __init__(
        self,
        controller: ControlLaw,
        config: SafetyConfig | None = None,
        monitor: ConsistencyMonitor | None = None,
        move: tuple[float, float, float] | None = None,
        defer_feed: bool = False,
    ) -> None:
        self.config = config = SafetyConfig() if config is None else config
        self.monitor = monitor
        self._bind(controller)
        self.move = move
        self.brake = Brake(monitor, config.safe_torque) if monitor is not None else None
        #: whether the driver applies the commands (core/guards/confirm.py)
        self.driver = DriverCheck()
        #: the measurements' source (the node's lock: a publisher's id): the driver that showed
        #: it applies the commands keeps that after a gap (a stalled relay once lost it, so the
        #: monitor did not judge a freeze that began as it resumed: the arm ran 17-20 rad)
        self.source = None
        self._command_before = 0.0
        self._trip_command = 0.0  # the command before the safe torque: a silent driver's
        self._timing = None  # while a stop brakes: (sent, acting, ahead), see on_measurement
        self._withholding = False
        self.defer_feed = defer_feed
        self._feed_pending: tuple[float, float, float] | None = None
        self.count = Counters()
        self.last_stamp: int | None = None  # ns
        self.last_y: tuple[float, float] | None = None
        self.last_valid_time: float | None = None
        self.last_valid_time_before: float | None = None
        self.last_command = 0.0
        self.watchdog_tripped = False
        self.stopped: str | None = None  # reason of a latched safe stop
        self.stop_note: str | None = None  # what happened since (the measurements froze)
        self.last_result: StepResult | None = None
        self.last_reject: str | None = None
        self.last_reject_time = -math.inf
        self.conflict: str | None = None  # the last foreign-source conflict, for /diagnostics
        self.conflict_time = -math.inf
        self._now = 0.0

    # ------------------------------------------------------------------
    def reject(self, reason: str) -> float:
        """Count a refused measurement by ``reason``; returns the command to repeat.

        Parameters
        ----------
        reason : str
            The counter's name (non_finite, stamp_out_of_order, ...).
        """
        self.count.rejected[reason] += 1
        self.last_reject = reason
        self.last_reject_time = self._now
        return self.last_command

    def now_conflicted(self, now: float) -> bool:
        """Whether a foreign-source conflict was seen in the last second.

        Parameters
        ----------
        now : float
            The monotonic time [s].
        """
        return now - self.conflict_time < 1.0

    def refuse_foreign(self, now: float, conflict: str) -> None:
        """Count a measurement of a foreign source; nothing is commanded in answer to it.

        Parameters
        ----------
        now : float
            The monotonic time [s].
        conflict : str
            What the conflict is, for /diagnostics.
        """
        self.count.rejected["foreign_source"] += 1
        self.conflict = conflict
        self.conflict_time = now

    def on_measurement(
        self,
        now: float,
        stamp_ns: int,
        yc: float,
        yt: float,
        ref: tuple[float, float, float],
        effort: float | None = None,
        timing: tuple | None = None,
    ) -> tuple[float, bool]:
        """Returns (torque to command, whether the controller stepped).

        ``effort``: the torque the driver reports for the period that ended at this measurement
        (None or non-finite: not reported); a law that accepts it corrects its observer with it.

        Parameters
        ----------
        now : float
            The monotonic time [s].
        stamp_ns : int
            The measurement's stamp [ns].
        yc, yt : float
            The measured hub and tip angles [rad].
        ref : tuple of float
            The reference tuple at the measurement (as the law takes it).
        effort : float, optional
            The torque the driver reports for the period that ended at this measurement.
        timing : (bool, float, sequence of float), optional
            While a stop brakes, from the commands' send times (the node's
            :class:`~flexlink_control.core.guards.holding.CommandLog`): whether this
            measurement's command is sent, the torque that acted over its period, and those
            that act until its command does (:meth:`_stopping`). None: sent in time.
        """
        if self._feed_pending is not None:
            self.feed_monitor()
        self._now = now
        self._timing = timing
        refused = self._gate(stamp_ns, yc, yt)
        if refused is not None:
            return refused, False
        stamp_before, self.last_stamp = self.last_stamp, stamp_ns
        self.last_y = (yc, yt)
        self.last_valid_time_before = self.last_valid_time
        self.last_valid_time = now
        if self.watchdog_tripped:
            self._back_after_watchdog(now, yc, yt, stamp_before, stamp_ns)
        mon = self.monitor
        if mon is not None and (not mon.initialised or not self.controller.initialised):
            self._reset_monitor(yc, yt)
        if effort is not None and not math.isfinite(effort):
            effort = None
        if self.stopped is not None:
            live = self.brake is not None and self.brake.on_measurements  # still live?
            frozen = mon.freeze_check(yc, yt, bool(self.driver.confirmed)) if live else None
            return self._stopping(yc, yt, frozen), False
        judge = mon is not None and self._commands_confirmed(effort, yc, yt)
        if self.stopped is not None:  # the driver never applied the commands
            return self.last_command, False
        if judge and effort is not None and not mon.repeats(yc, yt):
            # a driver shown to apply the commands reports the torque of the past period: the
            # monitor takes it in place of the command it was fed, so that a late, lost or
            # withheld command is not read as a disturbance (the arm not answering the torque
            # it got still is); not from a message that repeats the last reading (a frozen one)
            mon.refeed(effort)
        stop = self._limits_or_monitor(yc, yt, ref, judge)
        if stop is not None:
            return stop, False
        return self._step(yc, yt, ref, effort), True

    def _gate(self, stamp_ns: int, yc: float, yt: float) -> float | None:
        """The command to repeat for a measurement refused (non-finite, a repeated or older
        stamp, an implausible jump), counted; None for one to act on.
        """
        if not (math.isfinite(yc) and math.isfinite(yt)):
            return self.reject("non_finite")
        if self.last_stamp is not None:
            if stamp_ns == self.last_stamp:
                self.count.rejected["stamp_repeated"] += 1
                return self.last_command
            if stamp_ns < self.last_stamp:
                return self.reject("stamp_out_of_order")
        fresh = self.watchdog_tripped or not self.controller.initialised
        if not fresh and self.last_y is not None:
            mj = self.config.max_jump
            if abs(yc - self.last_y[0]) > mj or abs(yt - self.last_y[1]) > mj:
                return self.reject("implausible_jump")
        return None

    def _back_after_watchdog(
        self, now: float, yc: float, yt: float, stamp_before: int | None, stamp_ns: int
    ) -> None:
        """Measurements are back after the watchdog tripped: after a long gap the law starts
        again from this measurement (perhaps another driver, which must show again that it
        applies the commands, unless it is the ``source`` that showed it already); after a
        short one (a stalled process, a hiccup) the observer's state is still close, and
        restarting it from rest would kick a moving arm. The monitor then coasts through the
        lost periods (:meth:`ConsistencyMonitor.coast`), as the stamps count them, with the
        last command before the watchdog's trip: a silent driver held it (a stalled driver
        reads and writes in one loop, a blackout of the middleware stops both ways; the safe
        torque reaches it with its return: :meth:`CommandLog.resumed`); so does a stop's model,
        whatever the gap. Coasted with the safe torque, a freeze in a blackout of 336 ms ran the
        arm 3.37 rad through a relaying driver: the brake braked a model that had not moved.
        """
        self.watchdog_tripped = False
        before = self.last_valid_time_before
        braking = self.brake is not None and self.brake.active  # its model goes on: coasted
        mon = self.monitor
        # the driver that showed it applies the commands: the monitor coasts through its gap
        d = self.driver
        same = d.confirmed and self.source is not None and self.source == d.by
        long = before is None or now - before > self.config.reinit_after
        if not braking and long:
            self.controller.reset((yc, yt))
            self.count.reinitialisations += 1
            if not same or mon is None or not mon.initialised:
                d.confirmed = None  # another driver: it shows again that it applies them
                self._reset_monitor(yc, yt)
                return
        else:
            self.count.resumed_without_reinit += 1
        if mon is None or not mon.initialised or stamp_before is None:
            return
        lost = int(round((stamp_ns - stamp_before) * 1e-9 / mon.dt)) - 1
        if lost <= 0:
            return
        most = self.brake.timeout_samples if braking or same else self.config.reinit_after / mon.dt
        lost = min(lost, math.ceil(most) + 1)
        mon.coast([self._trip_command] * lost)

    def _limits_or_monitor(self, yc: float, yt: float, ref, judge: bool) -> float | None:
        """The safe stop's command when a position limit (measured, or estimated by the
        monitor) or the monitor's verdict trips; None otherwise.
        """
        lo, hi = self.config.tip_limits
        hlo, hhi = self.config.hub_limits
        if not (lo <= yt <= hi and hlo <= yc <= hhi):
            self.count.limit_stops += 1
            reason = f"position limit: {_beyond(yc, yt, self.config)}"
            return self._stop(reason, open_loop=False, yc=yc, yt=yt)
        mon = self.monitor
        if mon is None:
            return None
        ec, et = mon.y_hat()
        if not (lo <= et <= hi and hlo <= ec <= hhi):
            self.count.limit_stops += 1
            reason = f"position limit (estimate): {_beyond(ec, et, self.config)}"
            return self._stop(reason, open_loop=False, yc=yc, yt=yt)
        verdict = mon.freeze_check(yc, yt, judge)  # frozen: braked from the last change
        if verdict is None and judge:
            verdict = mon.check(yt, ref[0] if self.move is not None else None)
        if verdict is None:
            return None
        self.count.monitor_trips += 1
        kind = verdict.kind  # a source not to be trusted is braked on the model alone
        open_loop, frozen = kind != "runaway", kind == "frozen"
        return self._stop(verdict.message, open_loop=open_loop, yc=yc, yt=yt, frozen=frozen)

    def _step(self, yc: float, yt: float, ref, effort: float | None) -> float:
        """The law's step (with the reported effort where the law takes it); a non-finite
        torque restarts the law and commands the safe torque.
        """
        ctrl = self.controller
        if effort is not None and ctrl.initialised:
            expected = ctrl.expected_effort if self._has_expected else self.last_command
            mm = abs(effort - expected)
            if mm > 1e-9:
                self.count.effort_mismatches += 1
                if mm > self.count.max_effort_mismatch:
                    self.count.max_effort_mismatch = mm
        if effort is not None and self._accepts_effort:
            r = ctrl.step(yc, yt, *ref, effort=effort)
        else:
            r = ctrl.step(yc, yt, *ref)
        self.last_result = r
        self.count.steps += 1
        if self._take_guards is not None:
            g = self._take_guards()
            if g is not None:
                self._rebase(*g)
        if not math.isfinite(r.u_applied):
            self.count.non_finite_torque += 1
            ctrl.reset((yc, yt))
            self._reset_monitor(yc, yt)
            self.count.reinitialisations += 1
            self.last_command = self.config.safe_torque
            return self.last_command
        self._command_before = self.last_command
        self.last_command = r.u_applied
        if self.monitor is not None:
            if self.defer_feed:
                self._feed_pending = (yc, yt, r.u_applied)
            else:
                self.monitor.feed(yc, yt, r.u_applied)
        return self.last_command

    def _rebase(self, monitor: ConsistencyMonitor, brake: Brake) -> None:
        """The law's monitor and brake for the arm it found judge from this step's feed on
        (:meth:`ConsistencyMonitor.take_over`); not while a reading repeats (the watch's model).
        """
        old = self.monitor
        if old is None or old.repeating:
            return
        monitor.take_over(old)
        self.monitor, self.brake = monitor, brake

    def feed_monitor(self) -> None:
        """With ``defer_feed``: the monitor takes the last step's measurement and command now."""
        p, self._feed_pending = self._feed_pending, None
        if p is not None:
            self.monitor.feed(*p)

    def withhold(self) -> float:
        """The last step answered a measurement that waited in the queue behind newer ones: its
        command is not sent (after a stall only the newest is answered, no burst of stale
        commands). The law's observer and rate limiter are told that the last command sent
        acts instead (:meth:`FOSMC.retract`); returns that command.
        """
        if self._feed_pending is not None:
            self.feed_monitor()
        if not self._withholding:
            self.count.stalls += 1
            self._withholding = True
        self.count.withheld += 1
        sent = self._command_before
        if self._retract is not None:
            self._retract(sent)
        if self.monitor is not None:
            self.monitor.retract(sent)
        self.last_command = sent
        return sent

    def sent(self) -> None:
        """The last step's command was sent (ends a stall episode)."""
        self._withholding = False

    def _commands_confirmed(self, effort, yc: float, yt: float) -> bool:
        """Whether the monitor may judge: the driver applies the commands (:class:`DriverCheck`:
        a driver that reports its torque shows it first; at confirmation the monitor restarts
        from the measurement; a driver that does not within its timeouts is a fault).
        """
        d = self.driver
        if d.confirmed:
            return True
        if effort is None:
            if d.confirmed is None:
                d.confirmed = True
            return bool(d.confirmed)
        u_max = self.controller.u_max
        got = d.judge(
            effort, yc, yt, self.last_command, self._command_before, u_max, self.monitor.dt
        )
        if got is True:
            d.by = self.source
            self._reset_monitor(yc, yt)
            return True
        if got:
            self.count.faults += 1  # (frozen: braked from the prediction since the freeze)
            self._stop(got, open_loop=True, frozen=d.frozen and self.monitor.repeating)
        return False

    # ------------------------------------------------------------------ the controlled stop
    def _reset_monitor(self, yc: float, yt: float) -> None:
        mon = self.monitor
        if mon is None:
            return
        if not self.driver.confirmed:
            self.driver.restart()
        if self.move is None:
            lo, hi = self.config.tip_limits
            mon.reset((yc, yt), distance=min(hi - lo, 2 * math.pi))
        else:
            mon.reset_for_move((yc, yt), self.move)

    def _stop(self, reason: str, *, open_loop: bool, yc=None, yt=None, frozen=False) -> float:
        """Latch a controlled stop; returns its first command (``frozen``: braked from the
        frozen-source watch's open-loop prediction).
        """
        if self._feed_pending is not None:  # (a stop from outside the measurement path)
            self.feed_monitor()
        self.stopped = reason
        self.stop_note = None
        if self.brake is None:
            self.last_command = self.config.safe_torque
            return self.last_command
        self.brake.start(open_loop=open_loop, frozen=frozen, last=self.last_command)
        return self._stopping(yc, yt)

    def _stopping(self, yc, yt, frozen=None) -> float:
        """The command while a stop is latched: the brake's (fed the measurement unless open
        loop), then the safe torque. ``frozen``: the frozen-source watch's verdict on this
        measurement (braking on the measurements, the rest is braked on the model).

        The brake's model runs through each period with the torque that acted over it (the
        ``timing`` of :meth:`on_measurement`): after a stall a backlog arrives at once, and its
        commands acted late or never (the driver held its last one; through a gap, the one it
        had before it); one not sent steps no brake command (docs/safety.md, a stall while
        braking on the model).
        """
        b = self.brake
        if b is None or not b.active:
            self.last_command = self.config.safe_torque
            return self.last_command
        if frozen is not None:
            b.go_open_loop()
            self.stop_note = f"{frozen.message}: braking on the model"
        closed = not b.open_loop and yc is not None
        sent, acting, ahead = self._timing or (True, None, ())
        if not sent:
            b.held(self.last_command if acting is None else acting, (yc, yt) if closed else None)
            return self.last_command
        if closed:
            b.measured(yc, yt)
        u = b.command(self.controller.u_max, acting, ahead)
        if closed:
            if acting is None:
                self.monitor.feed(yc, yt, u)
            else:
                self.monitor.hold(acting, (yc, yt), sent=u)
        self.last_command = u
        return u

    def fault(self, reason: str) -> float:
        """A fault outside the measurements' values (a second source while running): the
        controlled stop on the model alone. Returns the first command of it.

        Parameters
        ----------
        reason : str
            What the fault is (latched, shown on /diagnostics).
        """
        if self.stopped is not None:
            return self.last_command
        self.count.faults += 1
        if self.monitor is None or not self.monitor.initialised:
            self.stopped = reason
            self.last_command = self.config.safe_torque
            return self.last_command
        return self._stop(reason, open_loop=True)

    def stop_request(self, reason: str) -> float:
        """A stop asked from outside (a signal to end the process): the controlled stop on the
        measurements, as at a position limit (braking to rest within u_max, then the safe
        torque); not counted as a fault. Returns the first command of it.

        Parameters
        ----------
        reason : str
            Why (latched, shown on /diagnostics).
        """
        if self.stopped is not None:
            return self.last_command
        if self.monitor is None or not self.monitor.initialised:
            self.stopped = reason
            self.last_command = self.config.safe_torque
            return self.last_command
        return self._stop(reason, open_loop=False)

    @property
    def braking(self) -> bool:
        """Whether a controlled stop is still braking (not yet at rest)."""
        return self.brake is not None and self.brake.active and not self.brake.at_rest

    def check_watchdog(self, now: float) -> bool:
        """True when the watchdog has (just or already) tripped: the command is the safe torque.

        Parameters
        ----------
        now : float
            The monotonic time [s].
        """
        if self.last_valid_time is None:
            return False  # not armed before the first valid measurement
        if not self.watchdog_tripped and now - self.last_valid_time > self.config.watchdog_timeout:
            self.watchdog_tripped = True
            self.count.watchdog_trips += 1
            self._trip_command = self.last_command  # what the driver held until now
            self.last_command = self.config.safe_torque
        return self.watchdog_tripped

    def rearm(self) -> None:
        """On (re-)activation: no latched stop, the watchdog disarmed until the next sample."""
        self.clear_stop()
        self.watchdog_tripped = False
        self.last_valid_time = None

    def replace_controller(self, controller: ControlLaw) -> None:
        """Run ``controller`` from now on, its observer started from the last measurement.

        Parameters
        ----------
        controller : ControlLaw
            The new law.
        """
        controller.reset(self.last_y)
        self._bind(controller)

    def _bind(self, controller: ControlLaw) -> None:
        """Run ``controller``, its optional effort hooks (:class:`ControlLaw`) looked up once."""
        self.controller = controller
        self._accepts_effort = bool(getattr(controller, "accepts_effort", False))
        self._has_expected = hasattr(controller, "expected_effort")
        self._retract = getattr(controller, "retract", None)
        #: a law that makes the guards again for the arm it finds (the re-planned move)
        self._take_guards = getattr(controller, "take_guards", None)
        if self.monitor is not None:  # the torque acting after a measurement, as the law has it
            self.monitor.delay = min(int(getattr(controller, "delay_periods", 0)), 1)
            if hasattr(controller, "guard_with"):
                controller.guard_with(self.monitor, self.config.safe_torque)

    def clear_stop(self) -> None:
        """Clear a latched safe stop; the observer restarts from the next measurement."""
        self.stopped = None
        self.controller.reset(None)
        self.last_y = None
        if self.brake is not None:
            self.brake.active = False
        if self.monitor is not None:
            self.monitor.initialised = False
        self.driver.confirmed = None

    def status(self, now: float) -> tuple[int, str]:
        """(level, message) in diagnostic_msgs terms: 0 OK, 1 WARN, 2 ERROR.

        Parameters
        ----------
        now : float
            The monotonic time [s].
        """
        if self.stopped is not None:
            b = self.brake
            if b is None or not b.active:
                return 2, f"safe stop: {self.stopped}"
            note = f"; {self.stop_note}" if self.stop_note else ""
            return 2, f"controlled stop: {self.stopped}{note}; {b.state}"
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


def _beyond(yc: float, yt: float, config) -> str:
    """The angles and the limit they are beyond, for a stop's reason."""
    lo, hi = config.tip_limits
    out = [f"theta_t = {yt:.4g} rad, theta_c = {yc:.4g} rad"]
    if not lo <= yt <= hi:
        out.append(f"the tip beyond safety.tip_limits [{lo:.4g}, {hi:.4g}]")
    hlo, hhi = config.hub_limits
    if not hlo <= yc <= hhi:
        out.append(f"the hub beyond safety.hub_limits [{hlo:.4g}, {hhi:.4g}]")
    return ", ".join(out)

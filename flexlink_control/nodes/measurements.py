"""The loop thread's measurement path of fo_smc (and of the nodes built on it): the batches
taken in one wait, the source lock, a step of the law per measurement, the hold, the signals,
the watchdog between measurements.

A mixin of :class:`flexlink_control.nodes.fo_smc.FoSmcNode`: the attributes it uses are the
node's.
"""

from __future__ import annotations

import math
import time

from sensor_msgs.msg import JointState

from flexlink_control.core.guards.holding import CommandLog, periods_words
from flexlink_control.core.guards.sourcelock import short_id
from flexlink_control.core.planning import MoveSequence
from flexlink_control.nodes.common import publish

__all__ = ["MeasurementPath"]

#: A newest measurement this many periods later than the loop's baseline is a stall's backlog
#: still arriving: the loop waits up to a period for the next of it before it answers.
STALL_PERIODS = 3
#: through a gap while a stop brakes on the model, the brake's last command is held this long
#: before the watchdog's safe torque is sent (:meth:`MeasurementPath._holds_brake`) [ns]
HOLD_GAP_NS = 200_000_000


def _gid(info) -> bytes | None:
    """The publisher GID of a message info (None where the middleware gives none)."""
    gid = info.get("publisher_gid")
    return bytes(gid["data"]) if gid else None


class MeasurementPath:
    """The measurement path: a batch, a step per measurement, the watchdog."""

    def _carries_joints(self, msg: JointState) -> bool:
        names = msg.name
        return names == self._names_cache or self.hub in names or self.tip in names

    def _on_batch(self, batch: list, mono: float) -> None:
        """The loop thread: every measurement taken in one wait, oldest first.

        No burst after a stall: on the wall clock the measurements that waited are all taken
        at once; all of them step the observer, and only the newest is answered (the others'
        answers are withheld, ``SafeLoop.withhold``).
        """
        if not self.active:
            return
        self._last_batch = mono
        with self._lock:
            self._check_listeners()
            if self._answer_newest and not self._sim_time:
                batch = self._gather(batch)
            if len(batch) == 1 or self._sim_time or not self._answer_newest:
                for m, i in batch:
                    self._on_measurement_source(m, i, answer=True)
            else:
                # the answer goes to the newest from the locked source (another node's joint
                # states, a gripper's, may be the newest message)
                last = len(batch) - 1
                lock = self.source_lock
                if lock.locked:
                    mine = [n for n, (_, i) in enumerate(batch) if _gid(i) == lock.source]
                    last = mine[-1] if mine else last
                for n, (m, i) in enumerate(batch):
                    self._on_measurement_source(m, i, answer=n == last)
            loop = self.loop  # the stop said before a signal's stop ends the process
            if loop.stopped is not None or self._stop_said is not None:
                self._say_stop()
            if self.stop_requested is not None:
                self._continue_stop(mono)

    def _on_measurement_source(self, msg: JointState, info, *, answer: bool) -> None:
        src = _gid(info)
        self._graphwatch.saw(src)  # a publisher the last poll did not see: once per publisher
        lock = self.source_lock
        before = lock.source if lock.locked else None
        if not lock.locked:
            lock.matched = self._taker.get_publisher_count()
        # the node's clock, not the message's stamp: two sources' stamps need not share a base
        # (a stale simulator's run ahead of the arm's and would take over a "silent" lock)
        verdict = lock.classify(src, self._carries_joints(msg), self._now(), time.monotonic())
        if verdict in (lock.IGNORE, lock.LISTEN):
            return  # (a lockstep plant resends an unanswered measurement after 0.5 s)
        if verdict == lock.WAIT:  # before the first lock: the graph lags the data
            self._graphwatch.wait_for(src, lock.message)
            return  # unanswered, as while listening: nothing driven, no lockstep tick spent
        if verdict == lock.OTHER_NODE:
            self._other_node(lock.message)
            return
        if verdict == lock.AMBIGUOUS:
            if "not yet identified" in lock.message:
                self._graphwatch.poll_soon()  # the refusal names both nodes as soon as it can
            self._foreign(lock.message)
            self._command(self.loop.config.safe_torque)  # nothing is driven on a guess
            return
        if verdict == lock.FOREIGN:
            first = self.loop.stopped is None
            self._foreign(lock.message)
            u = self.loop.fault(f"measurement conflict: {lock.message}")
            if first:
                self._stop_logged()  # (_foreign said it)
                self._command(u)
                self._publish_diagnostics()
            return
        if before != lock.source:
            self._locked(before)
        self._on_measurement(msg, answer=answer)

    def _locked(self, before: bytes | None) -> None:
        """A new lock (the first, or moved from the silent ``before``): said, and the loop's
        hold given a window's time before it is judged.
        """
        lock = self.source_lock
        self.loop.source = lock.source  # (the driver that showed it applies the commands)
        if self._hold is not None:
            # what queued while the lock waited (the graph lags the data) reaches the loop over
            # several takes before it has commanded anything (tens of samples a millisecond)
            self._hold.reset(grace_from=self._last_batch)
        who = f"{lock.node_of(lock.source)} (publisher {short_id(lock.source)})"
        if before is None:
            self.get_logger().info(f"measurements: locked to {who}")
        else:
            self.get_logger().warning(
                f"measurements: publisher {short_id(before)} silent for more than "
                f"{lock.silence * 1e3:g} ms, lock moved to {who}"
            )

    def _other_node(self, message: str) -> None:
        now = self._now()
        first = now - self._other_time > 1.0
        self._other_time = now
        self.loop.count.rejected["foreign_source"] += 1
        if first:
            self.get_logger().warning(f"measurements: {message}")

    def _gather(self, batch: list) -> list:
        """After a stall the backlog reaches the loop's queue over a while (the middleware's
        threads were stalled too): while the newest message taken is late (more than a period
        beyond the transport's latency) or several were waiting, take what arrived meanwhile,
        so that only the newest is answered.
        """
        hold = self._hold
        if hold is None:
            return batch
        for _ in range(50):
            st = batch[-1][0].header.stamp
            age = time.time_ns() - (st.sec * 1_000_000_000 + st.nanosec)
            if len(batch) == 1 and not hold.late(age):
                return batch
            more = self._taker.take_now()
            if not more and hold.late(age - STALL_PERIODS * hold.dt_ns):
                # a stall's backlog: the middleware hands it over one message at a time;
                # the next one of it comes within a period, or the newest has been taken
                more = self._taker.wait(hold.dt_ns)
            if not more:
                return batch
            batch = batch + more
        return batch

    def _foreign(self, conflict: str) -> None:
        now = self._now()
        first = not self.loop.now_conflicted(now)
        self.loop.refuse_foreign(now, conflict)
        if first:
            self.get_logger().error(f"measurement conflict: {conflict}")
            self._publish_diagnostics()

    def _on_measurement(self, msg: JointState, answer: bool = True) -> None:
        """One measurement through the guarded law; ``answer`` False: newer ones wait behind it,
        so the observer steps but the command is withheld.
        """
        loop = self.loop
        got = self._positions(msg)
        if got is None:
            self._command(loop.reject("missing_joint"))
            return
        yc, yt, i = got
        st = msg.header.stamp
        ns = st.sec * 1_000_000_000 + st.nanosec
        if self._t0_ns is None:
            self._t0_ns = ns
        ref = self._reference_at(ns, yt)
        if ref is None:
            self._command(loop.reject("non_finite"))
            return
        effort = self._effort(msg, i) if self._use_effort else None
        was_tripped = loop.watchdog_tripped
        now = ns * 1e-9 if self._sim_time else self._now()
        timing = None
        if self._cmd_log is not None:  # a stop brakes: what its commands did
            if was_tripped and self._trip_ns is not None:  # back: when this batch came
                since = int((time.monotonic() - self._last_batch) * 1e9)
                self._cmd_log.resumed(self._trip_ns, time.time_ns() - since)
            timing = self._braking_times(ns, answer)
            answer = timing[0]
        u, stepped = loop.on_measurement(now, ns, yc, yt, ref, effort, timing)
        if stepped and not answer:
            u = loop.withhold()  # newer measurements wait behind this one: answer only those
        elif answer or loop.stopped is None:  # (a stop's brake answers only the newest too)
            if stepped:
                loop.sent()
            self._command(u)
        loop.feed_monitor()  # (loop.defer_feed: the monitor's filter after the command is out)
        if stepped:
            self._stepped(st, ns, u, ref, answer)
            if loop.stopped is None:
                self._watch_step(yt - ref[0], u)
        if was_tripped and not loop.watchdog_tripped:
            self._say_back()

    @staticmethod
    def _effort(msg: JointState, i: int) -> float | None:
        """The hub joint's reported effort (None where the message has none)."""
        eff = msg.effort
        return eff[i] if len(eff) > i else None

    def _watch_step(self, error: float, u: float) -> None:
        """The loop watch's step (a saturation or a limit cycle said once)."""
        said = self._watch.step(error, u)
        if said is not None:
            self.get_logger().warning(said)
            self._publish_diagnostics()

    def _holds_brake(self) -> bool:
        """Whether the watchdog, tripped while a stop brakes on the model, sends nothing yet:
        the driver keeps the brake's last command through a gap of up to ``HOLD_GAP_NS``. A
        driver that went silent held it anyway (a stalled driver process reads and writes in one
        loop, a blackout of the middleware stops both ways), and the safe torque sent into the
        gap reaches it at an unknown moment of its catching up: through a relaying driver 8 ms
        after its first sample came back, with the brake's -0.5 N m held until then, 22 mrad/s
        the model did not know of. Held, the model is exact whether or not the gap was both
        ways, and the next command is the brake's, sent at a known phase. Beyond it, a
        measurement path that died while the commands still reach the arm: the safe torque.
        """
        loop = self.loop
        if self._cmd_log is None or not loop.braking or not loop.brake.open_loop:
            return False
        return time.time_ns() - self._trip_ns < HOLD_GAP_NS

    def _log_sent(self, u: float) -> None:
        """A command sent while a stop brakes, with its time (the log starts with the stop)."""
        log = self._cmd_log
        if log is None:
            hold = self._hold
            base = hold.latency_ns if hold else 0
            log = self._cmd_log = CommandLog(self._last_u, base, self._dt_ns)
        log.sent(time.time_ns(), u)

    def _braking_times(self, ns: int, answer: bool) -> tuple[bool, float, list]:
        """While a stop brakes (:class:`~flexlink_control.core.guards.holding.CommandLog`):
        whether to answer the measurement stamped ``ns`` (a late answer only at the phase of
        one in time, else the tick it acts from is not known), the torque that acted over its
        period, and those that act until its command does.
        """
        log = self._cmd_log
        acting, ahead = log.acting(ns), []
        if answer:
            wall = time.time_ns()
            answer = log.in_phase(ns, wall)
            if answer:
                ahead = log.ahead(ns, wall)
        return answer, acting, ahead

    def _positions(self, msg: JointState) -> tuple[float, float, int] | None:
        """(theta_c, theta_t, the hub joint's index) of a measurement; None if a joint is
        missing. A deflection sensor's tip joint carries alpha = theta_t - theta_c.
        """
        names = msg.name
        if names != self._names_cache:
            try:
                self._idx = (names.index(self.hub), names.index(self.tip))
                self._names_cache = list(names)
            except ValueError:
                return None
        pos = msg.position
        i, j = self._idx
        if len(pos) <= max(i, j):
            return None
        yc, yt = pos[i], pos[j]
        if self._deflection:
            yt = yc + yt
        return yc, yt, i

    def _reference_at(self, ns: int, yt: float):
        """The reference tuple at stamp ``ns``; with goals, the move sequence starts from the
        first tip angle (None if that one is not finite).
        """
        if self._goal_mode:
            if self.reference is None:
                if not math.isfinite(yt):
                    return None
                self.reference = MoveSequence(self.design, yt)
            if self._goals.waiting and self._goals.start_ready(
                self.reference, (ns - self._t0_ns) * 1e-9
            ):
                self._watch.reset()  # a new reference to settle on
        if self.reference is None:
            return self._ref
        return self.reference.full((ns - self._t0_ns) * 1e-9)

    def _check_listeners(self) -> None:
        """Telemetry only while someone subscribes, and whether the commands reach a driver
        (asked every 100 batches).
        """
        self._sig_check -= 1
        if self._sig_check <= 0:
            self._sig_check = 100
            self._sig_listeners = bool(
                self._pub_signals
                and self.sig_pub is not None
                and self.sig_pub.get_subscription_count() > 0
            )
            if self.cmd_pub is not None:  # the commands reach a driver (DriverCheck)
                self.loop.driver.commands_matched = self.cmd_pub.get_subscription_count() > 0

    def _stepped(self, st, ns: int, u: float, ref, answer: bool) -> None:
        """After a step of the law: saturation count, telemetry, the loop's hold."""
        if abs(u) >= self._u_sat:
            self._saturated += 1
        if self._sig_listeners:
            self._publish_signals(st, ns, u, ref)
        if self._hold is not None and self.loop.stopped is None:
            self._record_hold(ns, answer)
        if self._replan is not None:
            self._say_replan()
        self._after_step()

    def _record_hold(self, ns: int, answer: bool) -> None:
        hold = self._hold
        # the batch's monotonic time: no clock read of its own per sample
        hold.record(time.time_ns() - ns if answer else None, not answer, self._last_batch)
        if hold.bad and hold.seen % 100 == 0:
            self._judge_hold()

    def _judge_hold(self) -> None:
        """The loop's hold over its window: a WARNING (once per 5 s) beyond the warning share,
        the controlled stop beyond the limit.
        """
        hold = self._hold
        verdict = hold.verdict()
        if verdict is None:
            return
        late = periods_words(hold.periods)
        share = (
            f"{hold.bad} of the last {hold.window} answers late (beyond {late}) or withheld "
            f"({hold.bad_withheld} withheld)"
        )
        if verdict == "stop":
            verified = periods_words(hold.late_periods)
            reason = (
                f"the loop is not held: {share}, more than the {hold.limit:.0%} allowed "
                f"(the design is verified with the command up to {verified} late); "
                "run 'flexlink doctor' for the rate this machine holds"
            )
            self.get_logger().error(reason + "; braking to rest")
            self._command(self.loop.fault(reason))
            self._stop_logged()
            self._publish_diagnostics()
            return
        mono = time.monotonic()
        if mono - self._hold_warned > 5.0:
            self._hold_warned = mono
            self.get_logger().warning(
                f"the loop is barely held: {share}; 'flexlink doctor' measures what this "
                "machine holds"
            )

    def _publish_signals(self, stamp, ns: int, u: float, ref) -> None:
        r = self.loop.last_result
        if self._planned_ref:
            # the law's tuple carries Gamma x_d: publish the planned tip angle and rate
            ref = self.reference((ns - self._t0_ns) * 1e-9)
        if self._batch.add(
            stamp.sec, stamp.nanosec, (r.sigma, r.g0, r.g1, r.u, u, ref[0], ref[1], ref[2])
        ):
            self._flush_signals()

    def _flush_signals(self) -> None:
        """Publish the signals collected so far (a full batch, or the rest at a stop)."""
        m = self._batch.message()
        if m is not None and self.sig_pub is not None:
            n = m.layout.dim[0].size
            if publish(self.sig_pub, m, self.context):
                self.published["signals"] += n

    def _say_back(self) -> None:
        loop = self.loop
        how = (
            "observer re-initialised"
            if loop.count.reinitialisations > self._reinits_seen
            else "short gap, observer continues"
        )
        self._reinits_seen = loop.count.reinitialisations
        if self._hold is not None:
            # a driver's stamps may not have advanced with the gap, and its backlog is its own:
            # it reaches the loop over several takes (250 of 250 "late or withheld" 55 ms after
            # a gap once here, and the arm was stopped): a window's time not judged, as at a lock
            self._hold.reset(after_gap=True, grace_from=self._last_batch)
        self.get_logger().info(f"measurements are back: {how}, commanding again")
        self._publish_diagnostics()

    def _after_step(self) -> None:
        """Called after every step of the law (the excite node ends its sequence here)."""

    def _on_idle(self, mono: float) -> None:
        """The loop thread, between measurements (at least every watchdog period): the
        watchdog, the controlled stop of a signal, the loop's hold.
        """
        if not self.active or self.loop is None:
            return
        with self._lock:
            self._watchdog(mono)
            if self._batch.n and mono - self._last_batch > 0.02:
                self._flush_signals()  # the measurements paused (a run's end): the rest out
            if self.loop.stopped is not None or self._stop_said is not None:
                self._say_stop()
            if self.stop_requested is not None:
                self._continue_stop(mono)

    def _watchdog(self, mono: float) -> None:
        last, self._last_watchdog_call = self._last_watchdog_call, mono
        if last is not None and mono - last > 3.0 * self._watchdog_period:
            # this process itself was stalled (preempted, stopped): the measurements it missed
            # wait in its queue; judge the source once they have been taken
            return
        now = self._now()
        before = self.loop.watchdog_tripped
        if self.loop.check_watchdog(now):
            if not before:
                self._trip_ns = time.time_ns()  # (a stop's brake: CommandLog.resumed)
            holds = self._holds_brake()
            if not holds:
                self._command(self.loop.config.safe_torque)
            if not before:
                # the log line waits up to 0.2 s for the graph: a source that ended normally
                # (plant_sim at the end of its run, a driver shut down) leaves the graph at
                # once, and that is not an error; one still there but silent is
                said = self.loop.status(now)[1]
                if self.loop.stopped is not None:  # the status is the stop's: say the gap
                    wd = self.loop.config.watchdog_timeout * 1e3
                    said = f"watchdog: no valid measurement for more than {wd:.0f} ms ({said})"
                    if holds:
                        said += f"; the brake's last command held up to {HOLD_GAP_NS / 1e9:g} s"
                self._trip_log = (mono, said)
                self._publish_diagnostics()
            self._judge_trip(mono)
        elif self._trip_log is not None:  # back before the judgement: it was a gap
            self.get_logger().warning(self._trip_log[1] + " (a gap: measurements are back)")
            self._trip_log = None

    def _judge_trip(self, mono: float) -> None:
        if self._trip_log is None:
            return
        t0, message = self._trip_log
        src = self.source_lock.source if self.source_lock is not None else None
        if self._graphwatch.by_gid and src is not None:
            self._graphwatch.poll()
            if src not in self._graphwatch.gids:
                self.get_logger().info(
                    f"measurements ended: {self.source_lock.node_of(src)} left the graph; "
                    f"commanding {self.loop.config.safe_torque} N m"
                )
                self._trip_log = None
                return
        if mono - t0 >= 0.2:
            self.get_logger().error(message)
            self._trip_log = None

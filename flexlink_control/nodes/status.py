"""What fo_smc (and the nodes built on it) say about the loop: the stop's lines as it is decided
and as it ends, the status line every 5 s, ``/diagnostics``.

A mixin of :class:`flexlink_control.nodes.fo_smc.FoSmcNode`: the attributes it uses are the
node's.
"""

from __future__ import annotations

import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from flexlink_control.nodes.common import publish

__all__ = ["StatusReport"]


class StatusReport:
    """The loop's stop lines, status line and /diagnostics."""

    def _say_stop(self) -> None:
        """A stop, or a change of it (the measurements froze while braking, the braking over),
        said at once: one line and /diagnostics, in the loop thread, within the batch that
        decided it.
        """
        loop = self.loop
        b = loop.brake
        key = (loop.stopped, loop.stop_note, bool(b is not None and b.active and b.at_rest))
        said, self._stop_said = self._stop_said, key
        if key == said or loop.stopped is None:
            if loop.stopped is None:
                self._stop_said = None
            return
        log = self.get_logger()
        message = loop.status(self._now())[1]
        if said is None or said[:2] != key[:2]:
            log.error(message)
        elif key[2]:
            how = log.warning if b.gave_up else log.info
            how(message)
        self._publish_diagnostics()

    def _stop_logged(self) -> None:
        """The stop just decided was said where it was decided (the hold, a command conflict, a
        second source, a signal): :meth:`_say_stop` says only what changes after it.
        """
        loop = self.loop
        b = loop.brake
        self._stop_said = (loop.stopped, loop.stop_note, bool(b and b.active and b.at_rest))

    def _say_replan(self) -> None:
        """A re-planned move's switch (the arm fitted, or why the plan as made goes on): one
        INFO line and /diagnostics, once.
        """
        news = self._replan.take_news()
        if news is not None:
            log = self.get_logger()
            (log.warning if self._replan.warning else log.info)(news)
            self._publish_diagnostics()

    def _status_line(self) -> None:
        """Every 5 s while running: what the loop did since the last line (INFO)."""
        if not self.active or self.loop is None or self.loop.last_valid_time is None:
            self._status = None
            return
        c, mono = self.loop.count, time.monotonic()
        now = (mono, c.steps, c.withheld, self._saturated)
        last, self._status = self._status, now
        if last is None:
            return
        span = mono - last[0]
        steps = c.steps - last[1]
        if span <= 0 or steps <= 0:
            return
        rate = 1.0 / self.loop.controller.dt
        hold = self._hold
        late = f", {100 * hold.fraction:.1f} % late or withheld" if hold is not None else ""
        state = self.loop.status(self._now())[1]
        sat = self._saturated - last[3]
        self.get_logger().info(
            f"status: {steps / span:.0f} steps/s of {rate:g} Hz{late} "
            f"({c.withheld - last[2]} withheld); at u_max {100 * sat / steps:.0f} % of the "
            f"steps; {state}"
        )

    def _publish_diagnostics(self) -> None:
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        st = DiagnosticStatus()
        st.name = f"{self.get_name()}: {self.LOOP_NAME}"
        st.hardware_id = "flexlink"
        if self.loop is None:
            level, message = (
                (2, f"not configured: {self.config_error}")
                if self.config_error
                else (1, "not configured")
            )
            values = []
        else:
            level, message = self.loop.status(self._now())
            if not self.active:
                level, message = 1, "inactive: commanding the safe torque"
            c = self.loop.count
            values = [KeyValue(key=k, value=v) for k, v in c.items()]
            values.append(KeyValue(key="last_command", value=f"{self.loop.last_command:.6g}"))
            m = self.loop.monitor
            if m is not None:
                values += [
                    KeyValue(key="monitor_disturbance", value=f"{m.d_hat:.4g}"),
                    KeyValue(key="monitor_residual", value=f"{m.residual:.4g}"),
                    KeyValue(key="monitor_peak_ratio", value=f"{m.peak_ratio:.3g}"),
                ]
            if self._replan is not None:
                values += replan_values(self._replan)
            watch = self._watch.active
            values += [KeyValue(key=f"watch_{k}", value=v) for k, v in watch.items()]
            if watch and level == 0:  # no fault: what goes on is the status's message
                level, message = 1, next(iter(watch.values()))
        st.level = bytes([level])
        st.message = message
        st.values = values
        arr.status = [st]
        publish(self.diag_pub, arr, self.context)


def replan_values(move) -> list:
    """/diagnostics of a re-planned move: its phase, the arm fitted, or why the plan goes on."""
    out = [KeyValue(key="replan_phase", value=move.phase)]
    if move.arm is not None:
        out.append(KeyValue(key="replan_arm", value=move.arm))
    if move.scale is not None:
        out.append(KeyValue(key="replan_scale", value=f"{move.scale:.4g}"))
    if move.payload is not None:
        out.append(KeyValue(key="replan_tip_mass", value=f"{move.payload:.4g}"))
    if move.zeta is not None:
        out.append(KeyValue(key="replan_damping", value=f"{move.zeta:.3g}"))
    if move.fallback is not None:
        out.append(KeyValue(key="replan_kept_plan", value=move.fallback))
    if move.switched_at is not None:
        out.append(KeyValue(key="replan_switched_at", value=f"{move.switched_at * move.dt:.3f}"))
    if move.guards_at is not None:  # the monitor and the brake judge on the arm fitted since
        out.append(KeyValue(key="replan_guards_at", value=f"{move.guards_at * move.dt:.3f}"))
    if move.warning is not None:
        out.append(KeyValue(key="replan_warning", value=move.warning))
    return out

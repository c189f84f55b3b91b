"""The stop on a signal (SIGINT, SIGTERM) of fo_smc and the nodes built on it: the arm braked to
rest within u_max, the safe torque, the driver's acknowledgement, then the end.

A mixin of :class:`flexlink_control.nodes.fo_smc.FoSmcNode`: the attributes it uses are the
node's.
"""

from __future__ import annotations

import time

__all__ = ["SignalStop"]

#: The longest controlled stop on a signal [s] before the safe torque regardless: the brake's
#: own limit (a payload arm's ringing takes about 3 s to brake) and a second.
STOP_TIMEOUT = 6.0
#: How long the last command waits for the driver's acknowledgement (reliable QoS) [s].
ACK_TIMEOUT = 3.0
#: ... measurements missing this long while braking end the stop [s] (a shorter gap, a stalled
#: driver's, is waited through: before, the watchdog's first trip ended it with the arm moving)
GAP_WAIT = 0.5


class SignalStop:
    """The stop on a signal: brake, safe torque, acknowledged, end."""

    # ------------------------------------------------------------------ the stop on a signal
    def request_stop(self, why: str) -> None:
        """SIGINT or SIGTERM (the main thread): brake the arm to rest within u_max, command the
        safe torque, make sure the driver has it, then end (``done``). A second signal, or a
        loop that is not running, ends at once with the safe torque.

        Parameters
        ----------
        why : str
            The signal's name, for the log.
        """
        log = self.get_logger()
        with self._lock:
            if self.stop_requested is not None:
                log.warning(f"{why} again: stopping at once with the safe torque")
                self._finish_stop()
                return
            self.stop_requested = why
            loop = self.loop
            running = (
                self.active
                and loop is not None
                and loop.last_valid_time is not None
                and not loop.watchdog_tripped
                and self._thread is not None
                and self._thread.alive
            )
            if not running:
                self._finish_stop()
                return
            self._stop_deadline = time.monotonic() + STOP_TIMEOUT
            u = loop.stop_request(f"{why}: braking to rest before the process ends")
            self._stop_logged()  # (the INFO line below)
            self._command(u)
            log.info(
                f"{why}: braking the arm to rest within u_max (at most {STOP_TIMEOUT:g} s; "
                f"{why} again stops at once), then {loop.config.safe_torque} N m"
            )

    def _continue_stop(self, mono: float) -> None:
        """The loop thread: end the stop once at rest, past its deadline, or without
        measurements.
        """
        loop = self.loop
        if self.done:
            return
        if loop.braking and mono < self._stop_deadline:
            # a gap in the measurements (a stalled driver or process: the watchdog commands the
            # safe torque meanwhile) is waited through, and the brake goes on when they return;
            # measurements gone for GAP_WAIT end the stop (the driver may be gone)
            if not loop.watchdog_tripped or mono - self._last_batch < GAP_WAIT:
                return
        self._finish_stop()

    def _finish_stop(self) -> None:
        """The safe torque as the last command, acknowledged by the driver (a driver holds the
        last command it got), then the end.
        """
        if self._finished:
            return
        self._finished = True
        safe = self.loop.config.safe_torque if self.loop else 0.0
        try:
            self._flush_signals()  # every sample kept
        except Exception:  # noqa: BLE001 - the context may be gone
            pass
        acked = None
        if self.cmd_pub is not None and self.active:
            self._command(safe)
            try:
                from rclpy.duration import Duration

                # a driver that stopped sending measurements may be gone: wait less for it
                gone = (
                    self.loop is None
                    or self.loop.watchdog_tripped
                    or time.monotonic() - self._last_batch > 0.2  # (sim time: no watchdog)
                )
                wait = 0.5 if gone else ACK_TIMEOUT
                if self.cmd_pub.get_subscription_count() == 0:
                    acked = False  # nobody to hold it
                else:
                    acked = self.cmd_pub.wait_for_all_acked(Duration(seconds=wait))
            except Exception:  # noqa: BLE001 - the context may be gone
                acked = False
            self.active = False
        if acked is not None:
            rest = ""
            b = self.loop.brake if self.loop else None
            if b is not None and b.active:
                rest = (
                    "at rest, "
                    if b.at_rest and not b.gave_up
                    else "not at rest (braking timed out), "
                )
            self.get_logger().info(
                f"{self.stop_requested}: {rest}last command {safe} N m "
                + (
                    "acknowledged by the driver"
                    if acked
                    else "NOT acknowledged (no driver matched, or it is gone)"
                )
            )
        self.done = True

    def _stop_thread(self) -> None:
        if self._thread is not None:
            self._thread.stop()
            self._thread = None
        if self._taker is not None:
            self._taker.destroy()
            self._taker = None

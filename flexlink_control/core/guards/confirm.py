"""Whether a driver applies the commands it is sent, before the consistency monitor judges it.

A driver that reports its torque (``JointState.effort``) must first show that it follows the
commands: 20 samples in a row within 5 % of u_max of one of the last two commands, with a
command beyond that tolerance. A restarted driver whose command subscription is still being
matched by the middleware applies nothing for a while, and the monitor would read that as an
arm that does not answer. A driver that never follows the commands within ``confirm_timeout``
of commanding a torque is a fault; so, within ``frozen_timeout``, is one whose hub and tip
readings and effort all repeat exactly while it is commanded (its readings answer nothing it
is sent: frozen, the arm perhaps moving under the commands), unless the node knows that no
driver's command subscription is matched yet (``commands_matched`` False: a driver that echoes
the torque it got reports a steady 0 N m until then, and at rest a quantised encoder repeats).
A driver that reports no torque is trusted from the start (the monitor's ``arm_after`` still
applies).
"""

from __future__ import annotations

__all__ = ["DriverCheck"]


class DriverCheck:
    """The confirmation that a driver applies the commands (module docstring).

    Parameters
    ----------
    confirm_timeout : float
        Seconds of commanding a torque without the driver following it before it is a fault.
    frozen_timeout : float
        Seconds of commanding while its readings and effort repeat exactly before it is one.
    """

    def __init__(self, confirm_timeout: float = 2.0, frozen_timeout: float = 0.5) -> None:
        self.confirm_timeout = float(confirm_timeout)
        self.frozen_timeout = float(frozen_timeout)
        #: None: not known yet whether the driver reports its torque; False: it does, and has
        #: not yet shown that it applies the commands; True: the monitor may judge
        self.confirmed: bool | None = None
        #: the source that showed it (the node's lock: a publisher's id), kept through a gap
        self.by = None
        #: False while the node knows that the commands reach no subscriber
        self.commands_matched: bool | None = None
        self.frozen = False  # the last fault was the frozen readings'
        self.restart()

    def restart(self) -> None:
        """Count again from the next measurement (the monitor restarts)."""
        self.matched = self.pushing = self.frozen_push = 0
        self.last: tuple | None = None

    def judge(
        self, effort: float, yc: float, yt: float, u1: float, u2: float, u_max: float, dt: float
    ) -> bool | str | None:
        """One measurement of a driver that reports its torque and has not shown yet that it
        applies the commands: True once it has, a fault's reason, or None (not yet).

        Parameters
        ----------
        effort : float
            The torque it reports for the period that ended at the measurement [N m].
        yc, yt : float
            The measured hub and tip angles [rad].
        u1, u2 : float
            The last two commands sent [N m].
        u_max : float
            The torque limit [N m] (the tolerance is 5 % of it).
        dt : float
            The control period [s].
        """
        self.confirmed = False
        tol = 0.05 * u_max
        last, self.last = self.last, (yc, yt, effort)
        if abs(u1) > tol:
            self.pushing += 1
            if min(u1, u2) - tol <= effort <= max(u1, u2) + tol:
                self.matched += 1
            else:
                self.matched = 0
            same = last == self.last and self.commands_matched is not False
            self.frozen_push = self.frozen_push + 1 if same else 0
        if self.matched >= 20:
            self.confirmed = True
            return True
        self.frozen = self.frozen_push * dt > self.frozen_timeout
        if self.frozen:
            return (
                "the driver does not apply the commands: its hub and tip readings and its "
                f"effort ({effort:+.3g} N m) repeated exactly for {self.frozen_timeout:g} s of "
                f"commanding {u1:+.3g} N m (frozen, or deaf to what it is sent)"
            )
        if self.pushing * dt > self.confirm_timeout:
            return (
                f"the driver does not apply the commands: it reports {effort:+.3g} N m while "
                f"{u1:+.3g} N m was commanded, for {self.confirm_timeout:g} s of commanding"
            )
        return None

"""The loop's guards for the arm a re-planned move fitted
(:class:`~flexlink_control.core.assembly.adaptive.AdaptiveMove`): the consistency monitor and the
brake made again on the fitted arm's model in the planner process (:func:`fitted_guards`, a job
after the fit's), then fed in the loop the samples they have not seen, a few a period
(:class:`PendingGuards`), and taken over by the loop's
:class:`~flexlink_control.core.guards.safety.SafeLoop` at or after the switch.

The design model's monitor reads an unknown payload's inertia as an input disturbance (0.43 N m
on a 0.05 kg payload: a false stop), and its brake brakes the design model's arm.
"""

from __future__ import annotations

from dataclasses import dataclass

from flexlink_control.core.assembly.builder import build_monitor
from flexlink_control.core.guards.brake import Brake
from flexlink_control.core.guards.monitor import MonitorConfig
from flexlink_control.core.parameters.config import ControllerConfig

__all__ = ["Guards", "PendingGuards", "fitted_guards"]


@dataclass(frozen=True)
class Guards:
    """What the loop's consistency monitor and brake are made of (the job makes them again for
    the arm it fits: :func:`replan`): the monitor's settings, its filter's disturbance process
    noise (:attr:`ConsistencyMonitor.q
    <flexlink_control.core.guards.monitor.ConsistencyMonitor.q>`, kept: one filter design), the
    safe torque.
    """

    monitor: MonitorConfig
    q: float | None
    safe_torque: float = 0.0


def fitted_guards(arm: ControllerConfig, g: Guards, theta_c, theta_t, u, reported: bool, delay):
    """A job: the loop's consistency monitor and brake made again on the fitted arm's model
    (``g``'s settings and filter tuning), the monitor fed samples 0..n-1 from the rest state
    that explains the first. Returns (monitor, brake).

    Parameters
    ----------
    arm : ControllerConfig
        The arm fitted (:attr:`Replanned.arm_config`).
    g : Guards
        The loop's guards' settings.
    theta_c, theta_t : sequence of float, length n or more
        The measured hub and tip angles [rad].
    u : sequence of float, length n
        The torques of periods 0..n-1 [N m]: what acted (``reported``), else the law's commands,
        taken with its timing contract ``delay`` (``control.delay_periods``).
    reported : bool
        Whether ``u`` is the driver's reported effort.
    delay : int
        Periods from a command's computation to its action.
    """
    mon = build_monitor(arm, g.monitor, g.q)
    mon.reset((float(theta_c[0]), float(theta_t[0])))
    mon.delay = 0 if reported else min(int(delay), 1)
    for j in range(len(u)):
        mon.feed(float(theta_c[j]), float(theta_t[j]), float(u[j]))
    return mon, Brake(mon, g.safe_torque)


class PendingGuards:
    """The guards for the arm fitted on their way to the loop: their job (a Future) or the
    (monitor, brake) made, and the first sample the monitor has not been fed.

    Parameters
    ----------
    made : Future or (ConsistencyMonitor, Brake)
        The job of :func:`fitted_guards`, or its result.
    first : int
        The first sample the monitor was not fed.
    """

    def __init__(self, made, first: int) -> None:
        self.job = None if isinstance(made, tuple) else made
        self.monitor, self.brake = made if isinstance(made, tuple) else (None, None)
        self.next = first

    def advance(self, theta_c, theta_t, u, most: int) -> bool:
        """The job's result once it is done, then the monitor fed at most ``most`` of the
        samples it has not seen; whether it is up to ``len(u)``. Raises what the job raised.

        Parameters
        ----------
        theta_c, theta_t : sequence of float
            The measured hub and tip angles of the move's samples [rad].
        u : sequence of float
            The torque over the period after each sample, as far as it is known [N m].
        most : int
            The samples fed at most.
        """
        if self.job is not None:
            if not self.job.done():
                return False
            job, self.job = self.job, None
            self.monitor, self.brake = job.result()
        m, end = self.monitor, min(len(u), self.next + most)
        for j in range(self.next, end):
            m.feed(theta_c[j], theta_t[j], u[j])
        self.next = end
        return end == len(u)

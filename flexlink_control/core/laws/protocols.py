"""What the loop's parts need of each other: a control law (:class:`ControlLaw`, run by the
safe loop) and a reference (:class:`ReferenceSignal`, what the law tracks and the monitor bounds).
Structural types: the FO-SMC law, the baselines, the regulation/tracking reference and the planned
moves satisfy them without inheriting from them.
"""

from __future__ import annotations

from typing import Protocol

from flexlink_control.core.laws.controller import StepResult

__all__ = ["ControlLaw", "ReferenceSignal"]


class ControlLaw(Protocol):
    """What :class:`SafeLoop` runs: :class:`~flexlink_control.core.laws.controller.FOSMC`, or a
    baseline law with the same ``reset`` and ``step``. The effort hooks are optional (a law
    without them is stepped without the reported torque and is not retracted):
    ``accepts_effort`` (``step(..., effort=...)`` corrects its observer), ``expected_effort``
    (the torque it expects the driver to report) and ``retract(acted)`` (a withheld answer).
    """

    initialised: bool
    u_max: float

    def reset(self, y=None) -> None:
        """Start again.

        Parameters
        ----------
        y : (float, float), optional
            The measurement to start from (None: at the next step).
        """

    def step(self, theta_c: float, theta_t: float, *ref: float, **effort) -> StepResult:
        """One control step.

        Parameters
        ----------
        theta_c, theta_t : float
            The measured hub and tip angles [rad].
        *ref : float
            The reference tuple.
        **effort : float
            ``effort=``: the torque the driver reports (with ``accepts_effort``).
        """


class ReferenceSignal(Protocol):
    """A reference: :class:`~flexlink_control.core.planning.reference.Reference`,
    :class:`~flexlink_control.core.planning.PlannedReference` or
    :class:`~flexlink_control.core.planning.MoveSequence`.
    """

    @property
    def target(self) -> float:
        """Where the move ends [rad]."""

    def __call__(self, t: float) -> tuple[float, float, float]:
        """theta_d, theta_d' and theta_d'' at t.

        Parameters
        ----------
        t : float
            Time since the reference's start [s].
        """

    def full(self, t: float) -> tuple[float, float, float, float, float]:
        """theta_d and its first four derivatives at t (the quasi-static feedforward's).

        Parameters
        ----------
        t : float
            Time since the reference's start [s].
        """

    def envelope(self) -> tuple[float, float, float]:
        """(lowest angle, highest angle, highest speed) of the move (the monitor's limits)."""

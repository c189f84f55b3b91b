"""References the controller tracks: the scenarios' (:class:`Reference`) and a planned
move's (:class:`PlannedReference`; a sequence of moves, :class:`MoveSequence`).

The scenarios' references are theta_d(t) with its first and second derivatives
[rad, rad/s, rad/s^2]:

* ``regulation``: theta_d = target (the paper uses pi/4);
* ``tracking``: the paper's theta_d(t) = exp(-t/2) sin t + 1 - exp(-t/2);
* ``step``: ``initial`` until ``step_time``, then ``target``;
* ``ramp``: from ``initial`` at ``rate`` rad/s until ``target`` is reached.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flexlink_control.core.errors import ConfigError
from flexlink_control.core.model import state_space
from flexlink_control.core.planning.plan import Plan

__all__ = ["Reference", "REFERENCE_MODES", "PlannedReference", "MoveSequence"]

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


# ---------------------------------------------------------------------- the reference
class PlannedReference:
    """A plan as the FO-SMC reference: the planned state (its design-model part) is x_d and
    the planned torque the feedforward, so the sliding mode acts on the deviation from the plan.

    The law needs x_d only through Gamma x_d and Gamma x_d' (:meth:`FOSMC.law`), and x_d' =
    A x_d + B u_ff of the design model is exact between samples (the plan holds each torque
    over its period). The modes the plan knows beyond the design model deflect the measurement
    along the plan; that deflection is taken off the measurement before the observer sees it
    (as ``reference.feedforward: quasi_static`` does for its static one).

    :meth:`full` gives, per time, ``(theta_d, Gamma x_d, Gamma x_d', dy_c, dy_t)``: the planned
    tip angle, the two products, and the offsets off the hub and tip measurement; a controller
    built for a planned reference (``FOSMC(planned=True)``) reads them so. Time runs from the
    first measurement; after the move the reference rests on the target.

    Parameters
    ----------
    plan : Plan
        The plan (with at least the design model's modes).
    design : Design
        The design the plan is bound to (same model, same period).
    """

    mode = "planned"

    def __init__(self, plan: Plan, design) -> None:
        dm = design.design_model
        n = dm.nmodes
        if plan.modes < n:
            raise ConfigError(
                f"the plan knows {plan.modes} modes, the design model {n}: re-plan with "
                "'flexlink plan' for this controller"
            )
        if abs(plan.dt - design.dt) > 1e-12:
            raise ConfigError(
                f"the plan is at {1 / plan.dt:g} Hz, the controller at {1 / design.dt:g} Hz: "
                "re-plan with 'flexlink plan' for this controller"
            )
        mine = state_space(plan.modal, n)
        if not (
            np.allclose(mine.A, dm.A, rtol=1e-9, atol=1e-12)
            and np.allclose(mine.B, dm.B, rtol=1e-9, atol=1e-12)
            and np.allclose(mine.C, dm.C, rtol=1e-9, atol=1e-12)
        ):
            raise ConfigError(
                "the plan was made for another model than this controller's design model: "
                "re-plan with 'flexlink plan' for this controller"
            )
        self.plan = plan
        self.dt = plan.dt
        nq_p, nq = plan.modes + 1, n + 1
        idx = np.r_[0:nq, nq_p : nq_p + nq]
        X = plan.x
        Xd = X[:, idx]
        U = np.append(plan.u, 0.0)  # at rest on the target after the move
        gam = design.surface.Gamma[0]
        sp = state_space(plan.modal)  # the plan's model: hub and tip of all its modes
        C, tip = sp.C, sp.tip_row  # C: what is measured (the tip channel may be a strain)
        self._theta = X @ tip
        self._gxd = Xd @ gam
        self._gdxd = (Xd @ dm.A.T + np.outer(U, dm.B[:, 0])) @ gam
        off = X @ C.T - Xd @ dm.C.T
        self._off_c, self._off_t = off[:, 0], off[:, 1]
        self._dtheta = X[:, nq_p:] @ tip[:nq_p]  # the tip's rate (the row acts on positions)
        self._last = X.shape[0] - 1

    @property
    def target(self) -> float:
        """The move's target angle [rad]."""
        return self.plan.target

    def _k(self, t: float) -> int:
        k = int(round(t / self.dt))
        return 0 if k < 0 else (self._last if k > self._last else k)

    def full(self, t: float) -> tuple[float, float, float, float, float]:
        """The law's reference tuple at t: (theta_d, Gamma x_d, Gamma x_d', dy_c, dy_t).

        Parameters
        ----------
        t : float
            Time from the start of the move [s].
        """
        k = self._k(t)
        return (
            float(self._theta[k]),
            float(self._gxd[k]),
            float(self._gdxd[k]),
            float(self._off_c[k]),
            float(self._off_t[k]),
        )

    def __call__(self, t: float) -> tuple[float, float, float]:
        """The planned tip angle and rate at t (and 0: the plan's acceleration is not kept)."""
        k = self._k(t)
        return float(self._theta[k]), float(self._dtheta[k]), 0.0

    def envelope(self) -> tuple[float, float, float]:
        """(lowest, highest, fastest |rate|) of the planned tip, the plan scanned whole (the
        monitor's runaway limits).
        """
        th = self._theta
        return float(th.min()), float(th.max()), float(np.abs(self._dtheta).max())


class MoveSequence:
    """Planned moves one after another, each started at a time, as one reference (what fo_smc
    runs with ``reference.mode: planned`` and no plan file: it holds the first measured angle and
    plans a move per goal).

    Before the first move and between moves the reference rests: x_d is the rest state at the
    last target (Gamma x_d = Gamma_theta theta, Gamma x_d' = 0, no offsets). A move must start
    where the one before it ends, at rest, and no earlier than its end. :meth:`full` gives the
    tuple of :class:`PlannedReference`.

    Parameters
    ----------
    design : Design
        The design every move is bound to.
    hold : float
        The angle held before the first move [rad].
    """

    mode = "planned"

    def __init__(self, design, hold: float) -> None:
        if not math.isfinite(hold):
            raise ConfigError(f"the hold angle must be finite; got {hold!r}")
        self._design = design
        self._g_pos = float(design.surface.Gamma[0][0])
        self.hold = float(hold)
        self.moves: list[tuple[float, PlannedReference]] = []

    @property
    def target(self) -> float:
        """Where the reference rests after the last move."""
        return self.moves[-1][1].target if self.moves else self.hold

    @property
    def end_time(self) -> float:
        """When the last move ends [s] (-inf before the first)."""
        if not self.moves:
            return -math.inf
        t0, r = self.moves[-1]
        return t0 + r.plan.horizon

    def add(self, t_start: float, plan: Plan) -> PlannedReference:
        """Start ``plan`` at ``t_start`` [s] (bound to the design); returns the bound move.

        Parameters
        ----------
        t_start : float
            When the move starts [s].
        plan : Plan
            The move, starting where the sequence rests.
        """
        if abs(plan.start - self.target) > 1e-9:
            raise ConfigError(
                f"the move starts at {plan.start:.6g} rad but the reference rests at "
                f"{self.target:.6g} rad"
            )
        if t_start < self.end_time - 1e-12:
            raise ConfigError(
                f"a move cannot start at {t_start:g} s, before the last one ends "
                f"({self.end_time:g} s)"
            )
        r = PlannedReference(plan, self._design)
        self.moves.append((float(t_start), r))
        return r

    def _current(self, t: float):
        for t0, r in reversed(self.moves):
            if t >= t0 - 1e-12:
                return t0, r
        return None

    def full(self, t: float) -> tuple[float, float, float, float, float]:
        """The law's reference tuple at t from the move under way (at rest: the hold angle).

        Parameters
        ----------
        t : float
            Time from the first measurement [s].
        """
        cur = self._current(t)
        if cur is None:
            return self.hold, self._g_pos * self.hold, 0.0, 0.0, 0.0
        t0, r = cur
        return r.full(t - t0)

    def __call__(self, t: float) -> tuple[float, float, float]:
        """The planned tip angle, rate and acceleration at t of the move under way."""
        cur = self._current(t)
        if cur is None:
            return self.hold, 0.0, 0.0
        t0, r = cur
        return r(t - t0)

    def envelope(self) -> tuple[float, float, float]:
        """(lowest angle, highest angle, highest speed) over the sequence's moves, each move's
        plan scanned whole.
        """
        lo = hi = self.hold
        v = 0.0
        for _, r in self.moves:
            a, b, s = r.envelope()
            lo, hi, v = min(lo, a), max(hi, b), max(v, s)
        return lo, hi, v

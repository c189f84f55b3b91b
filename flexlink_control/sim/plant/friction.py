"""Hub friction events: Coulomb friction and stiction on the hub's angular velocity.

``viscous * w + coulomb * sgn(w)`` on ``w = d/dt theta_c`` with breakaway torque ``stiction``
(>= coulomb). The viscous part is linear and lives in ``A`` (:class:`LinearPropagation`). The
dry part is exact between events: while the hub slips one way the Coulomb torque is a constant
input; while it is stuck, the hold torque (the one that keeps its acceleration at zero) absorbs
the input as long as it stays within the breakaway torque. A velocity reversal inside a
sub-step is located by linear interpolation of ``w``, then the exact propagation to that
instant, and the hub sticks there.

:class:`HubFriction` holds the period kernels: :meth:`~HubFriction.slip_period` (a period that
slips one way throughout, one product), :meth:`~HubFriction.stuck_period` (a stuck hub that
stays stuck, one product), :meth:`~HubFriction.event_period` (runs of sub-steps between events
at once) and :meth:`~HubFriction.substep` (one sub-step, the reference the others are tested
against).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flexlink_control.core.errors import ConfigError
from flexlink_control.sim.plant.linear import LinearPropagation

__all__ = ["Friction", "HubFriction", "sub_torques"]


@dataclass(frozen=True)
class Friction:
    """Hub friction: viscous [N m s/rad], Coulomb and breakaway (stiction) torques [N m]."""

    coulomb: float = 0.0
    viscous: float = 0.0
    stiction: float = 0.0  # 0: equal to coulomb

    def check(self) -> None:
        """Raise ConfigError unless every torque is finite and >= 0 and stiction >= Coulomb."""
        values = (self.coulomb, self.viscous, self.stiction)
        if min(values) < 0.0 or not all(math.isfinite(v) for v in values):
            raise ConfigError(f"friction torques must be finite and >= 0; got {self}")
        if self.stiction and self.stiction < self.coulomb:
            raise ConfigError(
                f"friction.stiction ({self.stiction}) must be >= friction.coulomb ({self.coulomb})"
            )

    @property
    def breakaway(self) -> float:
        """The torque a stuck hub needs to start moving [N m]."""
        return max(self.stiction, self.coulomb)

    @property
    def dry(self) -> bool:
        """Whether there is Coulomb friction or stiction (events to simulate)."""
        return self.coulomb > 0.0 or self.stiction > 0.0


def sub_torques(changes: list[tuple[int, float]], substeps: int) -> np.ndarray:
    """The command acting in each sub-step of a period, from ``(sub-step, command)`` pairs.

    Parameters
    ----------
    changes : list of (int, float)
        (sub-step, command) pairs, ascending, the first at sub-step 0.
    substeps : int
        Sub-steps per period.
    """
    if len(changes) == 1:
        return np.full(substeps, changes[0][1])
    u_sub = np.empty(substeps)
    ends = [c[0] for c in changes[1:]] + [substeps]
    for (j0, u), j1 in zip(changes, ends, strict=True):
        if j1 > j0:
            u_sub[j0:j1] = u
    return u_sub


class HubFriction:
    """The dry part of the hub's friction, on a linear propagation.

    Parameters
    ----------
    friction : Friction
        The torques, in the input's unit (volts for a DC motor).
    linear : LinearPropagation
        The plant's exact propagation (viscous friction in its ``A``).
    cv : ndarray
        The hub velocity row: ``w = cv @ x``.
    """

    def __init__(self, friction: Friction, linear: LinearPropagation, cv: np.ndarray) -> None:
        friction.check()
        self.friction = friction
        self._coulomb = friction.coulomb
        self.linear = linear
        self.cv = cv
        self._cvB = float(cv @ linear.b)
        self._cvA = cv @ linear.A
        self._stuck_powers: tuple[np.ndarray, np.ndarray] | None = None
        self._slip_powers: tuple[np.ndarray, ...] | None = None

    def slip_period(
        self, x: np.ndarray, changes: list[tuple[int, float]], extra: float
    ) -> tuple[np.ndarray, float] | None:
        """A period in one product for a hub slipping one way from its start to its end: the
        Coulomb torque is then a constant input. Returns (state, mean command), or None when the
        hub is at rest or reverses (or stops) inside the period: the event path takes it.

        Parameters
        ----------
        x : ndarray
            The state at the period's start.
        changes : list of (int, float)
            (sub-step, command) pairs, ascending, the first at sub-step 0.
        extra : float
            A constant input added to every command (a constant disturbance).
        """
        cv = self.cv
        w0 = float(cv @ x)
        if w0 == 0.0:
            return None
        direction = 1.0 if w0 > 0.0 else -1.0
        xn, mean = self.linear.period(x, changes, extra - self._coulomb * direction)
        if float(cv @ xn) * direction <= 0.0:
            return None
        return xn, mean

    def hold_torque(self, x: np.ndarray, u_ext: float) -> float:
        """The friction torque that keeps the hub's acceleration at zero.

        Parameters
        ----------
        x : ndarray
            The state (a stuck hub).
        u_ext : float
            The external hub input at that instant (command and disturbance).
        """
        return -(float(self._cvA @ x) / self._cvB + u_ext)

    def stop_hub(self, x: np.ndarray) -> None:
        """Zero the hub velocity in place (the impulse that stops a slipping hub as it sticks).

        Parameters
        ----------
        x : ndarray
            The state, changed in place.
        """
        x -= self.linear.b * (float(self.cv @ x) / self._cvB)

    def _stuck_run_powers(self) -> tuple[np.ndarray, np.ndarray]:
        """(M^k for k = 0..S, R) with M the stuck hub's sub-step and R[k] = cvA M^k / cvB, so
        that the hold torque k sub-steps on is -(R[k] x) - u_ext (built once).
        """
        if self._stuck_powers is None:
            lin = self.linear
            S, n = lin.substeps, lin.nstates
            P = np.eye(n) - np.outer(lin.b, self.cv) / self._cvB
            M = P @ (lin.As - np.outer(lin.bs, self._cvA) / self._cvB)
            pw = [np.eye(n)]
            for _ in range(S):
                pw.append(M @ pw[-1])
            R = np.array([self._cvA @ m for m in pw[:S]]) / self._cvB
            self._stuck_powers = (np.array(pw), R)
        return self._stuck_powers

    def stuck_period(self, x: np.ndarray, v_sub: np.ndarray) -> np.ndarray | None:
        """A stuck hub's period in one product: the state at its end, or None if it breaks away.

        While stuck, one sub-step is ``x <- P (A_s - b_s cvA / cvB) x`` whatever the input (the
        hold torque absorbs it; P zeroes the hub velocity), so S of them are one matrix power.
        Exact when the hold torque stays within the breakaway torque at every sub-step, checked
        at once for the sub-steps' inputs ``v_sub`` (commands plus constant disturbance).

        Parameters
        ----------
        x : ndarray
            The state at the period's start, the hub stuck.
        v_sub : ndarray
            The input of each sub-step (commands plus constant disturbance).
        """
        Mk, R = self._stuck_run_powers()
        hold = -(R @ x) - v_sub
        if np.max(np.abs(hold)) > self.friction.breakaway:
            return None
        return Mk[self.linear.substeps] @ x

    def _sub_powers(self):
        """Sub-step powers for :meth:`event_period` (built once): As^k (k = 0..S), the hub
        velocity rows cv As^k, the input columns As^k bs and the lower-triangular Toeplitz map
        from the sub-steps' inputs to the hub velocities after each sub-step.
        """
        if self._slip_powers is None:
            lin = self.linear
            S = lin.substeps
            pw = [np.eye(lin.nstates)]
            for _ in range(S):
                pw.append(lin.As @ pw[-1])
            Ap = np.array(pw)  # (S + 1, n, n)
            Gb = Ap[:S] @ lin.bs  # (S, n): As^k bs
            cw = Ap.transpose(0, 2, 1) @ self.cv  # (S + 1, n): cv As^k
            tw = Gb @ self.cv  # cv As^k bs
            T = np.zeros((S, S))
            for k in range(S):
                T[k, : k + 1] = tw[k::-1]
            self._slip_powers = (Ap, Gb, cw, T)
        return self._slip_powers

    def event_period(
        self, x: np.ndarray, stuck: bool, v_sub: np.ndarray, t0: float
    ) -> tuple[np.ndarray, bool]:
        """One period with the sub-steps' arithmetic, the runs between friction events at once.

        While slipping, the hub velocities after every remaining sub-step are one product (the
        Coulomb torque is a constant until the first reversal); while stuck, the hold torques
        are (:meth:`stuck_period`'s powers). Only the sub-step of an event (a reversal, a
        breakaway) is taken on its own (:meth:`substep`). Returns (state, stuck) at the end.

        Parameters
        ----------
        x : ndarray
            The state at the period's start.
        stuck : bool
            Whether the hub is stuck then.
        v_sub : ndarray
            The input of each sub-step (commands plus constant disturbance).
        t0 : float
            The period's start [s] (for a sinusoidal disturbance).
        """
        S = self.linear.substeps
        hs = self.linear.hs
        Ap, Gb, cw, T = self._sub_powers()
        Mk, R = self._stuck_run_powers()
        fr = self.friction
        j = 0
        while j < S:
            K = S - j
            m = 0
            if stuck:
                over = np.abs(R[:K] @ x + v_sub[j:]) > fr.breakaway  # |hold torque|
                m = int(over.argmax())
                if not over[m]:
                    m = K
                if m:
                    x = Mk[m] @ x
            else:
                w0 = float(self.cv @ x)
                if w0 != 0.0:
                    d = 1.0 if w0 > 0.0 else -1.0
                    v = v_sub[j:] - fr.coulomb * d
                    w = cw[1 : K + 1] @ x + T[:K, :K] @ v
                    bad = w * d <= 0.0 if fr.coulomb > 0.0 else w * d < 0.0
                    m = int(bad.argmax())
                    if not bad[m]:
                        m = K
                    if m:
                        x = Ap[m] @ x + v[:m][::-1] @ Gb[:m]
            j += m
            if j < S:  # the event's sub-step, on its own
                x, stuck = self.substep(x, stuck, float(v_sub[j]), t0 + j * hs)
                j += 1
        return x, stuck

    def substep(self, x: np.ndarray, stuck: bool, u: float, t: float) -> tuple[np.ndarray, bool]:
        """One sub-step from ``t`` with the input ``u``: (state, stuck) at its end.

        Parameters
        ----------
        x : ndarray
            The state at the sub-step's start.
        stuck : bool
            Whether the hub is stuck then.
        u : float
            The input over the sub-step (command plus constant disturbance).
        t : float
            The sub-step's start [s].
        """
        fr, lin = self.friction, self.linear
        hs = lin.hs
        if not fr.dry:
            return lin.propagate(x, u, t), False
        if stuck:
            f = self.hold_torque(x, lin.external(u, t))
            if abs(f) <= fr.breakaway:
                xn = lin.propagate(x, u + f, t)
                self.stop_hub(xn)
                return xn, True
            direction = -math.copysign(1.0, f)  # the hub starts to move against the hold torque
        else:
            direction = math.copysign(1.0, float(self.cv @ x))
        f = -fr.coulomb * direction
        xn = lin.propagate(x, u + f, t)
        w0, w1 = float(self.cv @ x), float(self.cv @ xn)
        if not (w1 * direction < 0.0 or (w1 == 0.0 and fr.coulomb > 0.0)):
            return xn, False
        # the hub reverses inside the sub-step: stop it there, then stick or slip back
        theta = w0 / (w0 - w1) if w0 != w1 else 0.0
        theta = min(1.0, max(0.0, theta))
        xm = lin.propagate(x, u + f, t, theta * hs) if theta > 0.0 else x.copy()
        self.stop_hub(xm)
        rest = (1.0 - theta) * hs
        if rest <= 1e-15 * hs:
            return xm, True
        fh = self.hold_torque(xm, lin.external(u, t + theta * hs))
        if abs(fh) <= fr.breakaway:
            xn = lin.propagate(xm, u + fh, t + theta * hs, rest)
            self.stop_hub(xn)
            return xn, True
        xn = lin.propagate(xm, u + fr.coulomb * math.copysign(1.0, fh), t + theta * hs, rest)
        return xn, False

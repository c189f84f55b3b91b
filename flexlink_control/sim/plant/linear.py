"""Linear propagation: the exact zero-order-hold response of ``x' = A x + b u`` over a period.

A period of ``h`` is split into ``substeps`` sub-steps of ``hs = h / substeps``; a torque held
from sub-step ``j0`` to ``j1`` adds :meth:`LinearPropagation.segment` times the torque to the
state at the period's end, so a period whose torque is piecewise constant on sub-steps is one
product (:meth:`LinearPropagation.period`, the kernel every closed loop uses). A sinusoidal
disturbance ``a sin(w t)`` on the input is exact too: its response over ``h`` or ``hs`` comes
from the exponential of ``A`` augmented with a harmonic oscillator.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import linalg

from flexlink_control.core.model import zoh

__all__ = ["LinearPropagation"]


class LinearPropagation:
    """The exact ZOH response of one input channel over periods and sub-steps.

    Parameters
    ----------
    A : ndarray, shape (n, n)
        Continuous-time dynamics (viscous hub friction folded in).
    B : ndarray, shape (n, 1)
        The input column (torque, or voltage for a DC motor).
    dt : float
        The period h [s].
    substeps : int
        Sub-steps per period (the resolution of a command's arrival and of friction events).
    amplitude : float
        Amplitude of the sinusoidal input disturbance (0: none), in the input's unit.
    frequency : float
        Its frequency [Hz].
    """

    def __init__(
        self,
        A: np.ndarray,
        B: np.ndarray,
        dt: float,
        substeps: int,
        *,
        amplitude: float = 0.0,
        frequency: float = 0.0,
    ) -> None:
        self.A = A
        self.B = B
        self.b = np.ascontiguousarray(B[:, 0])
        self.dt = float(dt)
        self.substeps = int(substeps)
        self.hs = self.dt / self.substeps
        self.Ad, self.Bd = zoh(A, B, self.dt)
        self.bd = np.ascontiguousarray(self.Bd[:, 0])
        self.As, Bs = zoh(A, B, self.hs)
        self.bs = np.ascontiguousarray(Bs[:, 0])
        self.amplitude = float(amplitude)
        self.omega = 2.0 * math.pi * float(frequency)
        if self.amplitude:
            self._sin_period = _sinusoid_zoh(A, self.b, self.dt, self.omega)
            self._sin_sub = _sinusoid_zoh(A, self.b, self.hs, self.omega)
        self._segments: dict[tuple[int, int], np.ndarray] = {}
        self._series: tuple | None = None
        #: the period's response to a torque held throughout (``segment(0, substeps)``)
        self.full = self.segment(0, self.substeps)

    @property
    def nstates(self) -> int:
        """Number of states."""
        return self.A.shape[0]

    def external(self, u: float, t: float) -> float:
        """The input at time ``t``: ``u`` plus the sinusoidal disturbance.

        Parameters
        ----------
        u : float
            The command (and constant disturbance).
        t : float
            Time [s].
        """
        if self.amplitude:
            return u + self.amplitude * math.sin(self.omega * t)
        return u

    def sinusoid(self, t: float, *, sub: bool = False) -> np.ndarray:
        """The sinusoidal disturbance's state increment over the period (or the sub-step) that
        starts at ``t``; zero without one.

        Parameters
        ----------
        t : float
            The start of the period or sub-step [s].
        sub : bool
            A sub-step's increment instead of the period's.
        """
        if not self.amplitude:
            return np.zeros(self.nstates)
        return self._sinusoid_at(self._sin_sub if sub else self._sin_period, t)

    def _sinusoid_at(self, M: tuple[np.ndarray, np.ndarray], t: float) -> np.ndarray:
        Ms, Mc = M
        w = self.omega
        return self.amplitude * (Ms * math.sin(w * t) + Mc * math.cos(w * t))

    def segment(self, j0: int, j1: int) -> np.ndarray:
        """The state increment per unit input held from sub-step ``j0`` to ``j1`` of a period,
        seen at the period's end: ``exp(A (h - j1 hs)) Gamma((j1 - j0) hs)`` (cached).

        Parameters
        ----------
        j0, j1 : int
            First and end sub-step of the torque's hold (0 <= j0 <= j1 <= substeps).
        """
        key = (j0, j1)
        g = self._segments.get(key)
        if g is None:
            S, hs = self.substeps, self.hs
            _, G = zoh(self.A, self.B, (j1 - j0) * hs)
            g = linalg.expm(self.A * ((S - j1) * hs)) @ G[:, 0]
            self._segments[key] = g
        return g

    def period(
        self, x: np.ndarray, changes: list[tuple[int, float]], extra: float = 0.0
    ) -> tuple[np.ndarray, float]:
        """The state one period on, and the period's mean command.

        Parameters
        ----------
        x : ndarray
            The state at the period's start.
        changes : list of (int, float)
            ``(sub-step, command)`` pairs, ascending, the first at sub-step 0: the command acts
            from its sub-step to the next pair's (the last to the period's end).
        extra : float
            A constant input added to every command (a constant disturbance, a Coulomb torque).

        Returns
        -------
        xn : ndarray
            The state at the period's end (without the sinusoidal disturbance, which
            :meth:`sinusoid` adds).
        mean : float
            The commands' mean over the period (what a driver reports as the effort).
        """
        if len(changes) == 1:
            u = changes[0][1]
            return self.Ad @ x + self.full * (u + extra), u
        S = self.substeps
        xn = self.Ad @ x
        total = 0.0
        ends = [c[0] for c in changes[1:]] + [S]
        for (j0, u), j1 in zip(changes, ends, strict=True):
            if j1 > j0:
                xn += self.segment(j0, j1) * (u + extra)
                total += u * (j1 - j0)
        return xn, total / S

    def propagate(self, x: np.ndarray, u: float, t: float, h: float | None = None) -> np.ndarray:
        """Exact ZOH over ``h`` (None: one sub-step, precomputed) with the constant input ``u``
        and the sinusoidal disturbance from ``t``.

        Parameters
        ----------
        x : ndarray
            The state at t.
        u : float
            The constant input.
        t : float
            The start [s] (for the sinusoidal disturbance).
        h : float, optional
            The length [s]; None for one sub-step.
        """
        if h is None:
            xn = self.As @ x + self.bs * u
            if self.amplitude:
                xn += self.sinusoid(t, sub=True)
            return xn
        if not self.amplitude and h <= self.hs:
            xn = self.short_zoh(x, u, h)
            if xn is not None:
                return xn
        Ah, Bh = zoh(self.A, self.B, h)
        xn = Ah @ x + Bh[:, 0] * u
        if self.amplitude:
            xn += self._sinusoid_at(_sinusoid_zoh(self.A, self.b, h, self.omega), t)
        return xn

    def short_zoh(self, x: np.ndarray, u: float, h: float) -> np.ndarray | None:
        """The exact ZOH over a fraction ``h`` of a sub-step by the power series of exp(A h).

        Truncated where the next term is below 1e-17 relative for the whole sub-step:
        ``x(h) = sum_k h^k / k! (A^k x + h / (k + 1) A^k b u)``, with the powers A^k stacked
        once, so one product gives every A^k x. None when ||A hs|| is too large for a short
        series (the caller takes expm).

        Parameters
        ----------
        x : ndarray
            The state.
        u : float
            The constant input.
        h : float
            The length [s], at most a sub-step.
        """
        if self._series is None:
            self._series = self._build_series()
        if not self._series:
            return None
        m, P, PB, k, inv_f, inv_f1 = self._series
        hk = h**k
        return (hk * inv_f) @ (P @ x).reshape(m, -1) + (u * h) * ((hk * inv_f1) @ PB)

    def _build_series(self) -> tuple:
        n = self.nstates
        ref = float(np.linalg.norm(self.As, 1))
        pw, Ak, coef = [np.eye(n)], np.eye(n), 1.0
        while len(pw) < 40:  # until the next term is below 1e-17 of exp(A hs), 1-norm
            Ak = self.A @ Ak
            coef *= self.hs / len(pw)
            if coef * float(np.linalg.norm(Ak, 1)) <= 1e-17 * ref:
                break
            pw.append(Ak)
        else:
            return ()
        m = len(pw)
        P = np.vstack(pw)  # (m n, n)
        k = np.arange(m, dtype=float)
        fact = np.cumprod(np.concatenate(([1.0], k[1:])))  # k!
        return (m, P, (P @ self.b).reshape(m, -1), k, 1.0 / fact, 1.0 / (fact * (k + 1.0)))


def _sinusoid_zoh(A: np.ndarray, b: np.ndarray, h: float, w: float):
    """(Ms, Mc): the state increment over [t, t + h] of the input sin(w (t + s)) along b is
    ``Ms sin(w t) + Mc cos(w t)``, from the exponential of A augmented with an oscillator.
    """
    nx = A.shape[0]
    M = np.zeros((nx + 2, nx + 2))
    M[:nx, :nx] = A
    M[:nx, nx] = b  # input = first oscillator state c1(s) = sin(w (t + s))
    M[nx, nx + 1] = w  # c1' = w c2, c2' = -w c1  (c1 = sin, c2 = cos)
    M[nx + 1, nx] = -w
    E = linalg.expm(M * h)
    return np.ascontiguousarray(E[:nx, nx]), np.ascontiguousarray(E[:nx, nx + 1])

"""The modal model as a state space (torque in, hub and tip out) and its zero-order hold."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import linalg

from flexlink_control.core.model.modal import ModalData, root_strain_row
from flexlink_control.core.validation import check_positive


@dataclass(frozen=True)
class StateSpace:
    """Continuous-time model x' = A x + B u, y = C x.

    State ``x = [theta, p_1..p_n, theta_dot, p_1_dot..p_n_dot]``, input the command (the hub
    torque [N m], or a DC motor's voltage [V]), output ``y = [theta_c, theta_t]`` [rad].
    ``gain`` is the actuator's torque per command unit (1 for a torque).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    gain: float = 1.0
    #: the tip angle's row when C's second row measures something else (a root strain, a tip
    #: accelerometer); None: C[1] is the tip angle
    tip: np.ndarray | None = None
    #: a tip accelerometer's lever l (its channel l theta_t'' = l t (A x + B u): C[1] = l t A,
    #: the command's feedthrough l t B); 0: no accelerometer
    accel: float = 0.0

    @property
    def feedthrough(self) -> float:
        """D of the tip channel, y_t = C[1] x + D u: l t' B for an accelerometer (t' the tip
        angle's row moved onto the velocities), else 0.
        """
        return float(self.accel * (self.tip_rate_row() @ self.B[:, 0])) if self.accel else 0.0

    def tip_rate_row(self) -> np.ndarray:
        """The row with theta_t' = row x (the tip angle's row moved onto the velocities)."""
        return self._rate_row(self.tip_row)

    def _rate_row(self, row: np.ndarray) -> np.ndarray:
        """An angle's row (acting on the positions) moved onto the velocities: its rate's."""
        nq = self.nmodes + 1
        r = np.zeros(self.nstates)
        r[nq : 2 * nq] = row[:nq]
        return r

    def _accel_row(self, A: np.ndarray) -> np.ndarray:
        """An accelerometer's row l t' A for the dynamics A (the feedthrough is l t' B)."""
        return self.accel * (self.tip_rate_row() @ A)

    @property
    def tip_row(self) -> np.ndarray:
        """The row t with theta_t = t x (the true tip angle, whatever the tip channel is)."""
        return self.C[1] if self.tip is None else self.tip

    @property
    def nstates(self) -> int:
        """Number of states (2 nmodes + 2)."""
        return int(self.A.shape[0])

    @property
    def nmodes(self) -> int:
        """Number of flexible modes."""
        return (self.nstates - 2) // 2  # (an augmented model's extra state is not a mode)

    def with_input_disturbance(self) -> "StateSpace":
        """The model augmented with a constant disturbance d on the input (d' = 0):
        state [x; d], ``x' = A x + B (u + d)``, the same outputs.
        """
        nx = self.nstates
        A = np.zeros((nx + 1, nx + 1))
        A[:nx, :nx] = self.A
        A[:nx, nx:] = self.B
        B = np.vstack([self.B, np.zeros((1, self.B.shape[1]))])
        C = np.hstack([self.C, np.zeros((self.C.shape[0], 1))])
        tip = None if self.tip is None else np.append(self.tip, 0.0)
        if self.accel:  # the disturbance accelerates the tip as the command does
            C[1, nx] = self.feedthrough
        return StateSpace(A=A, B=B, C=C, gain=self.gain, tip=tip, accel=self.accel)

    def hub_velocity_row(self) -> np.ndarray:
        """The row c with theta_c' = c x (the hub angle's rate: its output row shifted onto the
        velocities).
        """
        return self._rate_row(self.C[0])

    def with_hub_damping(self, c: float) -> "StateSpace":
        """The model with viscous hub friction ``-c theta_c'`` added to the torque [N m s/rad]
        (a torque: B / gain is the input of a unit torque).

        Parameters
        ----------
        c : float
            The damping [N m s/rad].
        """
        if c == 0.0:
            return self
        A = self.A - (c / self.gain) * np.outer(self.B[:, 0], self.hub_velocity_row())
        C = self.C
        if self.accel:  # the accelerometer reads the damped model's acceleration
            C = C.copy()
            C[1] = self._accel_row(A)
        return StateSpace(A=A, B=self.B, C=C, gain=self.gain, tip=self.tip, accel=self.accel)

    def discretize(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """(Ad, Bd): exact zero-order hold at period ``dt`` (as python-control's
        ``StateSpace.sample(dt, 'zoh')``).

        Parameters
        ----------
        dt : float
            The period [s].
        """
        return zoh(self.A, self.B, dt)


def zoh(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order hold of x' = A x + B u over ``dt``: the matrix exponential of
    [[A, B], [0, 0]] dt.
    """
    check_positive("dt", dt)
    nx, nu = B.shape
    M = np.zeros((nx + nu, nx + nu))
    M[:nx, :nx] = A
    M[:nx, nx:] = B
    E = linalg.expm(M * dt)
    return E[:nx, :nx], E[:nx, nx:]


# ----------------------------------------------------------------------------
# Boundary-value problem
# ----------------------------------------------------------------------------


def state_space(modal: ModalData, n: int | None = None) -> StateSpace:
    """The paper's state-space model (eq. 8-10) with the first n modes, driven through the
    modal data's actuator: a DC motor scales B by its gain and adds its back-EMF damping; an
    actuator's own viscous damping (``actuator.viscous``) is added for either kind.

    Parameters
    ----------
    modal : ModalData
        The modes.
    n : int, optional
        Modes in the model (default: all).
    """
    m = modal if n is None else modal.truncated(n)
    k = m.nmodes
    nq = k + 1
    Om = m.omega
    Minv = np.concatenate(([1.0 / m.J], np.ones(k)))
    Kd = np.concatenate(([0.0], Om**2))
    Dd = np.concatenate(([0.0], 2.0 * m.zeta * Om))
    A = np.zeros((2 * nq, 2 * nq))
    A[:nq, nq:] = np.eye(nq)
    A[nq:, :nq] = -np.diag(Minv * Kd)
    A[nq:, nq:] = -np.diag(Minv * Dd)
    B = np.zeros((2 * nq, 1))
    B[nq:, 0] = Minv * np.concatenate(([1.0], m.phi_prime_0))
    C = np.zeros((2, 2 * nq))
    C[0, 0] = 1.0
    C[0, 1:nq] = m.phi_prime_0
    C[1, 0] = 1.0
    C[1, 1:nq] = m.phi_tip / m.length
    tip = None
    if m.tip_sensor == "root_strain":  # the tip channel measures the root strain
        tip = C[1].copy()
        C[1] = 0.0
        C[1, 1:nq] = root_strain_row(m)
    ss = StateSpace(A=A, B=B, C=C, tip=tip)
    act = m.actuator
    ss = ss.with_hub_damping(act.damping)
    if act.motor:
        ss = StateSpace(A=ss.A, B=ss.B * act.gain, C=ss.C, gain=act.gain, tip=ss.tip)
    if m.tip_sensor == "tip_acceleration":  # l theta_t'' = l t' (A x + B u), A, B as driven
        t = ss.C[1].copy()
        ss = StateSpace(A=ss.A, B=ss.B, C=ss.C.copy(), gain=ss.gain, tip=t, accel=m.length)
        ss.C[1] = ss._accel_row(ss.A)
    return ss

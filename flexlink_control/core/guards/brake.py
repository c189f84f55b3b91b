"""The controlled stop: the link braked to rest within u_max, its flexible modes too, on the
consistency monitor's model (:mod:`flexlink_control.core.guards.monitor`): on its filtered state,
or on the model alone (open loop) after a measurement fault.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from flexlink_control.core.guards.monitor import ConsistencyMonitor

__all__ = ["Brake"]


class Brake:
    """The controlled stop: the link braked to rest within u_max, its flexible modes too, then
    the safe torque.

    The brake is a discrete LQR (python-control's ``dlqr``) on the monitor's model without the
    rigid angle and the disturbance: the state ``[p_1..p_n, theta', p_1'..p_n']``, weighted by
    its energy (``J theta'^2 + sum p_i'^2 + omega_i^2 p_i^2``), the torque weighted so that the
    rigid body's rate alone would decay with ``time_constant``. It runs on the monitor's filtered
    state (the measurements) or, after a measurement fault, on the model alone (open loop).

    Rest is judged from the model and, on the measurements, from them too: the hub's and the
    tip's estimated rates below ``rest_speed`` and the estimated ringing of both below half
    ``rest_range``, and (braking on the measurements) the measured hub and tip each within
    ``rest_range`` over the last window, for ``rest_time`` or one period of the slowest mode,
    whichever is longer.

    Parameters
    ----------
    monitor : ConsistencyMonitor
        Gives the model's state (filtered, or open loop after a measurement fault).
    safe_torque : float
        Commanded once the arm is at rest [N m].
    rest_speed : float
        The hub's and the tip's rates below this count as rest [rad/s].
    rest_time : float
        ... for this long at least [s].
    timeout : float
        Give up braking (the safe torque) after this long [s]: a brake that cannot stop the arm
        (a reversed motor) must not push it on.
    rest_range : float, optional
        The measured range that counts as rest [rad]; default five times the noise the
        monitor's filter assumes, at least 0.5 mrad (a sensor's step and noise).
    time_constant : float
        The rigid body's rate decay under the brake in the linear zone [s] (the torque's weight).
        50 ms: a brake whose answers are withheld (a loaded driver: 20-50 % of them, the driver
        holding the last command) still reaches rest; at 10 ms it hunted at +-u_max under the
        holds and gave up (test_the_brake_on_the_model_reaches_rest_when_most_answers_are_
        withheld). The braking is at u_max until near rest, so it costs no time.
    modal_weight : float
        The modes' energy weight while the rigid body is braked (small: the rigid body first,
        the least travel).
    damp_weight : float
        The modes' energy weight once the rigid rate is below ``damp_below`` (the ringing damped).
    damp_below : float
        The rigid rate that starts the damping phase [rad/s].
    slew_time : float
        Open loop, the torque moves at most ``u_max`` per this long [s] while the rigid body is
        braked, and from the law's last command to the brake's own at the start (a stop near
        rest goes straight to the damping phase, whose first command jumped by 0.62 N m): a
        command that acts a period late (a late or lost answer, which the model cannot see
        without live measurements) then costs the arm a small impulse, not a whole step's (a
        late switch from +u_max to -u_max left the arm drifting 5.9 mrad/s). 0: no limit.
    """

    def __init__(
        self,
        monitor: ConsistencyMonitor,
        safe_torque: float = 0.0,
        rest_speed: float = 0.01,
        rest_time: float = 0.05,
        timeout: float = 5.0,
        rest_range: float | None = None,
        time_constant: float = 0.05,
        modal_weight: float = 0.01,
        damp_weight: float = 1.0,
        damp_below: float = 0.05,
        slew_time: float = 0.01,
    ) -> None:
        import control

        self.monitor = monitor
        self.safe_torque = safe_torque
        self.rest_speed = rest_speed
        self.rest_range = (
            max(5.0 * monitor.config.noise_std, 5e-4) if rest_range is None else rest_range
        )
        m = monitor
        nq = m.nq
        self._idx = slice(1, 2 * nq)  # [p, theta', p']: the rigid angle and d left out
        A = m.A[self._idx, self._idx]
        B = m.B[self._idx]
        g = abs(m.rigid_gain)  # rigid velocity per N m in one period: dt / J
        J = m.dt / g if g > 0 else 1.0
        omega2 = -np.array([m.A[nq + i, i] for i in range(1, nq)]) / m.dt  # ~ omega_i^2
        r = time_constant**2 / J

        def lqr(modes: float, rigid: float) -> np.ndarray:
            """The gain for the energy weights: the modes' times ``modes``, J theta'^2 times
            ``rigid``.
            """
            pos, vel = modes * np.maximum(omega2, 0.0), modes * np.ones(nq - 1)
            Q = np.diag(np.concatenate([pos, [rigid * J], vel])) * m.dt
            K, _, _ = control.dlqr(A, B[:, None], Q, np.array([[r * m.dt]]))
            return np.asarray(K)[0]

        self.gain = self.damp_gain = None
        if g > 0:
            self.gain = lqr(modal_weight, 1.0)
            # the damping phase: the rigid rate's weight (1..100) for the fastest slowest pole
            gains = [lqr(damp_weight, rw) for rw in (1.0, 3.0, 10.0, 30.0, 100.0)]
            slowest = [np.abs(np.linalg.eigvals(A - np.outer(B, K))).max() for K in gains]
            self.damp_gain = gains[int(np.argmin(slowest))]
        self.damp_below = damp_below
        self.slew = m.u_max * m.dt / slew_time if slew_time > 0 else math.inf  # N m a period
        self._u = 0.0  # the last command (the slew's start)
        self._joining = False
        self._damping = False
        # the rates' and the ringing's rows on [p, theta', p'], from the output rows
        C = m.C[:, : 2 * nq]
        self._rate_rows = np.zeros((2, 2 * nq - 1))
        self._rate_rows[:, nq - 1 :] = C[:, :nq]  # theta' and p' take the angles' coefficients
        self._ring = np.abs(C[:, 1:nq])  # each mode's share of the hub and the tip angle
        om = np.sqrt(np.maximum(omega2, 1e-12))
        self._omega = om
        slowest = math.pi / om.min() if om.size else 0.0  # half its period: its range
        self.rest_samples = max(1, int(round(max(rest_time, slowest) / m.dt)))
        self.timeout_samples = int(round(timeout / m.dt))
        self._yh = np.zeros((self.rest_samples, 2))
        self.open_loop = False
        self.active = False
        self.at_rest = False  # the braking is over (at rest, or given up: gave_up)
        self.gave_up = False
        self._still = 0
        self._k = 0
        self._n_meas = 0
        self._speed0 = 0.0

    def start(self, open_loop: bool, *, frozen: bool = False, last: float = 0.0) -> None:
        """Start braking (``open_loop``: the monitor's model runs without the measurements).

        Parameters
        ----------
        open_loop : bool
            The measurements are not trusted: the monitor's model runs open loop.
        frozen : bool
            Open loop from the frozen-source watch's prediction
            (:meth:`ConsistencyMonitor.start_from_freeze`); otherwise open loop restarts the
            model from before the suspicion began (:meth:`ConsistencyMonitor.rewind_open_loop`).
        last : float
            The last command sent before the stop (open loop, the brake's torque slews from it).
        """
        self.active, self.open_loop, self.at_rest = True, open_loop, False
        self.gave_up = False
        self._damping = False
        self._still = 0
        self._k = 0
        self._n_meas = 0
        self._u = last
        self._joining = True  # slewed from the law's last command until the brake's is reached
        if frozen:
            self.monitor.start_from_freeze()
        elif open_loop:
            self.monitor.rewind_open_loop()
        self._speed0 = abs(self.monitor.rigid_rate)

    @property
    def state(self) -> str:
        """What the brake does, in words (/diagnostics, the stop's log lines)."""
        if not self.at_rest:
            return "braking on the model (open loop)" if self.open_loop else "braking"
        rest = "braking given up, not at rest" if self.gave_up else "at rest"
        return f"{rest}, commanding {self.safe_torque} N m"

    @property
    def on_measurements(self) -> bool:
        """Whether the brake is braking on the measurements (active, closed loop, not over)."""
        return self.active and not self.open_loop and not self.at_rest

    def go_open_loop(self) -> None:
        """The measurements froze while braking on them: the rest of the brake on the model
        alone, from the frozen-source watch's prediction.
        """
        self.monitor.start_from_freeze()
        self.open_loop = True
        self._still = 0
        self._n_meas = 0

    def measured(self, yc: float, yt: float) -> None:
        """A measurement while braking on the measurements (the rest judgement's window).

        Parameters
        ----------
        yc, yt : float
            The measured hub and tip angles [rad].
        """
        self._yh[self._n_meas % self.rest_samples] = (yc, yt)
        self._n_meas += 1

    def held(self, u: float, y: tuple[float, float] | None = None) -> None:
        """A period without a command of the brake's (a stall's backlog, whose answers are not
        sent): the driver held ``u``, and the model runs through the period with it; the next
        command slews from it.

        Parameters
        ----------
        u : float
            The torque the driver held over the period [N m].
        y : (float, float), optional
            The measured hub and tip angles, braking on the measurements (None: open loop).
        """
        self._k += 1
        if y is not None:
            self.measured(*y)
        self.monitor.hold(u, y)
        if u != self._u:
            self._u = u
            self._joining = True

    def _model_at_rest(self) -> bool:
        x = self.monitor.z[self._idx]
        rates = self._rate_rows @ x
        if abs(rates[0]) >= self.rest_speed or abs(rates[1]) >= self.rest_speed:
            return False
        nq = self.monitor.nq
        amp = np.hypot(x[: nq - 1], x[nq:] / self._omega)  # each mode's ringing amplitude
        ring = self._ring @ amp
        return bool(ring.max() < 0.5 * self.rest_range)

    def _measured_at_rest(self) -> bool:
        if self._n_meas < self.rest_samples:
            return False
        span = self._yh.max(axis=0) - self._yh.min(axis=0)
        return bool(span.max() <= self.rest_range)

    def command(self, u_max: float, acting: float | None = None, ahead=()) -> float:
        """The brake's torque for this period (advance the open-loop model with it, or with
        ``acting``).

        Parameters
        ----------
        u_max : float
            The braking torque's limit [N m].
        acting : float, optional
            The torque that acts over this period, as the commands' send times tell it (None:
            the last command, one period late where the monitor's ``delay`` says so).
        ahead : sequence of float
            An answer sent late acts late: the torques that act from this measurement's tick
            up to the tick before the one from which this command acts (empty: it acts from the
            next). The command is computed from the model predicted over them, not from a state
            that is past by the time it acts (a backlog answered 90 ms late braked a rate the
            arm no longer had).
        """
        m = self.monitor
        self._k += 1
        z = m.z
        if len(ahead):
            z = z.copy()
            A, B = m.A, m.B
            for a in ahead:
                z = A @ z + B * a
        rate = float(z[m.nq])
        if self.at_rest:
            u = self.safe_torque
        else:
            if self._model_at_rest():
                self._still += 1
            else:
                self._still = 0
            rest = self._still >= self.rest_samples and (
                self.open_loop or self._measured_at_rest()
            )
            diverging = abs(rate) > 2.0 * self._speed0 + 1.0
            if rest or self._k > self.timeout_samples or diverging or self.gain is None:
                self.at_rest = True  # the braking is over: rest, or given up (gave_up)
                self.gave_up = not rest
                u = self.safe_torque
            else:
                if not self._damping and abs(rate) < self.damp_below:
                    self._damping = True
                K = self.damp_gain if self._damping else self.gain
                u = -float(K @ z[self._idx])
                u = u_max if u > u_max else (-u_max if u < -u_max else u)
                if self.open_loop and (self._joining or not self._damping):  # slewed
                    lo, hi = self._u - self.slew, self._u + self.slew
                    self._joining = self._joining and not lo <= u <= hi
                    u = hi if u > hi else (lo if u < lo else u)
        if self.open_loop:
            if acting is None:
                m.predict(u)
            else:
                m.hold(acting, sent=u)
        self._u = u
        return u

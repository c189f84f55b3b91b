"""Does the arm answer the commands? A consistency monitor and the controlled stop it starts.

The FO-SMC observer estimates two functionals, not the state, and the law trusts them. The
monitor is a second, independent estimate: a steady-state Kalman filter (python-control's
``dlqe``) of the design model with a constant input disturbance ``d`` as an extra state,

    z = [x; d],   x_{k+1} = A x_k + B (u_k + d_k),   d_{k+1} = d_k,   y_k = C x_k,

fed with every valid measurement and the torque that acts over the period after it (the command
computed from it; with a driver that applies commands a period late, the one before).
``d_hat`` is the part of the commands that the measurements say did not act. On a healthy arm it
is the disturbance, friction and model error the design already copes with; a source that does
not answer (a stale simulator, a frozen encoder, a cable off) makes it approach the command
itself, because the measured motion stays what it was while the torque changes. The monitor trips
when ``|d_hat|`` exceeds ``disturbance_limit`` for ``hold`` samples in a row (from
``arm_after`` seconds after a start on).

Beside it, a runaway check on the filtered state: the rigid body's speed beyond what the move needs
(twice the peak speed of a rest-to-rest bang-bang move over the commanded distance, plus the
reference's own speed) or the tip error far beyond the move.

The filter's gain is chosen from one number, ``response_time``: the disturbance process noise is
set (by bisection on a log scale) so that the estimate of a step disturbance reaches 63 % within
that time; :meth:`ConsistencyMonitor.detection_time` then gives, from the design, how long a
source that freezes while the law commands ``u`` takes to trip.

:class:`~flexlink_control.core.guards.brake.Brake` is the controlled stop it starts. When the
measurements are what tripped, the brake runs on the model alone: the filter is rewound to before
the suspicion began (its recent history is kept), or, for a frozen source, started from the
open-loop prediction of the last reading that changed, and run open loop on the commands sent.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flexlink_control.core.errors import ConfigError
from flexlink_control.core.model import StateSpace

#: the frozen-source watch's fast rule counts the predicted motion beyond this many standard
#: deviations of the prediction's own uncertainty (``ConsistencyMonitor._prediction_sigma``)
FREEZE_SIGMAS = 3.0

__all__ = ["MonitorConfig", "ConsistencyMonitor", "MonitorVerdict"]


@dataclass(frozen=True)
class MonitorConfig:
    """Settings of the consistency and runaway monitor (``monitor.*`` parameters).

    Parameters
    ----------
    disturbance_limit : float
        Trip when the estimated input disturbance exceeds this [N m]; 0 for 0.8 u_max (a
        source that freezes while the law saturates makes it approach u_max).
    arm_after : float
        The trip rules wait this long after a (re)start [s]: the filter starts from the rest
        state of the first measurement and needs a few response times to learn a deflection.
    response_time : float
        Time for the disturbance estimate to reach 63 % of a step [s].
    noise_std : float
        Measurement noise the filter assumes [rad].
    hold : int
        Samples in a row beyond a limit before the monitor trips.
    speed_factor : float
        The hub speed limit as a multiple of the speed the move needs.
    error_margin : float
        The tip error limit beyond the move's distance [rad].
    history : int
        Samples of filter history kept for the rewind of a measurement fault.
    modal_noise : float
        Process noise on the flexible modes' velocities [1/s per sample]: how much of a residual
        at the modes' frequencies (their frequency and damping errors) the modes' states absorb
        instead of the disturbance estimate.
    window : float
        The open-loop check's window [s]: every window the model restarts from the filter's
        state and runs on the commands alone.
    residual_limit : float
        Trip when the filter's rigid angle leaves that open-loop prediction by more than this
        [rad] (a source that stops while the arm moves: the filter takes a while to read it as
        a disturbance, while its rigid angle stops following the commands at once).
    freeze_motion : float
        A frozen source: a channel whose readings repeat exactly while the model, run open loop
        on the commands from the last reading that changed, predicts it moved more than this
        [rad] within ``freeze_window``, or more than ``freeze_drift`` over any time.
    freeze_window : float
        The time within which ``freeze_motion`` is judged [s].
    freeze_drift : float
        The predicted motion that makes readings repeated for any time a frozen source [rad]
        (the law pushing slowly against a source frozen near rest).
    hub_friction : float
        The command's change that a hub held by friction does not move under [N m]: its
        breakaway, with a dither's amplitude and the friction compensation riding on the
        command (0: a frictionless hub). ``freeze_drift``'s prediction counts only the
        commands' change beyond it (the law's command wanders by that much at rest on such an
        arm, and with an encoder's step the readings repeat meanwhile).
    """

    disturbance_limit: float = 0.0
    arm_after: float = 0.1
    response_time: float = 0.03
    noise_std: float = 1e-4
    hold: int = 5
    speed_factor: float = 2.0
    error_margin: float = 0.3
    history: int = 500
    modal_noise: float = 1e-3
    window: float = 0.05
    residual_limit: float = 0.025
    freeze_motion: float = 0.003
    freeze_window: float = 0.05
    freeze_drift: float = 0.02
    hub_friction: float = 0.0


@dataclass(frozen=True)
class MonitorVerdict:
    """Why the monitor tripped: ``kind`` is 'no_response' (the measurements do not follow the
    commands: not to be trusted), 'frozen' (they repeat while the commands move the arm: not to
    be trusted either) or 'runaway' (they are trusted, the arm is running away).
    """

    kind: str
    message: str


class ConsistencyMonitor:
    """The disturbance-augmented Kalman filter and its trip rules (module docstring).

    Parameters
    ----------
    model : StateSpace
        The continuous design model (state ``[theta, p.., theta', p'..]``, outputs hub, tip).
    dt : float
        The control period [s].
    u_max : float
        The torque limit [N m].
    config : MonitorConfig
        The settings.
    q : float, optional
        The disturbance's process noise variance; None: the one that meets
        ``config.response_time`` (a bisection of 40 filter designs). Given, one design: a monitor
        of another arm with the gain's tuning of this one (:meth:`take_over`).
    """

    def __init__(
        self,
        model: StateSpace,
        dt: float,
        u_max: float,
        config: MonitorConfig,
        q: float | None = None,
    ) -> None:
        if not config.response_time > 0.0:
            raise ConfigError(f"monitor.response_time must be > 0; got {config.response_time}")
        self.config = config
        self.dt = float(dt)
        self.u_max = float(u_max)
        self.limit = config.disturbance_limit or 0.8 * self.u_max
        aug = model.with_input_disturbance()
        self.A, B = aug.discretize(dt)
        self.B = B[:, 0].copy()
        self.C = aug.C
        #: the tip angle from the state when the tip channel measures something else (a root
        #: strain, an accelerometer), and an accelerometer's feedthrough (taken off its reading)
        self._tip = None if model.tip is None else aug.tip_row
        self._ft = model.feedthrough
        self.nz = self.A.shape[0]
        self.nq = model.nmodes + 1
        #: the disturbance's process noise variance of the filter's gain
        self.q = float(q) if q is not None else None
        self.L = self._gain() if q is None else self._gain_for(self.q)
        # the filter: z_{k+1} = (A - L C) z + B u + L y = M [z; u; y]
        self._M = np.hstack([self.A - self.L @ self.C, self.B[:, None], self.L])
        nz = self.nz
        # one product per sample for the filter, the open-loop check's prediction zp and the
        # filter's output: [z; zp; C z]_{k+1} = G [z; zp; u; y] (_w; z and zp are views of it)
        self._w = np.zeros(2 * nz + 3)
        self._iu = 2 * nz  # where the torque is in _w (then yc, yt)
        self.z = self._w[:nz]
        self._zp = self._w[nz : 2 * nz]  # the open-loop check's prediction
        G = np.zeros((2 * nz + 2, 2 * nz + 3))
        CM = self.C @ self._M
        G[:nz, :nz], G[:nz, 2 * nz :] = self._M[:, :nz], self._M[:, nz:]
        G[nz : 2 * nz, nz : 2 * nz], G[nz : 2 * nz, 2 * nz] = self.A, self.B
        G[2 * nz :, :nz], G[2 * nz :, 2 * nz :] = CM[:, :nz], CM[:, nz:]
        self._G = G
        self._r = np.zeros(2 * nz + 2)  # the product's result
        self._zz, self._r_zz = self._w[: 2 * nz], self._r[: 2 * nz]
        self._r_y = self._r[2 * nz :]
        #: the filter's output C z, kept with z by feed and refeed (None: computed when asked)
        self._yhat: list | None = None
        from flexlink_control.core.design import rest_state_map

        self._rest_map = rest_state_map(model.C)  # the controller's start: least deflection
        n = max(int(config.history), 2)
        self._hist_z = np.zeros((n, self.nz))
        self._hist_u = np.zeros(n)
        self._k = 0
        self._armed_at = 0
        self.initialised = False
        self._over = 0
        self.peak_ratio = 0.0  # largest |d_hat| / limit (and runaway ratio) since reset
        self.speed_limit = math.inf
        self.error_limit = math.inf
        # the rigid body's velocity gain per N m and period: 1/J dt
        self.rigid_gain = float(self.B[self.nq]) if self.nq < self.nz else 0.0
        # scratch for the per-sample updates (nothing allocated per sample)
        self._Mu = np.ascontiguousarray(self._M[:, self.nz])  # the filter's torque column
        self._cmu = (self.C @ self._Mu).tolist()  # its output's
        self._MuB = np.concatenate([self._Mu, self.B])  # a torque's change in z and zp
        self._t_zz = np.zeros(2 * self.nz)
        self._window = max(1, int(round(config.window / dt)))
        self._after_gap = max(1, int(round(config.arm_after / dt)))
        self.residual = 0.0
        # the frozen-source watch (freeze_check): the last reading, which channels have repeated
        # it since the snapshot, the snapshot run open loop on the commands, and the slow rule's
        # rigid displacement from the commands' change since then (scalars)
        self._ylast: tuple[float, float] | None = None
        self._rep = (False, False)
        self._rep_n = 0
        self._zf = np.zeros(self.nz)
        self._fast_n = max(1, int(round(config.freeze_window / dt)))
        #: the prediction's own uncertainty per channel, 0..fast_n samples after the snapshot:
        #: the fast rule counts the predicted motion beyond FREEZE_SIGMAS of it
        self._fsig = self._prediction_sigma(self._fast_n)
        self._qmin = [math.inf, math.inf]  # each channel's smallest change of reading seen
        self._slow = [0.0, 0.0, 0.0]  # rigid angle, rate, the command at the snapshot
        self._b_theta, self._b_rate = float(self.B[0]), self.rigid_gain
        self._y0 = (0.0, 0.0)  # the prediction at the snapshot
        #: periods from a command's computation to its action (the law's control.delay_periods,
        #: 0 or 1): with 1, the torque over the period after a measurement is the command before
        self.delay = 0
        self._pending = 0.0

    # ------------------------------------------------------------------ design
    def _gain_for(self, q: float) -> np.ndarray:
        import control

        nz = self.nz
        G = np.eye(nz)
        Q = np.zeros((nz, nz))
        nq = self.nq
        Q[: nz - 1, : nz - 1] = np.eye(nz - 1) * 1e-14
        # Unexplained modal accelerations: the modes' frequency and damping errors show up as
        # residuals at the modes' frequencies, to be absorbed by the modes' states rather than
        # read as an input disturbance. Not on the rigid body: its acceleration is the torque's,
        # and a frozen source must show up in d.
        for i in range(nq + 1, 2 * nq):
            Q[i, i] = self.config.modal_noise**2
        Q[-1, -1] = q
        R = np.eye(self.C.shape[0]) * self.config.noise_std**2
        L, P, _ = control.dlqe(self.A, G, self.C, Q, R)
        self._kf = (np.asarray(P), Q)  # the last gain's: _gain's final call is the filter's
        return np.asarray(L)

    def _prediction_sigma(self, n: int) -> np.ndarray:
        """The standard deviation of the open-loop prediction's motion on each channel after
        0..n samples, by the filter's own model: C [(A^j - I) P (A^j - I)' + sum_i A^i Q A^i']
        C' (the estimate's error at the snapshot, P, carried on; the modes' and the torque's
        process noise since). Shape (n + 1, 2): the hub's and the tip channel's.
        """
        P, Q = self._kf
        A, nz = self.A, self.nz
        rows = self.C[:2]
        out = np.zeros((n + 1, 2))
        Aj, W, eye = np.eye(nz), np.zeros((nz, nz)), np.eye(nz)
        for j in range(1, n + 1):
            W = A @ W @ A.T + Q
            Aj = A @ Aj
            D = Aj - eye
            S = D @ P @ D.T + W
            out[j] = np.sqrt(np.maximum(np.einsum("ij,jk,ik->i", rows, S, rows), 0.0))
        return out

    def step_response(self, L: np.ndarray, n: int) -> np.ndarray:
        """The estimate d_hat after each of n samples of a unit step disturbance (error
        dynamics e_{k+1} = (A - L C) e_k from a unit error in d).

        Parameters
        ----------
        L : ndarray
            The filter's gain.
        n : int
            Samples.
        """
        F = self.A - L @ self.C
        e = np.zeros(self.nz)
        e[-1] = 1.0
        out = np.empty(n)
        for k in range(n):
            e = F @ e
            out[k] = 1.0 - e[-1]
        return out

    def _gain(self) -> np.ndarray:
        target = self.config.response_time
        n = int(math.ceil(4 * target / self.dt)) + 10

        def rise(q: float) -> float:
            r = self.step_response(self._gain_for(q), n)
            hit = np.nonzero(r >= 1.0 - math.exp(-1.0))[0]
            return (hit[0] + 1) * self.dt if hit.size else math.inf

        lo, hi = -12.0, 6.0  # log10 of the disturbance's process noise variance
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            if rise(10.0**mid) > target:
                lo = mid
            else:
                hi = mid
        self.q = 10.0**hi
        return self._gain_for(self.q)

    def detection_time(self, u: float | None = None) -> float:
        """Seconds from a source freezing while the law commands ``u`` (u_max by default) to the
        trip: the step response of d_hat crossing the limit, plus ``hold`` samples.

        Parameters
        ----------
        u : float, optional
            The torque commanded while the source is frozen [N m] (default u_max).
        """
        u = self.u_max if u is None else abs(u)
        if u <= self.limit:
            return math.inf
        n = int(50 * self.config.response_time / self.dt) + 10
        r = self.step_response(self.L, n) * u
        hit = np.nonzero(r > self.limit)[0]
        return math.inf if not hit.size else (hit[0] + 1 + self.config.hold) * self.dt

    def __setstate__(self, state: dict) -> None:
        """A monitor unpickled (made in another process: the re-planned move's fit): its views
        onto its own buffers again (pickle copies a view as an array of its own).
        """
        self.__dict__.update(state)
        nz, w, r = self.nz, self._w, self._r
        self.z, self._zp, self._zz = w[:nz], w[nz : 2 * nz], w[: 2 * nz]
        self._r_zz, self._r_y = r[: 2 * nz], r[2 * nz :]

    def take_over(self, old: ConsistencyMonitor) -> None:
        """Judge from now on in place of ``old``, fed the same samples on another arm's model
        (the re-planned move's fitted arm): its limits, its timing contract, what it learnt of
        the sensors and when it arms are taken from ``old``, its filter is its own. A count
        toward a trip starts again, and so does the frozen-source watch (from the next reading
        that repeats).

        Parameters
        ----------
        old : ConsistencyMonitor
            The monitor replaced (fed up to the same sample).
        """
        self.delay, self._pending = old.delay, old._pending
        self.speed_limit, self.error_limit = old.speed_limit, old.error_limit
        self.peak_ratio, self.initialised = old.peak_ratio, old.initialised
        self._armed_at = self._k + max(old._armed_at - old._k, 0)
        self._qmin, self._ylast = list(old._qmin), old._ylast
        self._over, self._rep_n, self._rep = 0, 0, (False, False)

    # ------------------------------------------------------------------ run
    def reset(self, y, distance: float = 0.0, reference_speed: float = 0.0) -> None:
        """Start from the rest state that explains ``y``; the runaway limits from the move.

        ``distance`` is how far the move goes [rad] and ``reference_speed`` the reference's
        largest speed [rad/s]: the speed limit is ``speed_factor`` times the peak speed of a
        bang-bang move over the distance plus the reference's speed; the tip error limit the
        distance plus ``error_margin``.

        Parameters
        ----------
        y : (float, float)
            The measurement (theta_c, theta_t) [rad].
        distance : float
            How far the move goes [rad].
        reference_speed : float
            The reference's largest speed [rad/s].
        """
        self._w[:] = 0.0
        self.z[: self.nz - 1] = self._rest_map @ np.asarray(y, dtype=float)
        self._zp[:] = self.z
        self._yhat = None
        self.residual = 0.0
        self._ylast, self._rep_n = None, 0
        self._pending = 0.0
        self._k = 0
        self._armed_at = int(round(self.config.arm_after / self.dt))
        self._over = 0
        self.peak_ratio = 0.0
        self.initialised = True
        a = abs(self.rigid_gain) / self.dt * self.u_max  # u_max / J [rad/s^2]
        v_need = math.sqrt(a * abs(distance)) + abs(reference_speed)
        self.speed_limit = self.config.speed_factor * max(v_need, 0.1)
        self.error_limit = abs(distance) + self.config.error_margin

    def reset_for_move(self, y, move: tuple[float, float, float]) -> None:
        """:meth:`reset` with the runaway limits of a reference's envelope ``(lowest angle,
        highest angle, largest speed)``
        (:meth:`~flexlink_control.core.planning.reference.Reference.envelope`)
        seen from the tip angle ``y[1]``.

        Parameters
        ----------
        y : (float, float)
            The measurement (theta_c, theta_t) [rad].
        move : (float, float, float)
            The reference's envelope: lowest angle, highest angle [rad], largest speed [rad/s].
        """
        lo, hi, speed = move
        yt = float(y[1])
        if self._tip is not None:  # the rest state's tip angle
            yt = float(self._tip[: self.nz - 1] @ (self._rest_map @ np.asarray(y, dtype=float)))
        self.reset(y, distance=max(abs(hi - yt), abs(lo - yt)), reference_speed=speed)

    @property
    def d_hat(self) -> float:
        """The estimated constant input disturbance [N m]."""
        return float(self.z[-1])

    @property
    def rigid_rate(self) -> float:
        """The estimated rigid-body rate theta' [rad/s]."""
        return float(self.z[self.nq])

    def y_hat(self) -> tuple[float, float]:
        """The filtered (predicted) hub and tip angles."""
        y = self._yhat
        if y is None:
            y = (self.C @ self.z).tolist()
        return y[0], y[1]

    def feed(self, yc: float, yt: float, u: float) -> None:
        """Filter the measurement ``(yc, yt)`` with ``u``, the torque commanded for the period
        after it.

        Parameters
        ----------
        yc, yt : float
            The measured hub and tip angles [rad].
        u : float
            The torque commanded for the period after the measurement [N m].
        """
        if self.delay:
            u, self._pending = self._pending, u
        if self._rep_n:
            self._freeze_advance(u)
        k, z, w, iu = self._k, self.z, self._w, self._iu
        i = k % self._hist_u.size
        self._hist_z[i] = z
        self._hist_u[i] = u
        if k % self._window == 0:
            self._zp[:] = z
        # the rigid angle: a modal coordinate that only the torque drives, so the modes'
        # frequency errors do not enter the comparison
        self.residual = abs(float(w[0]) - float(w[self.nz]))
        self._k = k + 1
        if self._ft:  # the reading has D times the torque of the period before it
            yt -= self._ft * float(w[iu])
        w[iu] = u
        w[iu + 1] = yc
        w[iu + 2] = yt
        r = self._r  # (not into w: the operands would overlap)
        np.dot(self._G, w, out=r)
        self._zz[:] = self._r_zz  # z and zp
        self._yhat = self._r_y.tolist()

    @property
    def repeating(self) -> bool:
        """Whether the frozen-source watch follows repeated readings (its prediction runs)."""
        return self._rep_n > 0

    def repeats(self, yc: float, yt: float) -> bool:
        """Whether the hub and the tip reading both repeat the last one exactly (a frozen
        message: its reported effort is the frozen one too, not the torque of the past period).

        Parameters
        ----------
        yc, yt : float
            The measured hub and tip angles [rad].
        """
        last = self._ylast
        return last is not None and yc == last[0] and yt == last[1]

    def _learn_steps(self, yc: float, yt: float, last, rc: bool, rt: bool) -> None:
        """Each channel's smallest change of reading seen so far (an encoder's step)."""
        q = self._qmin
        if not rc:
            d = abs(yc - last[0])
            if d < q[0]:
                q[0] = d
        if not rt:
            d = abs(yt - last[1])
            if d < q[1]:
                q[1] = d

    def freeze_check(self, yc: float, yt: float, judge: bool = True) -> MonitorVerdict | None:
        """A frozen source, judged before the measurement is fed: a channel that repeats its
        last reading exactly (a live sensor's noise or motion changes it) while the model, run
        open loop on the commands from the last reading that changed, predicts that the arm
        moved more than ``freeze_motion`` within ``freeze_window`` (a source frozen at speed:
        tripped within a few samples), or that the commands' change since then moved it more
        than ``freeze_drift`` (the law pushing slowly against a source frozen near rest; a
        steady command at rest predicts no motion, however long the readings repeat).

        Parameters
        ----------
        yc, yt : float
            The measured hub and tip angles [rad].
        judge : bool
            False: the reading is only followed, not judged (the driver has not yet shown that
            it applies the commands, whose motion the rule predicts); nor before ``arm_after``
            (a source frozen from the start is judged then, from its first repeated reading).
        """
        last, self._ylast = self._ylast, (yc, yt)
        if last is None or not self.initialised:
            self._rep_n = 0
            return None
        rc, rt = yc == last[0], yt == last[1]
        q = self._qmin  # each channel's smallest change seen: an encoder's step
        if not (rc and rt):
            self._learn_steps(yc, yt, last, rc, rt)
        if self._ft:  # an accelerometer's reading is not an angle: the hub alone
            rt = False
        if self._rep_n:
            rc, rt = rc and self._rep[0], rt and self._rep[1]
        if not (rc or rt):
            self._rep_n = 0
            return None
        if self._rep_n == 0:  # the filter's prediction for this sample from the last change
            self._zf[:] = self.z
            self._y0 = (float(self.C[0] @ self.z), float(self.C[1] @ self.z))
            self._slow[0], self._slow[1] = 0.0, float(self.z[self.nq])
            self._slow[2] = float(self._w[self._iu])
        self._rep = (rc, rt)
        self._rep_n += 1
        zf, C = self._zf, self.C
        moved = over = 0.0
        # the predicted motion since the last change (not the model's offset from the reading:
        # the light hub's prediction carries the modes' errors), and how far it goes beyond
        # FREEZE_SIGMAS of the prediction's own uncertainty (a coarse encoder's filter: on the
        # physical link with a 0.02 kg tip mass and a 0.5 mrad encoder the hub's prediction is
        # uncertain by 3 mrad after 30 samples, and a hub creeping at 8 mrad/s, its reading
        # repeated for 34 samples, was predicted to have moved 3.08 mrad: a healthy loop was
        # stopped; the paper's arm frozen at speed is predicted 77 mrad after 3 samples, 0.24
        # mrad its uncertainty). On a channel whose steps are coarser than the noise the filter
        # assumes (an encoder's); a finer one's reading does not repeat unless frozen
        # (a channel that has not changed yet is not known to be coarse: a source frozen from
        # its first reading is judged as before)
        sig = self._fsig[min(self._rep_n - 1, self._fast_n)]
        fine = self.config.noise_std
        cc, ct = fine <= q[0] < math.inf, fine <= q[1] < math.inf  # coarse channels
        if rc:
            moved = abs(float(C[0] @ zf) - self._y0[0])
            over = moved - (FREEZE_SIGMAS * sig[0] if cc else 0.0)
        if rt:
            m = abs(float(C[1] @ zf) - self._y0[1])
            moved = max(moved, m)
            over = max(over, m - (FREEZE_SIGMAS * sig[1] if ct else 0.0))
        # within the window from the last change, or from the arming for a source that repeats
        # from before it (judged from its first repeated reading)
        since = self._k - max(self._k - self._rep_n, self._armed_at)
        fast = since <= self._fast_n and over > self.config.freeze_motion
        # the slow rule judges a coarse channel's repeats only with the other's: at rest an
        # encoder's reading stays on its step while the other channel's changes (the tip at
        # rest, the hub hunting within its friction), and over seconds the open-loop
        # prediction of a wandering command drifts away from an arm that the law and its
        # friction hold
        one_coarse = (rc != rt) and (cc if rc else ct)
        slow = abs(self._slow[0]) > self.config.freeze_drift and not one_coarse
        if self._rep_n < 3 or not (fast or slow) or not judge or self._k < self._armed_at:
            return None
        which = " and ".join(n for n, r in (("hub", rc), ("tip", rt)) if r)
        return MonitorVerdict(
            "frozen",
            f"the measurements are frozen: the {which} reading repeated for {self._rep_n} "
            f"samples while the model predicts {1e3 * max(moved, abs(self._slow[0])):.3g} mrad "
            "of motion from the commands",
        )

    def _freeze_advance(self, u: float) -> None:
        """The frozen-source watch's predictions one period on under the command ``u``."""
        zf = self._zf
        zf[:] = self.A @ zf + self.B * u
        s = self._slow
        du = u - s[2]
        f = self.config.hub_friction
        if f:  # a hub held by friction does not move under less
            du = du - f if du > f else (du + f if du < -f else 0.0)
        s[0] += s[1] * self.dt + self._b_theta * du
        s[1] += self._b_rate * du

    def start_from_freeze(self) -> None:
        """The model's state becomes the frozen-source watch's open-loop prediction (the state
        for this sample from the last reading that changed), without the disturbance: the brake
        then runs on it.
        """
        self.z[:] = self._zf
        self._yhat = None
        # d_hat of a fast move is mostly the model's error, not a torque that goes on acting:
        # braked with it, the model's rest would be the arm's drift (as rewind_open_loop)
        self.z[-1] = 0.0
        self._rep_n = 0

    def coast(self, torques) -> None:
        """Measurements were lost (a gap the watchdog tripped on): run the filter and the
        open-loop check through the missing periods on the model alone, with ``torques`` the
        torque of each of them, so that the first measurement after the gap meets a prediction
        of where the arm went rather than one of where it was (which read as a disturbance the
        arm does not answer: a false trip mid-move).

        Parameters
        ----------
        torques : sequence of float
            The torque acting over each missing period, in order [N m].
        """
        if not self.initialised:
            return
        self._rep_n = 0  # the gap's readings are not the frozen-source watch's
        A, B, zp = self.A, self.B, self._zp
        for u in torques:
            i = self._k % self._hist_u.size
            self._hist_z[i] = self.z
            self._hist_u[i] = u
            if self._k % self._window == 0:
                zp[:] = self.z
            zp[:] = A @ zp + B * u
            self.z[:] = A @ self.z + B * u
            self._k += 1
        self._yhat = None
        if len(torques):
            self._w[self._iu] = torques[-1]
            # the reduced model's open-loop prediction over the gap is not the arm's (modes it
            # lacks, their errors): the filter converges again before the rules judge
            self._armed_at = max(self._armed_at, self._k + self._after_gap)
            self._over = 0

    def refeed(self, u: float) -> None:
        """The torque of the last :meth:`feed` was not sent and ``u`` acts instead (a withheld
        stale answer): the filter, the open-loop prediction and the history take ``u``, exactly
        (both are linear in the torque).

        Parameters
        ----------
        u : float
            The torque that acts instead [N m].
        """
        if self._k == 0:
            return
        du = u - float(self._w[self._iu])
        if du == 0.0:
            return
        self._w[self._iu] = u
        self._hist_u[(self._k - 1) % self._hist_u.size] = u
        if self._rep_n:  # the frozen-source watch's predictions took the command too
            self._zf += self.B * du
            self._slow[0] += self._b_theta * du
            self._slow[1] += self._b_rate * du
        t = self._t_zz  # z by the filter's torque column, zp by B: one product, one sum
        np.multiply(self._MuB, du, out=t)
        np.add(self._zz, t, out=self._zz)
        y = self._yhat
        if y is not None:
            c0, c1 = self._cmu
            self._yhat = [y[0] + c0 * du, y[1] + c1 * du]

    def check(self, yt: float, theta_d: float | None) -> MonitorVerdict | None:
        """The trip rules on the current (predicted) state; ``theta_d`` the reference angle
        (None: no tip-error rule).

        Parameters
        ----------
        yt : float
            The measured tip angle [rad].
        theta_d : float, optional
            The reference angle (None: no tip-error rule).
        """
        d = abs(float(self.z[-1]))
        v = abs(float(self.z[self.nq]))  # the rigid body's: the light hub rattles with the modes
        if self._tip is not None:  # the tip channel is not the tip angle: its estimate
            yt = float(self._tip @ self.z)
        err = abs(yt - theta_d) if theta_d is not None else 0.0
        ratios = (
            d / self.limit,
            v / self.speed_limit,
            err / self.error_limit,
            self.residual / self.config.residual_limit,
        )
        r = max(ratios)
        if self._k < self._armed_at:
            return None
        if r > self.peak_ratio:
            self.peak_ratio = r
        if r <= 1.0:
            self._over = 0
            return None
        self._over += 1
        if self._over < self.config.hold:
            return None
        if ratios[3] > 1.0:
            return MonitorVerdict(
                "no_response",
                f"the measured motion left the model's prediction from the commands by "
                f"{self.residual * 1e3:.3g} mrad (limit {self.config.residual_limit * 1e3:.3g})",
            )
        if ratios[0] > 1.0:
            return MonitorVerdict(
                "no_response",
                f"the arm does not answer the commands: estimated input disturbance "
                f"{self.z[-1]:+.3g} N m beyond {self.limit:.3g} N m",
            )
        if ratios[1] > 1.0:
            return MonitorVerdict(
                "runaway",
                f"runaway: speed {v:.3g} rad/s beyond {self.speed_limit:.3g} rad/s",
            )
        return MonitorVerdict(
            "runaway", f"runaway: tip error {err:.3g} rad beyond {self.error_limit:.3g} rad"
        )

    def replay(
        self, yc: np.ndarray, yt: np.ndarray, u: np.ndarray, theta_d: np.ndarray | None = None
    ) -> tuple[float, int | None]:
        """Run the monitor over a recorded or simulated loop (measurements and the torques
        commanded after them) without acting on it: (largest ratio to a trip limit after
        ``arm_after``, index of the first trip or None). The loop must start where the monitor
        was :meth:`reset`.

        Parameters
        ----------
        yc, yt : ndarray
            The measured hub and tip angles of every sample [rad].
        u : ndarray
            The torque commanded after each [N m].
        theta_d : ndarray, optional
            The reference angle of every sample (None: no tip-error rule).
        """
        first = None
        for k in range(len(u)):
            v = self.check(float(yt[k]), None if theta_d is None else float(theta_d[k]))
            if v is not None and first is None:
                first = k
            self.feed(float(yc[k]), float(yt[k]), float(u[k]))
        return self.peak_ratio, first

    def rewind_open_loop(self) -> None:
        """For a measurement fault: restart from the history before the suspicion began (the
        last sample whose d_hat was below a tenth of the limit, one response time earlier) with
        d = 0, and run the model open loop on the commands sent since.
        """
        n = self._hist_u.size
        avail = min(self._k, n)
        back = int(self.config.response_time / self.dt)
        start = self._k - avail
        for j in range(self._k - 1, self._k - avail - 1, -1):
            if abs(self._hist_z[j % n, -1]) < 0.1 * self.limit:
                start = max(j - back, self._k - avail)
                break
        z = self._hist_z[start % n].copy()
        z[-1] = 0.0
        for j in range(start, self._k):
            z = self.A @ z + self.B * self._hist_u[j % n]
        self.z[:] = z
        self._yhat = None

    def predict(self, u: float) -> None:
        """One period open loop under ``u`` (no measurement).

        Parameters
        ----------
        u : float
            The torque commanded for the period [N m] (with ``delay``, the one before acts).
        """
        if self.delay:
            u, self._pending = self._pending, u
        self.z[:] = self.A @ self.z + self.B * u
        self._yhat = None

    def hold(
        self, u: float, y: tuple[float, float] | None = None, sent: float | None = None
    ) -> None:
        """One period under ``u``, the torque that acted over it whatever was commanded (the
        driver held it, or a command acted late): fed the measurement ``y``, or open loop (None).

        Parameters
        ----------
        u : float
            The torque acting over the period [N m].
        y : (float, float), optional
            The measured hub and tip angles (None: open loop, as :meth:`predict`).
        sent : float, optional
            The command sent for the next period (with ``delay``, the pending one; None: ``u``
            stays pending).
        """
        if self.delay:
            self._pending = u
        if y is None:
            self.predict(u)
        else:
            self.feed(y[0], y[1], u)
        if self.delay and sent is not None:
            self._pending = sent

    def retract(self, u: float) -> None:
        """The command of the last :meth:`feed` was not sent and ``u`` is sent instead (a
        withheld stale answer): with ``delay`` it has not acted yet, and ``u`` will;
        without, :meth:`refeed`.

        Parameters
        ----------
        u : float
            The command sent instead [N m].
        """
        if self.delay:
            self._pending = u
        else:
            self.refeed(u)

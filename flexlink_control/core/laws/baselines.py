"""Baseline control laws for the same arm, behind FO-SMC's interface.

Every law has ``initialised``, ``reset(y=None)`` (from the first measurement), ``step(theta_c,
theta_t, theta_d, dtheta_d, ddtheta_d) -> StepResult`` (one step per sample; the torque applied,
after saturation, is what each law's internal state is fed), ``u_max`` and ``dt``, so that the
simulation, the safety loop and the node shell run any of them as they run
:class:`~flexlink_control.core.laws.controller.FOSMC`.

* :class:`PD` — collocated PD on the hub angle (passive: stable on any arm of this kind), with an
  optional tip term ``kt (theta_d - theta_t)`` and an optional input shaper on the reference;
* :func:`zv`, :func:`zvd` — the ZV and ZVD shapers (Singer and Seering 1990; Singhose 2009): for a
  mode of frequency omega and damping zeta, with K = exp(-zeta pi / sqrt(1 - zeta^2)) and the
  damped half period T = pi / (omega sqrt(1 - zeta^2)): ZV impulses [1, K] / (1 + K) at [0, T],
  ZVD [1, 2K, K^2] / (1 + K)^2 at [0, T, 2T];
* :class:`LQG` — discrete LQR (python-control ``dlqr``) on the design model plus the
  steady-state Kalman filter (``dlqe``) in its filtered form, with optional integral action on
  the tip error and the rigid-body feed-forward J theta_d'';
* :class:`FullStateSMC` — the paper's surface and law on the true state (what an observer can at
  best reach; not implementable: it reads the simulated plant's state);
* :class:`PlannedPD` — a planned move (``flexlink plan``): its torque open loop (``plan_ol``),
  or with PD on the deviation from the plan's hub and tip angles (``plan_pd``);
* :func:`time_optimal_bound` — the rigid time-optimal (bang-bang) move time, a number.

Nothing here imports ROS.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flexlink_control.core.errors import ConfigError
from flexlink_control.core.laws.controller import FOSMC, StepResult

__all__ = [
    "Shaper",
    "zv",
    "zvd",
    "PD",
    "LQG",
    "FullStateSMC",
    "PlannedPD",
    "time_optimal_bound",
    "LAWS",
    "PLANNED_FO_SMC",
    "PLANNED_LAWS",
    "TUNED_PARAMS",
    "DEFAULT_BASELINES",
]

#: The laws ``flexlink compare`` and the baseline node know.
LAWS = (
    "fo_smc",
    "pd",
    "pd_zv",
    "pd_zvd",
    "lqg",
    "smc_full_state",
    "fo_smc_planned",
    "fo_smc_replanned",
    "plan_ol",
    "plan_pd",
)
#: The laws that run a plan (reference.plan_file): regulation moves only.
PLANNED_LAWS = ("fo_smc_planned", "fo_smc_replanned", "plan_ol", "plan_pd")
#: The planned laws that are FO-SMC of the planned design (``--planned-controller``):
#: ``fo_smc_replanned`` re-plans the move's rest for the arm it fits
#: (:class:`~flexlink_control.core.assembly.adaptive.AdaptiveMove`; fo_smc's
#: ``reference.replan``).
PLANNED_FO_SMC = ("fo_smc_planned", "fo_smc_replanned")

#: What each baseline tunes (log-parameters searched), with its start.
TUNED_PARAMS: dict[str, dict[str, float]] = {
    "pd": {"kp": 2.0, "kd": 0.4, "kt": 0.5},
    "pd_zv": {"kp": 2.0, "kd": 0.4, "kt": 0.5, "shaper_scale": 1.0},
    "pd_zvd": {"kp": 2.0, "kd": 0.4, "kt": 0.5, "shaper_scale": 1.0},
    "lqg": {"q_tip": 1e3, "q_rate": 0.1, "q_modes": 1e-3, "w": 1e-6, "v": 1e-6},
    "plan_pd": {"kp": 2.0, "kd": 0.4, "kt": 0.5},
}
#: Untuned defaults (the starts above; the shaper at the design model's first closed-loop mode).
DEFAULT_BASELINES: dict[str, dict] = {k: dict(v) for k, v in TUNED_PARAMS.items()}
DEFAULT_BASELINES["lqg"].update({"r": 1.0, "integral": False, "q_int": 0.0})


def time_optimal_bound(J: float, u_max: float, move: float) -> float:
    """2 sqrt(move J / u_max): the rigid body's bang-bang time for a rest-to-rest move [s].

    Parameters
    ----------
    J : float
        The rigid inertia [kg m^2].
    u_max : float
        The torque limit [N m].
    move : float
        The move [rad].
    """
    return 2.0 * math.sqrt(abs(move) * J / u_max)


@dataclass(frozen=True)
class Shaper:
    """Impulses (amplitudes summing to 1, at delays in samples) convolved with the reference."""

    amplitudes: tuple[float, ...]
    delays: tuple[int, ...]

    def __post_init__(self) -> None:
        """Check the shaper's impulses (ConfigError)."""
        if abs(sum(self.amplitudes) - 1.0) > 1e-12 or min(self.delays) < 0:
            raise ConfigError(f"a shaper's amplitudes must sum to 1 with delays >= 0: {self}")

    @property
    def length(self) -> int:
        """The shaper's duration in periods."""
        return max(self.delays)


def _shaper(omega: float, zeta: float, dt: float, order: int) -> Shaper:
    if not (omega > 0.0 and 0.0 <= zeta < 1.0):
        raise ConfigError(f"a shaper needs omega > 0 and 0 <= zeta < 1; got {omega}, {zeta}")
    wd = omega * math.sqrt(1.0 - zeta * zeta)
    K = math.exp(-zeta * math.pi / math.sqrt(1.0 - zeta * zeta))
    half = math.pi / wd / dt  # samples
    if order == 1:
        a = (1.0 / (1.0 + K), K / (1.0 + K))
    else:
        s = (1.0 + K) ** 2
        a = (1.0 / s, 2.0 * K / s, K * K / s)
    d = tuple(int(round(i * half)) for i in range(len(a)))
    return Shaper(amplitudes=a, delays=d)


def zv(omega: float, zeta: float, dt: float) -> Shaper:
    """The zero-vibration shaper of a mode (omega [rad/s], zeta), delays rounded to samples.

    Parameters
    ----------
    omega : float
        The mode's frequency [rad/s].
    zeta : float
        Its damping ratio.
    dt : float
        The period [s].
    """
    return _shaper(omega, zeta, dt, 1)


def zvd(omega: float, zeta: float, dt: float) -> Shaper:
    """The zero-vibration-and-derivative shaper (robust to about +-15 % frequency error).

    Parameters
    ----------
    omega : float
        The mode's frequency [rad/s].
    zeta : float
        Its damping ratio.
    dt : float
        The period [s].
    """
    return _shaper(omega, zeta, dt, 2)


class _Shaped:
    """A reference passed through a shaper; before the first sample it was ``initial``."""

    def __init__(self, shaper: Shaper | None) -> None:
        self.shaper = shaper
        n = 1 + (shaper.length if shaper else 0)
        self._buf = np.zeros((n, 3))
        self._k = 0

    def reset(self, initial: float) -> None:
        self._buf[:] = 0.0
        self._buf[:, 0] = initial
        self._k = 0

    def __call__(self, r: tuple[float, float, float]) -> tuple[float, float, float]:
        if self.shaper is None:
            return r
        n = self._buf.shape[0]
        self._buf[self._k % n] = r
        out = np.zeros(3)
        for a, d in zip(self.shaper.amplitudes, self.shaper.delays, strict=True):
            out += a * self._buf[(self._k - d) % n]
        self._k += 1
        return float(out[0]), float(out[1]), float(out[2])


def _clip(u: float, um: float) -> float:
    return um if u > um else (-um if u < -um else u)


class PD:
    """u = kp (theta_d - theta_c) + kd (theta_d' - w_c) + kt (theta_d - theta_t), clipped.

    ``w_c`` is the hub rate from a first-order filtered difference (cut-off ``cutoff_hz``); with a
    ``shaper`` the reference is shaped first (the initial hub angle before the start).

    Parameters
    ----------
    kp : float
        Gain on the hub error [N m/rad].
    kd : float
        Gain on the hub rate error [N m s/rad].
    dt : float
        The period [s].
    u_max : float
        The torque limit [N m].
    kt : float
        Gain on the tip error [N m/rad].
    shaper : Shaper, optional
        An input shaper on the reference.
    cutoff_hz : float
        The hub rate filter's cut-off [Hz].
    """

    def __init__(
        self,
        kp: float,
        kd: float,
        dt: float,
        *,
        u_max: float = 0.5,
        kt: float = 0.0,
        shaper: Shaper | None = None,
        cutoff_hz: float = 100.0,
    ) -> None:
        for name, v in (("kp", kp), ("kd", kd), ("dt", dt), ("u_max", u_max)):
            if not (math.isfinite(v) and v > 0.0):
                raise ConfigError(f"pd.{name} must be positive; got {v!r}")
        if not math.isfinite(kt):
            raise ConfigError(f"pd.kt must be finite; got {kt!r}")
        self.kp, self.kd, self.kt = float(kp), float(kd), float(kt)
        self.dt, self.u_max = float(dt), float(u_max)
        self._a = math.exp(-2.0 * math.pi * cutoff_hz * dt)
        self._shape = _Shaped(shaper)
        self.initialised = False
        self._prev = 0.0
        self._w = 0.0

    def reset(self, y=None) -> None:
        """Forget the past; from the measurement ``y`` (theta_c, theta_t) when given.

        Parameters
        ----------
        y : (float, float), optional
            The first measurement (theta_c, theta_t) [rad].
        """
        self._w = 0.0
        self.initialised = y is not None
        if y is not None:
            self._prev = float(y[0])
            self._shape.reset(float(y[0]))

    def step(self, theta_c, theta_t, theta_d, dtheta_d=0.0, ddtheta_d=0.0, *higher) -> StepResult:
        """One period: the command for the measured angles and the reference.

        Parameters
        ----------
        theta_c, theta_t : float
            The measured hub and tip angles [rad].
        theta_d, dtheta_d, ddtheta_d : float
            The reference and its first two derivatives.
        higher : float
            Further derivatives of the reference (not used).
        """
        if not self.initialised:
            self.reset((theta_c, theta_t))
        a = self._a
        self._w = a * self._w + (1.0 - a) * (theta_c - self._prev) / self.dt
        self._prev = theta_c
        rd, rv, _ = self._shape((theta_d, dtheta_d, ddtheta_d))
        u = self.kp * (rd - theta_c) + self.kd * (rv - self._w) + self.kt * (rd - theta_t)
        ua = _clip(u, self.u_max)
        return StepResult(u=u, u_applied=ua, sigma=rd - theta_t, g0=rd, g1=self._w)


class LQG:
    """Discrete LQR on the design model with a steady-state Kalman filter (filtered form).

    Parameters
    ----------
    Ad, Bd, C : ndarray
        The design model, discretised (ZOH) at ``dt``; state [theta, p.., theta', p'..].
    K : ndarray, shape (1, n) or (1, n + 1)
        State feedback (with the integral state last when ``integral``).
    M : ndarray, shape (n, 2)
        Kalman measurement-update gain ``P C' (C P C' + R)^-1``.
    J : float
        Rigid inertia for the feed-forward ``J theta_d''``.
    dt : float
        The period [s].
    u_max : float
        The torque limit [N m].
    integral : bool
        With an integral state on the tip error.
    """

    def __init__(self, Ad, Bd, C, K, M, dt, *, J=0.0, u_max=0.5, integral=False) -> None:
        self.Ad, self.Bd, self.C = np.asarray(Ad), np.asarray(Bd)[:, 0], np.asarray(C)
        self.K, self.M = np.asarray(K, dtype=float).ravel(), np.asarray(M)
        self.dt, self.u_max, self.J = float(dt), float(u_max), float(J)
        self.integral = bool(integral)
        n = self.Ad.shape[0]
        self.n = n
        self.nq = n // 2
        self.x = np.zeros(n)
        self.z = 0.0
        self.initialised = False

    def reset(self, y=None) -> None:
        """Forget the past; the state at rest at the measurement ``y`` when given.

        Parameters
        ----------
        y : (float, float), optional
            The first measurement (theta_c, theta_t) [rad].
        """
        self.x[:] = 0.0
        self.z = 0.0
        self.initialised = y is not None
        if y is not None:  # at rest, no deflection: theta = theta_c
            self.x[0] = float(y[0])

    def step(self, theta_c, theta_t, theta_d, dtheta_d=0.0, ddtheta_d=0.0, *higher) -> StepResult:
        """One period: the command for the measured angles and the reference.

        Parameters
        ----------
        theta_c, theta_t : float
            The measured hub and tip angles [rad].
        theta_d, dtheta_d, ddtheta_d : float
            The reference and its first two derivatives.
        higher : float
            Further derivatives of the reference (not used).
        """
        if not self.initialised:
            self.reset((theta_c, theta_t))
        y = np.array([theta_c, theta_t])
        xf = self.x + self.M @ (y - self.C @ self.x)  # x_k|k
        e = xf.copy()
        e[0] -= theta_d
        e[self.nq] -= dtheta_d
        K = self.K
        u = -float(K[: self.n] @ e) + self.J * ddtheta_d
        if self.integral:
            u -= float(K[self.n]) * self.z
        ua = _clip(u, self.u_max)
        if self.integral and ua == u:  # no wind-up while saturated
            self.z += self.dt * (theta_t - theta_d)
        self.x = self.Ad @ xf + self.Bd * ua
        return StepResult(u=u, u_applied=ua, sigma=theta_d - float(self.C[1] @ xf), g0=0.0, g1=0.0)

    @classmethod
    def design(
        cls,
        model,
        dt: float,
        *,
        q_tip: float,
        q_rate: float,
        q_modes: float,
        r: float = 1.0,
        w: float,
        v: float,
        J: float,
        u_max: float = 0.5,
        integral: bool = False,
        q_int: float = 0.0,
    ) -> "LQG":
        """LQR weights: q_tip on the tip angle, q_rate on the tip rate, q_modes on every modal
        coordinate and rate, r on the torque; Kalman: process noise w on every state,
        measurement noise v [rad^2] on both angles (python-control ``dlqr`` and ``dlqe``).

        Parameters
        ----------
        model : StateSpace
            The design model.
        dt : float
            The period [s].
        q_tip, q_rate, q_modes : float
            LQR weights on the tip angle, the tip rate and every modal coordinate and rate.
        r : float
            LQR weight on the torque.
        w : float
            Kalman process noise on every state.
        v : float
            Kalman measurement noise [rad^2] on both angles.
        J : float
            The rigid inertia for the feed-forward [kg m^2].
        u_max : float
            The torque limit [N m].
        integral : bool
            With an integral state on the tip error.
        q_int : float
            LQR weight on the integral state.
        """
        import control

        Ad, Bd = model.discretize(dt)
        C = model.C
        n = Ad.shape[0]
        nq = n // 2
        ct = C[1]  # tip angle row
        cv = np.zeros(n)
        cv[nq:] = ct[:nq]  # tip rate
        Q = q_tip * np.outer(ct, ct) + q_rate * np.outer(cv, cv)
        Q += q_modes * np.diag([0.0] + [1.0] * (nq - 1) + [0.0] + [1.0] * (nq - 1))
        Q += 1e-9 * np.eye(n)
        A, B = Ad, Bd
        if integral:
            A = np.block([[Ad, np.zeros((n, 1))], [dt * ct[None, :], np.ones((1, 1))]])
            B = np.vstack([Bd, [[0.0]]])
            Q = np.block([[Q, np.zeros((n, 1))], [np.zeros((1, n)), q_int * np.ones((1, 1))]])
        K, _, _ = control.dlqr(A, B, Q, np.array([[r]]))
        # process noise w on every state (on the torque channel alone, the filter leaves the
        # Table-1 arm's first mode estimated at -0.7 +- 1.7j 1/s: a 6 s tail whatever the LQR)
        _, P, _ = control.dlqe(Ad, np.eye(n), C, w * np.eye(n), v * np.eye(2))
        M = P @ C.T @ np.linalg.inv(C @ P @ C.T + v * np.eye(2))
        return cls(Ad, Bd, C, K, M, dt, J=J, u_max=u_max, integral=integral)


class FullStateSMC:
    """The paper's law with g_hat = F x on the true state (the first modes of the simulated
    plant's state, as the design model orders them): the bound an observer can at best reach.

    Not implementable on an arm: it reads ``plant.x``.

    Parameters
    ----------
    fosmc : FOSMC
        The paper's law (its scalar part is used).
    F : ndarray
        The functional matrix of the design model.
    design_modes : int
        Modes of the design model.
    plant : Plant
        The simulated plant whose state is read.
    """

    def __init__(self, fosmc: FOSMC, F: np.ndarray, design_modes: int, plant) -> None:
        self.law = fosmc
        self.F = np.asarray(F)
        self.plant = plant
        n = plant.modal.nmodes
        k = design_modes
        self._idx = np.r_[0 : k + 1, n + 1 : n + 2 + k]
        self.u_max = fosmc.u_max
        self.dt = fosmc.dt
        self.initialised = False

    def reset(self, y=None) -> None:
        """Restart the law, from the measurement ``y`` when given.

        Parameters
        ----------
        y : (float, float), optional
            The first measurement (theta_c, theta_t) [rad].
        """
        self.law.reset(y)
        self.initialised = y is not None

    def step(self, theta_c, theta_t, theta_d, dtheta_d=0.0, ddtheta_d=0.0, *higher) -> StepResult:
        """One period: the command for the measured angles and the reference.

        Parameters
        ----------
        theta_c, theta_t : float
            The measured hub and tip angles [rad].
        theta_d, dtheta_d, ddtheta_d : float
            The reference and its first two derivatives.
        higher : float
            Further derivatives of the reference (not used).
        """
        self.initialised = True
        g0, g1 = (self.F @ self.plant.x[self._idx]).tolist()
        u, ua, sigma = self.law.law(g0, g1, theta_d, dtheta_d, ddtheta_d, *higher)
        return StepResult(u=u, u_applied=ua, sigma=sigma, g0=g0, g1=g1)


class PlannedPD:
    """A planned move's torque plus PD on the deviation from the plan.

    u = u_plan(k) + kp (hub_plan - theta_c) + kd (hub_plan' - w_c) + kt (tip_plan - theta_t)

    (k counts the samples from the first measurement; after the move the plan rests on its
    target with zero torque). All gains zero is the plan open loop. ``hub``, ``hub_rate`` and
    ``tip`` are the plan's angles at every sample (one more than ``u``), ``w_c`` the hub rate as
    :class:`PD` filters it. The reference passed to :meth:`step` is not used.

    Parameters
    ----------
    u : ndarray
        The plan's torque per period [N m].
    hub, hub_rate, tip : ndarray
        The plan's hub angle, hub rate and tip angle at every sample.
    kp, kd, kt : float
        Gains on the hub, hub rate and tip deviations from the plan.
    dt : float
        The period [s].
    u_max : float
        The torque limit [N m].
    cutoff_hz : float
        The hub rate filter's cut-off [Hz].
    """

    def __init__(self, u, hub, hub_rate, tip, kp, kd, kt, dt, *, u_max=0.5, cutoff_hz=100.0):
        for name, v in (("kp", kp), ("kd", kd), ("kt", kt)):
            if not (math.isfinite(v) and v >= 0.0):
                raise ConfigError(f"plan_pd.{name} must be >= 0; got {v!r}")
        self.u_ff = np.append(np.asarray(u, float), 0.0)
        self.hub, self.hub_rate, self.tip = (np.asarray(a, float) for a in (hub, hub_rate, tip))
        if not self.hub.size == self.hub_rate.size == self.tip.size == self.u_ff.size:
            raise ConfigError("a plan's torque and angles do not fit")
        self.kp, self.kd, self.kt = float(kp), float(kd), float(kt)
        self.dt, self.u_max = float(dt), float(u_max)
        self._a = math.exp(-2.0 * math.pi * cutoff_hz * dt)
        self._last = self.u_ff.size - 1
        self.initialised = False
        self._k = 0
        self._prev = 0.0
        self._w = 0.0

    def reset(self, y=None) -> None:
        """Restart the plan from its start; from the measurement ``y`` when given.

        Parameters
        ----------
        y : (float, float), optional
            The first measurement (theta_c, theta_t) [rad].
        """
        self._k = 0
        self._w = 0.0
        self.initialised = y is not None
        if y is not None:
            self._prev = float(y[0])

    def step(self, theta_c, theta_t, theta_d=0.0, dtheta_d=0.0, ddtheta_d=0.0, *higher):
        """One period: the command for the measured angles and the reference.

        Parameters
        ----------
        theta_c, theta_t : float
            The measured hub and tip angles [rad].
        theta_d, dtheta_d, ddtheta_d : float
            The reference and its first two derivatives.
        higher : float
            Further derivatives of the reference (not used).
        """
        if not self.initialised:
            self.reset((theta_c, theta_t))
        a = self._a
        self._w = a * self._w + (1.0 - a) * (theta_c - self._prev) / self.dt
        self._prev = theta_c
        k = self._k if self._k < self._last else self._last
        self._k += 1
        hub_d, tip_d = float(self.hub[k]), float(self.tip[k])
        u = (
            float(self.u_ff[k])
            + self.kp * (hub_d - theta_c)
            + self.kd * (float(self.hub_rate[k]) - self._w)
            + self.kt * (tip_d - theta_t)
        )
        ua = _clip(u, self.u_max)
        return StepResult(u=u, u_applied=ua, sigma=tip_d - theta_t, g0=tip_d, g1=self._w)

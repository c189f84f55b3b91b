"""Identify the table model of an arm from a recording of its torque and both angles.

The model (the package's ``model.source: table``,
:func:`~flexlink_control.core.model.state_space`):

    theta_c / u = 1 / (J s^2) + sum_i phi_i'(0)^2          / (s^2 + 2 zeta_i omega_i s + omega_i^2)
    theta_t / u = 1 / (J s^2) + sum_i phi_i'(0) phi_i(l)/l / (s^2 + 2 zeta_i omega_i s + omega_i^2)

with ``phi_i'(0) > 0``, the rigid mode and ``n`` flexible ones, the torque held over each sample.

Two steps, each a library's work:

1. **Subspace identification** (``nfoursid``: N4SID / PO-MOESP, Van Overschee and De Moor 1994)
   of the decimated data gives the modes' frequencies and damping as a starting point. Decimation
   (``scipy.signal.decimate``, the same anti-alias filter on torque and angles, so the relation
   between them is kept) puts the excited band near the decimated Nyquist frequency.
2. **Output-error fit with variable projection** (Golub and Pereyra 1973) at the full rate: for
   given (omega_i, zeta_i) every other parameter enters linearly — 1/J, the residues
   phi'(0)^2 and phi'(0) phi(l)/l, a residual flexibility (the static compliance of modes above
   the fitted ones, a term D u_{k-1} per output), and the free response of an unknown initial
   state — so a linear least-squares problem eliminates them and
   ``scipy.optimize.least_squares`` searches (log omega_i, log zeta_i) only. The regressors are
   the exact zero-order-hold responses (``scipy.signal.cont2discrete``, ``lfilter``). An
   output-error fit with a measured torque is consistent on closed-loop data when the noise is
   white and the torque of sample k depends on measurements up to k (the collocated PD of the
   excitation does not need to be known).

Modes above the requested ones but inside the excited band are fitted too (``extra_modes``) and
then dropped, so that they do not bias the requested ones. Standard errors come from the
Jacobian of the full problem at the optimum (``sigma^2 (J^T J)^-1``, delta method for J, phi'(0)
and phi(l)); they hold for white measurement noise and a correct model order.

Nothing here imports ROS.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from scipy import linalg, optimize, signal

from flexlink_control.core.actuator import TORQUE, Actuator
from flexlink_control.core.errors import FlexlinkError
from flexlink_control.core.model import ModalData, modal_from_table

__all__ = [
    "IdentificationError",
    "Recording",
    "Gaps",
    "find_gaps",
    "describe_gaps",
    "record_excitation",
    "Identification",
    "identify",
    "excited_band",
]

#: A record must span this many periods of the lowest mode it is asked to identify.
MIN_PERIODS = 5.0
#: A fitted mode whose hub residue has a standard error above this fraction of itself is noise.
MAX_RESIDUE_SE = 0.5
#: Torque counts as "mostly saturated" when more than this fraction sits at its extreme.
MAX_SATURATED_FRACTION = 0.2
#: The excited band: where the torque's spectrum is within this factor of its peak ...
BAND_FLOOR = 1e-3
#: ... and its coherence with the tip angle at least this.
MIN_COHERENCE = 0.5


#: The hub rate that hub friction is a function of: a derivative over this long [s] ...
FRICTION_WINDOW_S = 0.011
#: ... and the friction's sign smoothed over this share of the rate's rms (tanh(w / w_s)).
FRICTION_SMOOTH = 0.02


#: A step between two stamps beyond this many median periods is a gap (lost samples): well
#: beyond a software stamp's jitter, below the two periods of one lost sample.
GAP_STEPS = 1.5
#: ... and the stamps on either side of it stay shifted (medians over this many samples).
GAP_WINDOW = 8


class IdentificationError(FlexlinkError):
    """A recording that cannot give the model (too short, not excited, saturated, malformed)."""


@dataclass(frozen=True)
class Gaps:
    """The gaps of a recording's stamps: steps beyond :data:`GAP_STEPS` median periods."""

    #: index k of each gap (between sample k and k + 1)
    at: np.ndarray
    #: samples missing in each gap (the step over the median period, less one)
    missing: np.ndarray
    #: the median period [s]
    period: float
    #: the longest stretch without a gap: (first, last) sample index
    longest: tuple[int, int]

    @property
    def count(self) -> int:
        """How many gaps."""
        return int(self.at.size)


def white_noise_std(r: np.ndarray) -> float:
    """The std of the white part of a residual: its second difference's std / sqrt(6) (white
    noise of std s gives 6 s^2; a smooth misfit of amplitude a at f Hz only (2 pi f dt)^2 a).

    Parameters
    ----------
    r : numpy.ndarray
        The residual, one sample per period.
    """
    r = np.asarray(r, dtype=float)
    if r.size < 3:
        return float(np.std(r))
    d2 = r[2:] - 2.0 * r[1:-1] + r[:-2]
    return float(np.std(d2) / math.sqrt(6.0))


def quantum(y: np.ndarray) -> float:
    """The step of a quantised signal (an encoder's resolution) [its unit], 0 when it is not
    quantised: the smallest nonzero change between samples, when every change is a whole
    multiple of it (within 1 %) and it is not tiny against the signal's range.

    Parameters
    ----------
    y : numpy.ndarray
        The signal.
    """
    d = np.abs(np.diff(np.asarray(y, dtype=float)))
    nz = d[d > 0.0]
    if nz.size < 10:
        return 0.0
    q = float(np.min(nz))
    span = float(np.ptp(y))
    if not (q > 1e-9 * max(span, 1e-300) and span / q < 1e7):
        return 0.0
    k = nz / q
    if np.max(np.abs(k - np.rint(k))) > 0.01:
        return 0.0
    return q


def find_gaps(t: np.ndarray) -> Gaps:
    """The gaps of increasing stamps ``t`` [s] (:class:`Gaps`).

    Parameters
    ----------
    t : numpy.ndarray
        The stamps [s], increasing.
    """
    t = np.asarray(t, dtype=float)
    d = np.diff(t)
    med = float(np.median(d)) if d.size else 0.0
    cand = np.flatnonzero(d > GAP_STEPS * med) if med > 0 else np.zeros(0, dtype=int)
    # a long step is a gap when the stamps stay shifted after it: software stamps that jitter
    # (one late sample) make a long step and a short one, lost samples a lasting shift by a
    # period each (the medians of the offsets from k T over GAP_WINDOW samples either side)
    off = t - med * np.arange(t.size)
    at, missing = [], []
    for k in cand:
        before = np.median(off[max(0, k + 1 - GAP_WINDOW) : k + 1])
        after = np.median(off[k + 1 : k + 1 + GAP_WINDOW])
        n = int(np.rint((after - before) / med))
        if n >= 1:
            at.append(int(k))
            missing.append(n)
    at, missing = np.asarray(at, dtype=int), np.asarray(missing, dtype=int)
    edges = np.concatenate([[-1], at, [t.size - 1]])
    runs = np.diff(edges)
    i = int(np.argmax(runs))
    return Gaps(at, missing, med, (int(edges[i] + 1), int(edges[i + 1])))


def describe_gaps(t: np.ndarray, gaps: Gaps) -> str:
    """One line on a recording's gaps: how many, the samples missing, the largest and where,
    the longest stretch without one.

    Parameters
    ----------
    t : numpy.ndarray
        The stamps [s] from the first sample.
    gaps : Gaps
        Its gaps (:func:`find_gaps`).
    """
    k = int(np.argmax(gaps.missing))
    a, b = gaps.longest
    first = ", ".join(f"{t[i]:.3f} s" for i in gaps.at[:3]) + (", ..." if gaps.count > 3 else "")
    return (
        f"{gaps.count} gap(s) in the stamps, {int(gaps.missing.sum())} samples missing "
        f"({100 * gaps.missing.sum() / (t.size + gaps.missing.sum()):.2g} %; the largest "
        f"{(gaps.missing[k] + 1) * gaps.period * 1e3:.4g} ms at t = {t[gaps.at[k]]:.3f} s; at "
        f"{first}); the longest stretch without one: t = {t[a]:.3f}..{t[b]:.3f} s "
        f"({b - a + 1} samples)"
    )


@dataclass(frozen=True)
class Recording:
    """Uniformly sampled torque and angles (SI units).

    ``u[k]`` is the torque applied over ``[t[k], t[k+1])``; ``theta_c[k]``, ``theta_t[k]`` are
    measured at ``t[k]`` (so ``theta[k+1]`` is the first to feel ``u[k]``).
    """

    t: np.ndarray
    u: np.ndarray
    theta_c: np.ndarray
    theta_t: np.ndarray
    source: str = ""
    #: the samples are uniform and only the stamps jitter (a driver that samples on its own
    #: clock and stamps in software): the stamps' least-squares line replaces them
    uniform: bool = False
    #: standard error of the period (s) that replaced the stamps (uniform), 0 when the stamps
    #: are taken as they are; identify adds it to the model's standard errors
    dt_stderr: float = 0.0
    #: what the recorder said of its losses (", the recorder lost 12 of ..."), for the refusal
    #: of a recording with gaps
    losses: str = ""

    def __post_init__(self) -> None:
        """Check the recording (IdentificationError)."""
        arrays = {}
        for name in ("t", "u", "theta_c", "theta_t"):
            a = np.asarray(getattr(self, name), dtype=float).ravel()
            if not np.all(np.isfinite(a)):
                bad = int(np.flatnonzero(~np.isfinite(a))[0])
                raise IdentificationError(f"{self._where()}{name} is not finite at sample {bad}")
            arrays[name] = a
            object.__setattr__(self, name, a)
        sizes = {k: v.size for k, v in arrays.items()}
        if len(set(sizes.values())) != 1:
            raise IdentificationError(f"{self._where()}columns differ in length: {sizes}")
        t = arrays["t"]
        if t.size < 3:
            raise IdentificationError(f"{self._where()}holds {t.size} samples; at least 3 needed")
        d = np.diff(t)
        if np.any(d <= 0.0):
            k = int(np.flatnonzero(d <= 0.0)[0])
            raise IdentificationError(
                f"{self._where()}stamps do not increase at sample {k + 1} "
                f"(t = {t[k]:.6f} then {t[k + 1]:.6f} s)"
            )
        med = float(np.median(d))
        gaps = find_gaps(t)
        if gaps.count:
            a, b = gaps.longest
            raise IdentificationError(
                f"{self._where()}{describe_gaps(t - t[0], gaps)}: samples were lost"
                f"{self.losses}; a fit across a gap is wrong (uniform or not): record again, "
                f"or identify the stretch without one (--span {t[a] - t[0]:.3f}:"
                f"{t[b] - t[0]:.3f})"
            )
        if self.uniform:
            # the period as the slope of the stamps against the sample index (unbiased for
            # stamps that jitter about the samples; the median step is not, for skewed jitter)
            k = np.arange(t.size, dtype=float)
            kc = k - k.mean()
            T = float(np.dot(kc, t - t.mean()) / np.dot(kc, kc))
            a = float(t.mean() - T * k.mean())
            res = t - (a + T * k)
            se = math.sqrt(float(np.dot(res, res)) / max(t.size - 2, 1) / float(np.dot(kc, kc)))
            object.__setattr__(self, "t", a + T * k)
            object.__setattr__(self, "dt_stderr", se)
            return
        dev = np.abs(d - med) / med
        if np.max(dev) > 0.01:
            k = int(np.argmax(dev))
            raise IdentificationError(
                f"{self._where()}is not uniformly sampled: step {d[k] * 1e3:.4g} ms at sample "
                f"{k + 1} against the median {med * 1e3:.4g} ms "
                f"({np.mean(dev > 0.01) * 100:.3g} % "
                "of the steps off by more than 1 %): resample it, or, if the arm was sampled on a "
                "steady clock and only the stamps jitter, pass --uniform"
            )

    def _where(self) -> str:
        return f"{self.source}: " if self.source else ""

    @property
    def dt(self) -> float:
        """The sample period [s]."""
        return float((self.t[-1] - self.t[0]) / (self.t.size - 1))

    @property
    def duration(self) -> float:
        """The recording's length [s]."""
        return float(self.t[-1] - self.t[0])

    @property
    def samples(self) -> int:
        """Number of samples."""
        return int(self.t.size)


@dataclass
class Identification:
    """The identified table model, its standard errors and the fit quality."""

    J: float
    omega: np.ndarray
    zeta: np.ndarray
    phi_prime_0: np.ndarray
    phi_tip: np.ndarray
    length: float
    stderr: dict
    vaf: dict  # variance accounted for per output [%]
    fit_modes: int  # modes in the fit (the requested ones and those above them)
    rms_residual: dict  # per output [rad]
    decimation: int
    band_hz: tuple[float, float]
    seconds: float
    samples: int
    dt: float
    extra: dict = field(default_factory=dict)
    #: the fit's residuals per output (theta_c, theta_t) [rad], for the figures
    residuals: dict = field(default_factory=dict, repr=False)
    #: a voltage-driven arm's equivalent motor (R_m 1 Ohm, k_t the gain, k_m the damping per
    #: unit gain, no gears): the identified gain and damping, not the motor's parts
    actuator: Actuator = TORQUE

    @property
    def nmodes(self) -> int:
        """Number of identified modes."""
        return int(self.omega.size)

    def sensor_noise(self, tip_signal: str = "angle") -> tuple[float, float]:
        """The sensors' noise std (hub, tip channel), apart from what the model misses: the
        white part of the fit's residuals (:func:`white_noise_std`, their second difference:
        friction, drift and a slow misfit hardly reach it), and for a quantised channel at
        least its step / sqrt(12) (the encoder's quantisation counted as noise). With a
        deflection sensor the tip angle was theta_c + alpha, so alpha's residual is the
        difference of the two. Without residuals, their rms (an upper bound).

        Parameters
        ----------
        tip_signal : str
            What the tip channel measured: angle, or deflection.
        """
        r = self.residuals
        if not r:
            return float(self.rms_residual["theta_c"]), float(self.rms_residual["theta_t"])
        q = self.extra.get("quantum_rad", {})
        hub = max(white_noise_std(r["theta_c"]), q.get("theta_c", 0.0) / math.sqrt(12.0))
        res_t = r["theta_t"] - r["theta_c"] if tip_signal == "deflection" else r["theta_t"]
        tip = max(white_noise_std(res_t), q.get("theta_t", 0.0) / math.sqrt(12.0))
        return float(hub), float(tip)

    def modal(self) -> ModalData:
        """The identified model as the package's modal data (table source)."""
        md = modal_from_table(
            self.omega, self.phi_prime_0, self.phi_tip, J=self.J, length=self.length, zeta=0.0
        )
        return ModalData(
            omega=md.omega,
            phi_prime_0=md.phi_prime_0,
            phi_tip=md.phi_tip,
            J=md.J,
            length=md.length,
            zeta=np.asarray(self.zeta, dtype=float).copy(),
            actuator=self.actuator,
        )

    def params(self) -> dict:
        """The parameters-file fragment (flat ``model.*`` keys)."""
        return {
            "model.source": "table",
            "model.modes": self.nmodes,
            "model.J": float(self.J),
            "model.length": float(self.length),
            "model.omega": [float(v) for v in self.omega],
            "model.zeta": [float(v) for v in self.zeta],
            "model.phi_prime_0": [float(v) for v in self.phi_prime_0],
            "model.phi_tip": [float(v) for v in self.phi_tip],
            **(self.actuator.params() if self.actuator.motor else {}),
        }

    def to_json(self) -> dict:
        """The same keys without the prefix, lists per mode, with uncertainties and fit quality."""
        return {
            "J": float(self.J),
            "omega": [float(v) for v in self.omega],
            "zeta": [float(v) for v in self.zeta],
            "phi_prime_0": [float(v) for v in self.phi_prime_0],
            "phi_tip": [float(v) for v in self.phi_tip],
            "length": float(self.length),
            "stderr": {
                k: (float(v) if np.ndim(v) == 0 else [float(x) for x in v])
                for k, v in self.stderr.items()
            },
            "vaf_percent": {k: float(v) for k, v in self.vaf.items()},
            "rms_residual_rad": {k: float(v) for k, v in self.rms_residual.items()},
            "fit_modes": int(self.fit_modes),
            "decimation": int(self.decimation),
            "excited_band_hz": [float(self.band_hz[0]), float(self.band_hz[1])],
            "samples": int(self.samples),
            "dt": float(self.dt),
            "seconds": float(self.seconds),
            **self.extra,
        }


#: how each estimate scales with the time base: a period taken (1 + e) too long gives omega /
#: (1 + e), J (1 + e)^2 (J theta'' = u), phi'(0) and phi(l) / (1 + e) (residues / (1 + e)^2)
_TIME_BASE_POWER = {"J": 2.0, "omega": 1.0, "phi_prime_0": 1.0, "phi_tip": 1.0}


def _with_time_base(stderr: dict, values: dict, rel: float) -> dict:
    """The fit's standard errors with the period's relative standard error ``rel`` added in
    quadrature (independent of the fit's noise); zeta does not depend on the time base.
    """
    if not rel > 0.0:
        return stderr
    out = dict(stderr)
    for k, pw in _TIME_BASE_POWER.items():
        v = np.abs(np.asarray(values[k], dtype=float)) * pw * rel
        se = np.hypot(np.asarray(stderr[k], dtype=float), v)
        out[k] = float(se) if np.ndim(se) == 0 else se
    return out


def _motor_damping_seed(rec: Recording, f_low: float) -> float:
    """The damping per unit gain kappa from the rigid-body equation J_volt theta'' = u - kappa
    theta' by least squares on the record smoothed below its lowest mode (the same Savitzky-Golay
    filter on all three signals keeps the linear relation), clipped to >= 1e-6.
    """
    n = rec.samples
    win = int(round(0.5 / (f_low * rec.dt))) | 1
    win = max(7, min(win, (n // 4) | 1))
    acc = signal.savgol_filter(rec.theta_c, win, 3, deriv=2, delta=rec.dt)
    vel = signal.savgol_filter(rec.theta_c, win, 3, deriv=1, delta=rec.dt)
    u = signal.savgol_filter(rec.u, win, 3)
    (a, b), *_ = np.linalg.lstsq(np.column_stack([u, -vel]), acc, rcond=None)
    return float(max(b / a, 1e-6)) if a > 0.0 else 1e-3


# ----------------------------------------------------------------------------
# Checks on the data
# ----------------------------------------------------------------------------


def excited_band(u: np.ndarray, dt: float, y: np.ndarray | None = None) -> tuple[float, float]:
    """The band [Hz] in which the torque carries energy and explains the tip angle ``y``.

    The Welch spectrum of the torque above ``BAND_FLOOR`` times its peak, and the coherence
    of torque and tip angle (``scipy.signal.coherence``) above ``MIN_COHERENCE``. The second test
    drops the flat torque noise that the PD on the noisy hub angle adds at high frequency: the arm
    does not respond there above the sensor noise. (Not the hub angle: the PD makes the torque
    a function of the hub sensor's own noise, coherent with it at every frequency.)

    Returns (0, 0) for a constant torque.

    Parameters
    ----------
    u : ndarray
        The torque's samples.
    dt : float
        The period [s].
    y : ndarray, optional
        The tip angle's samples (for the coherence test).
    """
    u = np.asarray(u, dtype=float)
    v = u - np.mean(u)
    if not np.any(np.abs(v) > 1e-12 * max(1.0, float(np.max(np.abs(u))))):
        return 0.0, 0.0
    nper = int(min(u.size, max(256, 2 ** int(math.log2(max(u.size // 8, 1))))))
    f, p = signal.welch(v, fs=1.0 / dt, nperseg=nper)
    on = np.flatnonzero(p[1:] >= BAND_FLOOR * float(np.max(p[1:]))) + 1
    if on.size == 0:
        return 0.0, 0.0
    lo, hi = float(f[on[0]]), float(f[on[-1]])
    if y is not None:  # the top only: few segments make the lowest bins' coherence unreliable
        _, coh = signal.coherence(v, np.asarray(y, dtype=float), fs=1.0 / dt, nperseg=nper)
        top = np.flatnonzero((p >= BAND_FLOOR * float(np.max(p[1:]))) & (coh >= MIN_COHERENCE))
        top = top[top > 0]
        if top.size:
            hi = min(hi, float(f[top[-1]]))
    return lo, hi


def _check(rec: Recording, modes: int, nparams: int) -> tuple[float, float]:
    where = rec._where()
    if rec.samples < nparams:
        raise IdentificationError(
            f"{where}{rec.samples} samples are fewer than the {nparams} parameters of a "
            f"{modes}-mode fit"
        )
    umax = float(np.max(np.abs(rec.u)))
    if umax == 0.0:
        raise IdentificationError(f"{where}the torque is zero throughout: nothing was excited")
    at_limit = float(np.mean(np.abs(rec.u) >= 0.999 * umax))
    if at_limit > MAX_SATURATED_FRACTION:
        raise IdentificationError(
            f"{where}the torque is mostly saturated ({at_limit * 100:.0f} % of samples at "
            f"+-{umax:.4g} N m): lower the excitation amplitude"
        )
    band = excited_band(rec.u, rec.dt, rec.theta_t)
    if band[1] <= 0.0:
        raise IdentificationError(f"{where}the torque is constant: nothing was excited")
    return band


# ----------------------------------------------------------------------------
# The fit
# ----------------------------------------------------------------------------


def _zoh_filter(den: list[float], dt: float) -> tuple[np.ndarray, np.ndarray]:
    b, a, _ = signal.cont2discrete(([1.0], den), dt, method="zoh")
    return np.ravel(b), np.ravel(a)


class _Problem:
    """The separable least-squares problem: columns Phi(omega, zeta), linear parameters c."""

    def __init__(
        self,
        rec: Recording,
        m: int,
        delay: float | None = None,
        motor: bool = False,
        friction: bool = False,
    ) -> None:
        self.dt = rec.dt
        self.u0 = rec.u
        self.delay = delay  # samples; None: estimated (a nonlinear parameter after the modes)
        #: a DC motor: the arm is driven by u - kappa theta_c' (kappa the last nonlinear
        #: parameter), the hub rate of each period its mean, the measured difference
        self.motor = motor
        hub = np.asarray(rec.theta_c, dtype=float)
        w = np.empty_like(hub)
        w[:-1] = np.diff(hub) / rec.dt
        w[-1] = w[-2] if w.size > 1 else 0.0
        self.w_hub = w
        #: hub friction: the arm is driven by u - F_c tanh(w / w_s) - c_v w as well, with w the
        #: hub rate smoothed (a quadratic Savitzky-Golay derivative over FRICTION_WINDOW_S, an
        #: encoder's steps averaged out) and w_s a small share of its rms (FRICTION_SMOOTH)
        self.friction = friction
        self._ik = 2 * m + (1 if delay is None else 0)  # where kappa sits in theta
        self._if = self._ik + (1 if motor else 0)  # where F_c (then c_v) sits
        if friction:
            n = max(5, int(round(FRICTION_WINDOW_S / rec.dt)) | 1)
            # (the records identify takes span many periods: far longer than the window)
            ws = signal.savgol_filter(hub, n, 2, deriv=1, delta=rec.dt, mode="nearest")
            self.w_smooth = ws
            scale = max(FRICTION_SMOOTH * float(np.sqrt(np.mean(ws * ws))), 1e-9)
            self.sgn = np.tanh(ws / scale)
        self.y = np.concatenate([rec.theta_c, rec.theta_t])
        self.N = rec.samples
        self.m = m
        t = rec.t - rec.t[0]
        self.t = t
        self.tn = t / max(t[-1], self.dt)
        self._rigid_filter = _zoh_filter([1.0, 0.0, 0.0], self.dt)
        self._tau = None
        self._set_delay(0.0 if delay is None else delay)
        # column layout
        self.ncols = 1 + 2 * m + 2 + 2 * (3 + 2 * m)

    def _set_delay(self, tau: float) -> None:
        """The torque as it acts ``tau`` samples late (linear interpolation between samples:
        the ZOH torque delayed by a fraction f of a period is (1 - f) u_k + f u_{k-1} to first
        order), and the regressors that depend on it alone.
        """
        tau = max(float(tau), 0.0)
        if tau == self._tau:
            return
        self._tau = tau
        d = int(math.floor(tau))
        f = tau - d
        u = self.u0
        sh = np.zeros_like(u)
        sh[d:] = u[: u.size - d] if d else u
        sh1 = np.zeros_like(u)
        sh1[d + 1 :] = u[: u.size - d - 1]
        self.u = (1.0 - f) * sh + f * sh1
        self._drive(self.u)

    def _drive(self, u: np.ndarray) -> None:
        """The input the modes see (the torque, or a motor's u - kappa theta_c') and the
        regressors that depend on it alone.
        """
        self.ue = u
        self.rigid = signal.lfilter(*self._rigid_filter, u)
        self.u1 = np.concatenate(([0.0], u[:-1]))

    def tau(self, theta: np.ndarray) -> float:
        return float(theta[2 * self.m]) if self.delay is None else float(self.delay)

    def kappa(self, theta: np.ndarray) -> float:
        """A motor's damping per unit gain [command s/rad] (0 for a torque)."""
        return float(theta[self._ik]) if self.motor else 0.0

    def hub_friction(self, theta: np.ndarray) -> tuple[float, float]:
        """The hub's Coulomb [command] and viscous [command s/rad] friction (0, 0 unless fitted;
        viscous 0 with a motor, whose damping kappa already is).
        """
        if not self.friction:
            return 0.0, 0.0
        return float(theta[self._if]), (0.0 if self.motor else float(theta[self._if + 1]))

    def modal_columns(self, w: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        g = np.empty((self.m, self.N))
        free = np.empty((2 * self.m, self.N))
        for i in range(self.m):
            b, a = _zoh_filter([1.0, 2.0 * z[i] * w[i], w[i] ** 2], self.dt)
            g[i] = signal.lfilter(b, a, self.ue)
            s = z[i] * w[i]
            wd = w[i] * math.sqrt(max(1.0 - z[i] ** 2, 1e-12))
            e = np.exp(-s * self.t)
            free[2 * i] = e * np.cos(wd * self.t)
            free[2 * i + 1] = e * np.sin(wd * self.t)
        return g, free

    def matrix(self, theta: np.ndarray) -> np.ndarray:
        m, N = self.m, self.N
        self._set_delay(self.tau(theta))
        if self.motor or self.friction:
            fc, cv = self.hub_friction(theta)
            drive = self.u - self.kappa(theta) * self.w_hub
            if self.friction:
                drive = drive - fc * self.sgn - cv * self.w_smooth
            self._drive(drive)
        w = np.exp(theta[:m])
        z = np.exp(theta[m : 2 * m])
        g, free = self.modal_columns(w, z)
        nuis = np.vstack([np.ones(N), self.tn, self.tn**2, free])  # 3 + 2m rows
        P = np.zeros((2 * N, self.ncols))
        P[:N, 0] = self.rigid
        P[N:, 0] = self.rigid
        P[:N, 1 : 1 + m] = g.T
        P[N:, 1 + m : 1 + 2 * m] = g.T
        j = 1 + 2 * m
        P[:N, j] = self.u1
        P[N:, j + 1] = self.u1
        j += 2
        k = nuis.shape[0]
        P[:N, j : j + k] = nuis.T
        P[N:, j + k : j + 2 * k] = nuis.T
        return P

    def solve(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        P = self.matrix(theta)
        s = np.linalg.norm(P, axis=0)
        s[s == 0.0] = 1.0
        Q = P / s
        # The scaled columns are well conditioned (cond ~ 20 on the arms of the tests), so the
        # normal equations (Cholesky) are as accurate as an SVD here and several times faster;
        # lstsq where the Cholesky factorisation fails.
        try:
            c = linalg.cho_solve(linalg.cho_factor(Q.T @ Q), Q.T @ self.y, check_finite=False)
        except linalg.LinAlgError:
            c, *_ = np.linalg.lstsq(Q, self.y, rcond=None)
        c = c / s
        return c, self.y - P @ c, P

    def residual(self, theta: np.ndarray) -> np.ndarray:
        return self.solve(theta)[1]


def _subspace_modes(rec: Recording, order: int, band: tuple[float, float]):
    """Frequencies [rad/s] and damping ratios of the oscillatory poles of an N4SID model of the
    decimated data, lowest first (nfoursid).
    """
    import pandas as pd
    from nfoursid.nfoursid import NFourSID

    fs = 1.0 / rec.dt
    rows = max(20, order + 4)
    # decimate to about 2.5 x the band's top, keeping 10 x rows samples for the Hankel matrices
    q = max(1, min(int(fs // (2.5 * band[1])), rec.samples // (10 * rows)))
    u, yc, yt = rec.u, rec.theta_c, rec.theta_t
    if q > 1:
        kw = dict(ftype="fir", zero_phase=True)
        u = signal.decimate(u, q, **kw)
        yc = signal.decimate(yc, q, **kw)
        yt = signal.decimate(yt, q, **kw)
    if u.size < 4 * rows:
        raise IdentificationError(
            f"{rec._where()}too short: {rec.duration:.3g} s holds {u.size} samples after "
            f"decimation by {q}, fewer than the {4 * rows} the subspace step needs"
        )
    df = pd.DataFrame({"u": u, "yc": yc, "yt": yt})
    nf = NFourSID(df, output_columns=["yc", "yt"], input_columns=["u"], num_block_rows=rows)
    nf.subspace_identification()
    ss, _ = nf.system_identification(rank=order)
    ev = np.linalg.eigvals(ss.a).astype(complex)
    ev = ev[np.abs(ev) > 0.0]
    s = np.log(ev) / (rec.dt * q)
    s = s[np.imag(s) > 1e-9]
    w = np.abs(s)
    z = -np.real(s) / w
    nyq = math.pi / (rec.dt * q)
    # Poles with fewer than 2 periods in the record are the rigid mode's pair (near z = 1, which
    # noise turns into a slow complex pair), not modes.
    w_min = 2.0 * math.pi * 2.0 / rec.duration
    keep = (
        (z > 0.0) & (z < 0.5) & (w > w_min) & (w < 0.8 * nyq) & (w < 2.0 * math.pi * band[1] * 1.5)
    )
    o = np.argsort(w[keep])
    return w[keep][o], z[keep][o], q


def _subspace_start(rec: Recording, modes: int, m_try: int, band, say):
    """The modes N4SID finds in the excited band (the output-error fit's start), checked:
    as many as asked for, a record long enough for the lowest and excited below it; with the
    lowest frequency [Hz] and the decimation.
    """
    where = rec._where()
    w0, z0, q = _subspace_modes(rec, 2 + 2 * m_try, band)
    say(
        f"subspace (N4SID, decimated by {q}): modes at "
        + (", ".join(f"{v / (2 * math.pi):.4g}" for v in w0) or "none")
        + " Hz"
    )
    if w0.size < modes:
        raise IdentificationError(
            f"{where}found {w0.size} of {modes} modes in the excited band "
            f"{band[0]:.3g}..{band[1]:.4g} Hz: excite higher frequencies, record longer or ask "
            "for fewer modes"
        )
    f_low = w0[0] / (2.0 * math.pi)
    if rec.duration < MIN_PERIODS / f_low:
        raise IdentificationError(
            f"{where}too short for the lowest mode: {rec.duration:.3g} s holds "
            f"{rec.duration * f_low:.1f} periods of {f_low:.3g} Hz; record at least "
            f"{MIN_PERIODS / f_low:.3g} s"
        )
    if band[0] > f_low:
        raise IdentificationError(
            f"{where}no excitation below {band[0]:.3g} Hz, above the lowest mode at "
            f"{f_low:.3g} Hz: extend the excitation band down"
        )
    return w0, z0, f_low, q


def _output_error_fit(rec, w0, z0, f_low, delay, max_delay, motor, inertia, say, friction=False):
    """The output-error fit by variable projection from the subspace modes, refitted without
    the modes whose hub residue comes out <= 0 or undetermined (not modes of this arm: a
    collocated residue phi'(0)^2 is positive). Returns (problem, its solution, linear
    coefficients, residuals, the projection, the covariances, the modes kept, their count, the
    hub residues).
    """
    k0 = 0.0
    dropped: list = []  # (f [Hz], hub residue, its standard error) of the modes dropped
    if motor:
        if inertia is not None and not (math.isfinite(inertia) and inertia > 0.0):
            raise IdentificationError(f"inertia must be positive; got {inertia!r}")
        k0 = _motor_damping_seed(rec, f_low)
        say(f"motor: damping per unit gain {k0:.4g} s/rad from the rigid-body equation (seed)")
        z0 = np.clip(z0 * 0.3, 1e-4, 0.4)  # the poles N4SID saw carry the back-EMF's damping
    while True:
        m = w0.size
        prob = _Problem(rec, m, delay, motor=motor, friction=friction)
        est = [0.1] if delay is None else []
        kap = [k0] if motor else []
        fr, fr_hi = _friction_start(prob, rec) if friction else ([], [])
        say(
            f"output-error fit of {m} modes (variable projection, "
            f"{2 * m + len(est) + len(kap) + len(fr)} nonlinear parameters"
            + (", hub friction among them)" if friction else ")")
        )
        th0, lo, hi = _fit_start(w0, z0, est, kap, max_delay, k0)
        th0, lo, hi = (
            np.concatenate([th0, fr]),
            np.concatenate([lo, np.zeros(len(fr))]),
            np.concatenate([hi, fr_hi]),
        )
        res = optimize.least_squares(
            prob.residual, np.clip(th0, lo, hi), bounds=(lo, hi), method="trf", xtol=1e-10
        )
        c, r, P = prob.solve(res.x)
        a = c[1 : 1 + m]
        # Covariance of every parameter from the Jacobian of the full problem.
        cov_th, cov_c, cov_thc = _covariance(prob, res.x, c, r, P)
        se_a = np.sqrt(np.maximum(np.diag(cov_c)[1 : 1 + m], 0.0))
        # A mode of the arm shows on the hub with a positive, determined residue phi'(0)^2; a
        # pole that noise or a neighbour made up has none (<= 0, or a standard error over
        # MAX_RESIDUE_SE of itself) and is dropped.
        keep = np.flatnonzero((a > 0.0) & (se_a < MAX_RESIDUE_SE * np.abs(a)))
        if keep.size == m or keep.size == 0:
            break
        gone = np.setdiff1d(np.arange(m), keep)
        wf = np.exp(res.x[:m])
        dropped.extend((float(wf[i] / (2 * math.pi)), float(a[i]), float(se_a[i])) for i in gone)
        say(
            f"dropped {m - keep.size} fitted mode(s) whose hub residue is <= 0 or undetermined "
            "(not the arm's, or not excited enough to tell): "
            + ", ".join(_dropped_text(*d) for d in dropped[-gone.size :])
        )
        w0 = np.exp(res.x[:m])[keep]
        z0 = np.exp(res.x[m : 2 * m])[keep]
    return prob, res, c, r, P, cov_th, cov_c, keep, m, a, dropped


def _too_few_modes(where: str, found: int, modes: int, band, dropped: list):
    """The refusal of a fit with fewer modes than asked for, naming the ones it dropped."""
    unsure = [d for d in dropped if abs(d[1]) <= 2.0 * d[2]]
    named = ": excite higher frequencies, record longer or ask for fewer modes"
    if unsure:  # a mode the data hints at but cannot pin down
        named = (
            "; the fit also had "
            + ", ".join(_dropped_text(*d) for d in unsure)
            + ", dropped: its residue on the hub is not determined by this recording "
            "(excite that band harder: excite.amplitude, excite.f_high, a longer "
            "excite.duration)"
        )
    elif dropped:
        named = (
            "; the fit dropped "
            + ", ".join(_dropped_text(*d) for d in dropped)
            + " (a negative hub residue: no mode of this arm)"
            + named
        )
    return IdentificationError(
        f"{where}found {found} of {modes} modes in the excited band "
        f"{band[0]:.3g}..{band[1]:.4g} Hz{named}"
    )


def _dropped_text(f_hz: float, a: float, se: float) -> str:
    return f"{f_hz:.4g} Hz (hub residue {a:.3g} +- {se:.2g})"


def _friction_start(prob: _Problem, rec: Recording) -> tuple[list, list]:
    """Start and upper bounds of the hub friction: Coulomb within the largest torque, viscous
    within ten times what the largest torque holds at the rate's rms (a motor: Coulomb only).
    """
    umax = max(float(np.max(np.abs(rec.u))), 1e-12)
    if prob.motor:
        return [0.01 * umax], [umax]
    wr = max(float(np.sqrt(np.mean(prob.w_smooth**2))), 1e-9)
    return [0.01 * umax, 0.0], [umax, 10.0 * umax / wr]


def _fit_start(w0, z0, est: list, kap: list, max_delay: float, k0: float):
    """Start and bounds of the nonlinear parameters: log omega (within 1.5x of the start),
    log zeta (1e-4..0.9), the delay (0..max_delay) and the motor's damping, when fitted.
    """
    m = w0.size
    th0 = np.concatenate([np.log(w0), np.log(z0), est, kap])
    lo = np.concatenate(
        [np.log(w0 / 1.5), np.full(m, math.log(1e-4)), [0.0] * len(est), [0.0] * len(kap)]
    )
    hi = np.concatenate(
        [
            np.log(w0 * 1.5),
            np.full(m, math.log(0.9)),
            [max_delay] * len(est),
            [100.0 * k0 + 1.0] * len(kap),
        ]
    )
    return th0, lo, hi


def identify(
    rec: Recording,
    modes: int,
    length: float,
    *,
    extra_modes: int = 2,
    delay: float | None = None,
    max_delay: float = 2.0,
    motor: bool = False,
    inertia: float | None = None,
    friction: bool = True,
    progress=None,
) -> Identification:
    """The table model with ``modes`` flexible modes that explains ``rec``.

    Parameters
    ----------
    rec : Recording
    modes : int
        Flexible modes to report (>= 1).
    length : float
        Link length l [m] (the tip angle is theta + sum phi_i(l) p_i / l).
    extra_modes : int
        Modes above the requested ones fitted as well, when the data shows them (then dropped).
    delay : float or None
        How many samples late the recorded torque acts on the arm (a command computed from
        measurement k that arrives a fraction of a period later, a driver's latency); None
        estimates it in [0, ``max_delay``] with the modes (0 in lockstep; about 0.5 in real time).
    max_delay : float
        The largest delay [samples] estimated.
    motor : bool
        The command is a DC motor's voltage: the arm is driven by b (u - kappa theta_c'), and
        the back-EMF's (and the servo's) damping per unit gain, kappa, is estimated with the
        modes (a nonlinear parameter; the hub rate of each period from the measured hub angle).
        The model is then per volt; see ``inertia``.
    inertia : float or None
        With ``motor``: the arm's known total inertia J [kg m^2] (the servo's from its manual
        and the link's), which splits the per-volt model into the motor's gain b = J / J_volt
        [N m/V] and damping d = b kappa [N m s/rad]. None: the model stays per volt (J_volt as
        model.J, gain 1, damping kappa), the same input-output behaviour.
    friction : bool
        Fit the hub's Coulomb and viscous friction with the modes (two nonlinear parameters;
        the arm driven by u - F_c sgn(theta_c') - c_v theta_c', the hub rate smoothed from the
        measured angle): without it a hub that sticks and slips shows as modal damping (on an
        arm with 0.02 N m of Coulomb friction the first mode's zeta came out 1.9x the truth).
        The result in ``extra["hub_friction"]``, with standard errors.
    progress : callable(str) or None
        Told what each step does.

    Raises
    ------
    IdentificationError
        Too short, not excited, saturated, or fewer modes in the data than requested.
    """
    if isinstance(modes, bool) or not isinstance(modes, (int, np.integer)) or modes < 1:
        raise IdentificationError(f"modes must be an integer >= 1; got {modes!r}")
    if not (isinstance(length, (int, float)) and math.isfinite(length) and length > 0.0):
        raise IdentificationError(f"length must be positive; got {length!r}")
    say = progress or (lambda _msg: None)
    t0 = time.perf_counter()
    where = rec._where()
    m_try = modes + max(0, int(extra_modes))
    band = _check(rec, modes, 2 * modes + 1 + 2 * modes + 2 + 2 * (3 + 2 * modes) + 2 * modes)
    say(
        f"{rec.samples} samples at {1.0 / rec.dt:.6g} Hz ({rec.duration:.3g} s), torque excites "
        f"{band[0]:.3g}..{band[1]:.4g} Hz"
    )
    w0, z0, f_low, q = _subspace_start(rec, modes, m_try, band, say)
    w0 = w0[:m_try]
    z0 = np.clip(z0[:m_try], 1e-4, 0.4)
    prob, res, c, r, P, cov_th, cov_c, keep, m, a, dropped = _output_error_fit(
        rec, w0, z0, f_low, delay, max_delay, motor, inertia, say, friction
    )
    found = int(keep.size)
    if found < modes:
        raise _too_few_modes(where, found, modes, band, dropped)
    w = np.exp(res.x[:m])
    z = np.exp(res.x[m : 2 * m])
    tau = prob.tau(res.x)
    o = np.argsort(w)
    f_top = w[o][modes - 1] / (2.0 * math.pi)
    if f_top > band[1]:
        raise IdentificationError(
            f"{where}mode {modes} ({f_top:.4g} Hz) lies above the excited band "
            f"{band[0]:.3g}..{band[1]:.4g} Hz: excite up to at least {1.5 * f_top:.3g} Hz or ask "
            "for fewer modes"
        )
    N = rec.samples
    g = c[0]
    b = c[1 + m : 1 + 2 * m]
    sel = o[:modes]
    J = 1.0 / g
    d0 = np.sqrt(a[sel])
    tip = length * b[sel] / d0
    # a motor: the fit is per volt (J_volt = J / gain, residues times the gain); with the
    # arm's inertia known the gain splits off, phi scales by 1 / sqrt(gain)
    gain, se_gain, kappa, se_kappa = 1.0, 0.0, prob.kappa(res.x), 0.0
    if motor:
        se_kappa = float(math.sqrt(max(cov_th[-1, -1], 0.0)))
        if inertia is not None:
            gain = float(inertia) / J
            se_gain = gain * math.sqrt(cov_c[0, 0]) / g  # J_volt's relative error
            J = float(inertia)
    se_logw = np.sqrt(np.diag(cov_th)[:m])
    se_logz = np.sqrt(np.diag(cov_th)[m : 2 * m])
    se_J = 0.0 if gain != 1.0 else math.sqrt(cov_c[0, 0]) / g**2
    se_d0 = np.empty(modes)
    se_tip = np.empty(modes)
    for k, i in enumerate(sel):
        ia, ib = 1 + i, 1 + m + i
        va, vb, cab = cov_c[ia, ia], cov_c[ib, ib], cov_c[ia, ib]
        se_d0[k] = math.sqrt(max(va, 0.0)) / (2.0 * d0[k])
        ga = -length * b[i] / (2.0 * a[i] ** 1.5)
        gb = length / math.sqrt(a[i])
        se_tip[k] = math.sqrt(max(ga * ga * va + gb * gb * vb + 2 * ga * gb * cab, 0.0))
    if gain != 1.0:
        root = math.sqrt(gain)
        d0, tip, se_d0, se_tip = d0 / root, tip / root, se_d0 / root, se_tip / root
    yc, yt = rec.theta_c, rec.theta_t
    rc, rt = r[:N], r[N:]
    vaf = {
        "theta_c": 100.0 * (1.0 - np.var(rc) / max(np.var(yc), 1e-300)),
        "theta_t": 100.0 * (1.0 - np.var(rt) / max(np.var(yt), 1e-300)),
    }
    out = Identification(
        J=float(J),
        omega=w[sel],
        zeta=z[sel],
        phi_prime_0=d0,
        phi_tip=tip,
        length=float(length),
        stderr=_with_time_base(
            {
                "J": se_J,
                "omega": w[sel] * se_logw[sel],
                "zeta": z[sel] * se_logz[sel],
                "phi_prime_0": se_d0,
                "phi_tip": se_tip,
            },
            {"J": float(J), "omega": w[sel], "phi_prime_0": d0, "phi_tip": tip},
            rec.dt_stderr / rec.dt,
        ),
        vaf=vaf,
        fit_modes=m,
        rms_residual={"theta_c": float(np.std(rc)), "theta_t": float(np.std(rt))},
        residuals={"theta_c": rc.copy(), "theta_t": rt.copy()},
        decimation=q,
        band_hz=band,
        seconds=time.perf_counter() - t0,
        samples=N,
        dt=rec.dt,
        extra={
            "delay_samples": tau,
            "delay_samples_stderr": (
                float(math.sqrt(max(cov_th[2 * m, 2 * m], 0.0))) if delay is None else 0.0
            ),
            "delay_estimated": delay is None,
            # the period's standard error (uniform records: from the stamps' scatter about
            # their line), in the standard errors above
            "period_stderr_s": float(rec.dt_stderr),
            # the channels' quantisation step (an encoder's), 0: not quantised
            "quantum_rad": {"theta_c": quantum(rec.theta_c), "theta_t": quantum(rec.theta_t)},
        },
    )
    if motor:
        out.actuator = Actuator(
            kind="dc_motor",
            resistance=1.0,
            torque_constant=float(gain),
            back_emf_constant=float(kappa),
        )
        se_d = gain * kappa * math.hypot(se_gain / gain, se_kappa / max(kappa, 1e-300))
        out.extra.update(
            {
                "motor": {
                    "gain_N_m_per_V": gain,
                    "gain_stderr": se_gain,
                    "damping_N_m_s_per_rad": gain * kappa,
                    "damping_stderr": se_d,
                    "damping_per_gain_V_s_per_rad": kappa,
                    "damping_per_gain_stderr": se_kappa,
                    "inertia_given": inertia is not None,
                }
            }
        )
    if friction:
        fc, cv = prob.hub_friction(res.x)
        i = prob._if
        se_fc = float(math.sqrt(max(cov_th[i, i], 0.0)))
        se_cv = 0.0 if motor else float(math.sqrt(max(cov_th[i + 1, i + 1], 0.0)))
        out.extra["hub_friction"] = {
            "coulomb_N_m": gain * fc,
            "coulomb_stderr": gain * se_fc,
            "viscous_N_m_s_per_rad": gain * cv,
            "viscous_stderr": gain * se_cv,
        }
        say(
            f"hub friction: Coulomb {gain * fc:.4g} +- {gain * se_fc:.2g} N m"
            + ("" if motor else f", viscous {gain * cv:.4g} +- {gain * se_cv:.2g} N m s/rad")
        )
    if motor:
        say(
            f"motor: {gain:.5g} N m/V"
            + (" (from the given inertia)" if inertia is not None else " (per volt: no inertia)")
            + f", damping {gain * kappa:.4g} N m s/rad ({kappa:.4g} +- {se_kappa:.2g} V s/rad "
            "per unit gain)"
        )
    say(
        f"done in {out.seconds:.2f} s: command acts {tau:.3f} samples late"
        + (" (estimated)" if delay is None else " (given)")
        + f"; VAF {vaf['theta_c']:.4f} % (hub), "
        f"{vaf['theta_t']:.4f} % (tip)"
    )
    return out


def _covariance(prob: _Problem, th: np.ndarray, c: np.ndarray, r: np.ndarray, P: np.ndarray):
    """sigma^2 (J^T J)^-1 of the full problem (nonlinear and linear parameters)."""
    nth = th.size
    cols = [np.empty(0)] * nth
    for j in range(nth):
        h = 1e-6
        e = np.zeros(nth)
        e[j] = h
        if j == 2 * prob.m and th[j] < h:  # the delay at its bound 0: a forward difference
            dP = (prob.matrix(th + e) - P) / h
        else:
            dP = (prob.matrix(th + e) - prob.matrix(th - e)) / (2.0 * h)
        cols[j] = -(dP @ c)
    Jac = np.hstack([np.column_stack(cols), -P])
    s = np.linalg.norm(Jac, axis=0)
    s[s == 0.0] = 1.0
    Js = Jac / s
    dof = max(r.size - Jac.shape[1], 1)
    sigma2 = float(r @ r) / dof
    cov = np.linalg.pinv(Js.T @ Js) * sigma2 / np.outer(s, s)
    return cov[:nth, :nth], cov[nth:, nth:], cov[:nth, nth:]


def record_excitation(law, plant, *, source: str = "simulated"):
    """Run an excitation law (:class:`~flexlink_control.core.excitation.Excitation`) on ``plant``
    from its current state until the law's sequence ends; returns the
    :class:`Recording` (the torque applied, both measured angles): a simulated recording to
    identify.

    Parameters
    ----------
    law : Excitation
        The excitation law, at the start of its sequence.
    plant : Plant
        The plant, from its present state.
    source : str
        What the recording says it came from.
    """
    n = int(round(law.cfg.total / plant.dt))
    t = np.arange(n) * plant.dt
    u = np.empty(n)
    y = np.empty((n, 2))
    for k in range(n):
        yc, yt = plant.measure()
        y[k] = yc, yt
        u[k] = plant.step(law.step(yc, yt).u_applied)
    return Recording(t, u, y[:, 0], y[:, 1], source=source)

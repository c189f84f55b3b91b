"""The output-error fit by variable projection (Golub and Pereyra 1973): the separable problem,
its start, its solution and its covariance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import linalg, optimize, signal

from flexlink_control.tools.identify.recording import IdentificationError, Recording

#: A fitted mode whose hub residue has a standard error above this fraction of itself is noise.
MAX_RESIDUE_SE = 0.5
#: The hub rate that hub friction is a function of: a derivative over this long [s] ...
FRICTION_WINDOW_S = 0.011
#: ... and the friction's sign smoothed over this share of the rate's rms (tanh(w / w_s)).
FRICTION_SMOOTH = 0.02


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
        # column layout: the model's (rigid, residues, feedthrough), then the nuisance (offsets,
        # trends, free responses) per output
        self.nmodel = 1 + 2 * m + 2
        self.ncols = self.nmodel + 2 * (3 + 2 * m)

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


@dataclass(frozen=True)
class _Fit:
    """What the output-error fit found (after dropping the modes that are not the arm's)."""

    problem: _Problem
    #: the nonlinear parameters at the optimum (log omega, log zeta, delay, damping, friction)
    x: np.ndarray
    #: the linear parameters at the optimum (1/J, the residues, the residual flexibility, ...)
    c: np.ndarray
    #: the residuals (hub then tip)
    residuals: np.ndarray
    #: covariance of the nonlinear parameters
    cov_x: np.ndarray
    #: covariance of the linear parameters
    cov_c: np.ndarray
    #: the modes of the last fit whose residue holds (indices)
    keep: np.ndarray
    #: how many modes the last fit had
    modes: int
    #: the hub residues phi'(0)^2 of the last fit
    hub_residues: np.ndarray
    #: (f [Hz], hub residue, its standard error) of the modes dropped
    dropped: list
    #: the residuals' whiteness and what it does to the standard errors (robust_covariance)
    whiteness: dict


def _output_error_fit(rec, w0, z0, f_low, delay, max_delay, motor, inertia, say, friction=False):
    """The output-error fit by variable projection from the subspace modes, refitted without
    the modes whose hub residue comes out <= 0 or undetermined (not modes of this arm: a
    collocated residue phi'(0)^2 is positive).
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
        Jac = _jacobian(prob, res.x, c, P)  # the robust covariance below takes the last one
        cov_th, cov_c, cov_thc = _covariance(Jac, r, res.x.size)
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
    # the standard errors reported: robust to residuals that are not white (a model that misses
    # part of the arm leaves a slow drift in them, and white-noise errors are then far too small)
    cov_th, cov_c, white = robust_covariance(Jac, r, res.x.size)
    return _Fit(prob, res.x, c, r, cov_th, cov_c, keep, m, a, dropped, white)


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


def _jacobian(prob: _Problem, th: np.ndarray, c: np.ndarray, P: np.ndarray) -> np.ndarray:
    """The residuals' Jacobian of the full problem (nonlinear then linear parameters)."""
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
    return np.hstack([np.column_stack(cols), -P])


def _scaled(Jac: np.ndarray, r: np.ndarray):
    """The Jacobian with unit columns, its column norms, (J^T J)^-1 of it and the residuals'
    degrees of freedom.
    """
    s = np.linalg.norm(Jac, axis=0)
    s[s == 0.0] = 1.0
    Js = Jac / s
    return Js, s, np.linalg.pinv(Js.T @ Js), max(r.size - Jac.shape[1], 1)


def _covariance(Jac: np.ndarray, r: np.ndarray, nth: int):
    """sigma^2 (J^T J)^-1 of the full problem (the first ``nth`` parameters nonlinear, the rest
    linear), from its Jacobian ``Jac`` (:func:`_jacobian`) and residuals ``r``.
    """
    _, s, bread, dof = _scaled(Jac, r)
    cov = bread * (float(r @ r) / dof) / np.outer(s, s)
    return cov[:nth, :nth], cov[nth:, nth:], cov[:nth, nth:]


#: the most lags of the correlation-robust covariance (Bartlett window)
HAC_MAX_LAGS = 2000


def lag1_autocorrelation(r: np.ndarray) -> float:
    """The residual's autocorrelation at lag 1 (0 for white noise, near 1 for a slow misfit)."""
    r = np.asarray(r, dtype=float) - np.mean(r)
    d = float(r @ r)
    return float(r[1:] @ r[:-1] / d) if d > 0.0 else 0.0


#: the residual-input cross-correlation test's lags (samples the torque leads the residual)
XCORR_LAGS = 200
#: its level: the largest of the lags' |r_eu| beyond its bound this seldom for a model that
#: explains the arm (Bonferroni over the lags: each lag at XCORR_LEVEL / lags, two-sided)
XCORR_LEVEL = 0.01


def _autocorr(x: np.ndarray, lags: int, n: int) -> np.ndarray:
    """The autocorrelation of x at lags 0..lags (FFT of size n >= 2 len(x))."""
    F = np.fft.rfft(x, n=n)
    a = np.fft.irfft(F * np.conj(F), n=n)[: lags + 1]
    return a / a[0] if a[0] > 0.0 else a


def input_correlation(u: np.ndarray, r: np.ndarray, lags: int = XCORR_LAGS) -> dict:
    """The residuals' cross-correlation with the torque that came before them (Ljung's
    residual test): a model that explains the arm leaves residuals the past torque does not
    predict. Per channel, the normalised r_eu(k) = sum_t e(t + k) u(t) / (N s_e s_u) at k = 1..
    ``lags`` (k = 0 is left out: the excitation's feedback makes the torque of a sample depend on
    its own measurement), against its bound for two autocorrelated series (Bartlett: var r_eu
    = sum_j rho_e(j) rho_u(j) / N, over |j| <= lags) at XCORR_LEVEL for the largest of the lags.

    Parameters
    ----------
    u : numpy.ndarray
        The torque (one per sample).
    r : numpy.ndarray
        The residuals (hub, then tip).
    lags : int
        The largest lag [samples].

    Returns
    -------
    dict
        Per channel (theta_c, theta_t): ``ratio`` (the largest |r_eu(k)| over its bound) and
        ``lag`` (where); ``lags`` the lags tested.
    """
    from scipy.stats import norm

    N = u.size
    lags = int(max(1, min(lags, N // 4)))
    z = float(norm.ppf(1.0 - XCORR_LEVEL / (2.0 * lags)))
    n = 1 << int(math.ceil(math.log2(2 * N)))
    uc = u - np.mean(u)
    su = float(np.std(uc))
    ru = _autocorr(uc, lags, n)
    Fu = np.fft.rfft(uc, n=n)
    out = {"lags": lags}
    for name, e in (("theta_c", r[:N]), ("theta_t", r[N:])):
        ec = e - np.mean(e)
        se = float(np.std(ec))
        if not (se > 0.0 and su > 0.0):
            out[name] = {"ratio": 0.0, "lag": 0}
            continue
        re = _autocorr(ec, lags, n)
        # sum_t e(t + k) u(t) at k = 0..lags
        x = np.fft.irfft(np.fft.rfft(ec, n=n) * np.conj(Fu), n=n)[1 : lags + 1] / (N * se * su)
        var = (ru[0] * re[0] + 2.0 * float(ru[1:] @ re[1:])) / N
        bound = z * math.sqrt(max(var, 1.0 / N))
        k = int(np.argmax(np.abs(x)))
        out[name] = {"ratio": float(abs(x[k]) / bound), "lag": k + 1}
    return out


def robust_covariance(Jac: np.ndarray, r: np.ndarray, nth: int):
    """The covariance of every parameter robust to residuals that are not white and whose two
    channels differ in level: the Newey-West sandwich (J^T J)^-1 S (J^T J)^-1, S the Bartlett
    window's sum of the scores' autocovariances (a score per sample: both channels' rows of
    J times their residuals), its bandwidth Andrews' AR(1) rule from the residuals' lag-1
    autocorrelation (at most ``HAC_MAX_LAGS``). For white residuals of equal levels it is the
    usual sigma^2 (J^T J)^-1; for a fit that leaves a slow drift in the residuals (friction the
    model lacks, an offset) the usual one is too small by the drift's correlation time.

    Parameters
    ----------
    Jac : numpy.ndarray
        The residuals' Jacobian at the fit (:func:`_jacobian`: hub rows, then tip rows).
    r : numpy.ndarray
        The residuals (hub, then tip).
    nth : int
        How many of the parameters are the nonlinear ones (the first).

    Returns
    -------
    tuple
        (cov of the nonlinear parameters, cov of the linear ones, {``lag1`` per channel,
        ``lags`` the bandwidth, ``inflation`` the largest ratio of a robust standard error to
        the usual one}).
    """
    N = r.size // 2
    Js, s, bread, dof = _scaled(Jac, r)
    classic = bread * (float(r @ r) / dof)
    G = Js[:N] * r[:N, None] + Js[N:] * r[N:, None]  # each sample's score
    lag1 = {"theta_c": lag1_autocorrelation(r[:N]), "theta_t": lag1_autocorrelation(r[N:])}
    rho = min(max(abs(v) for v in lag1.values()), 0.9999)
    alpha = 4.0 * rho**2 / (1.0 - rho**2) ** 2
    lags = int(min(HAC_MAX_LAGS, N // 4, math.ceil(1.1447 * (alpha * N) ** (1.0 / 3.0))))
    S = G.T @ G
    if lags > 0:  # the autocovariances at every lag at once (FFT), Bartlett-weighted
        n = 1 << int(math.ceil(math.log2(2 * N)))
        F = np.fft.rfft(G, n=n, axis=0)
        w = 1.0 - np.arange(1, lags + 1) / (lags + 1.0)
        for i in range(G.shape[1]):
            gam = np.fft.irfft(np.conj(F[:, i : i + 1]) * F, n=n, axis=0)[1 : lags + 1]
            row = w @ gam  # sum_k w_k sum_t G[t, i] G[t + k, j]
            S[i] += row
            S[:, i] += row
    cov = bread @ S @ bread * (r.size / dof)
    se_c, se_r = np.sqrt(np.maximum(np.diag(classic), 0.0)), np.sqrt(np.maximum(np.diag(cov), 0.0))
    ok = se_c > 0.0
    inflation = float(np.max(se_r[ok] / se_c[ok])) if ok.any() else 1.0
    cov = cov / np.outer(s, s)
    info = {"lag1": lag1, "lags": lags, "inflation": inflation}
    return cov[:nth, :nth], cov[nth:, nth:], info

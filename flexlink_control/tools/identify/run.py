"""The identification from a recording: the checks, the subspace start, the fit, the result."""

from __future__ import annotations

import math
import time

import numpy as np

from flexlink_control.core.model.actuator import Actuator
from flexlink_control.tools.identify.band import _check
from flexlink_control.tools.identify.fit import (
    _output_error_fit,
    _too_few_modes,
    input_correlation,
)
from flexlink_control.tools.identify.recording import IdentificationError, Recording, quantum
from flexlink_control.tools.identify.result import Identification, _with_time_base
from flexlink_control.tools.identify.subspace import _subspace_start

#: robust standard errors beyond this many times the white-noise ones: the residuals are
#: said not to be white (a warning; the robust ones are reported either way)
WHITE_INFLATION = 2.0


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
        Modes above the requested ones fitted as well, when the data shows them; those the
        record determines are kept apart (``Identification.above``, :func:`_determined_above`).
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
    fit = _output_error_fit(rec, w0, z0, f_low, delay, max_delay, motor, inertia, say, friction)
    prob, x, c, r = fit.problem, fit.x, fit.c, fit.residuals
    cov_th, cov_c, m, a = fit.cov_x, fit.cov_c, fit.modes, fit.hub_residues
    found = int(fit.keep.size)
    if found < modes:
        raise _too_few_modes(where, found, modes, band, fit.dropped)
    w = np.exp(x[:m])
    z = np.exp(x[m : 2 * m])
    tau = prob.tau(x)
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
    sel = o  # every fitted mode, the requested ones first; the rest are the modes above
    J = 1.0 / g
    d0 = np.sqrt(a[sel])
    tip = length * b[sel] / d0
    # a motor: the fit is per volt (J_volt = J / gain, residues times the gain); with the
    # arm's inertia known the gain splits off, phi scales by 1 / sqrt(gain)
    gain, se_gain, kappa, se_kappa = 1.0, 0.0, prob.kappa(x), 0.0
    if motor:
        se_kappa = float(math.sqrt(max(cov_th[-1, -1], 0.0)))
        if inertia is not None:
            gain = float(inertia) / J
            se_gain = gain * math.sqrt(cov_c[0, 0]) / g  # J_volt's relative error
            J = float(inertia)
    se_logw = np.sqrt(np.diag(cov_th)[:m])
    se_logz = np.sqrt(np.diag(cov_th)[m : 2 * m])
    se_J = 0.0 if gain != 1.0 else math.sqrt(cov_c[0, 0]) / g**2
    se_d0 = np.empty(sel.size)
    se_tip = np.empty(sel.size)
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
    stderr = _with_time_base(
        {
            "J": se_J,
            "omega": w[sel] * se_logw[sel],
            "zeta": z[sel] * se_logz[sel],
            "phi_prime_0": se_d0,
            "phi_tip": se_tip,
        },
        {"J": float(J), "omega": w[sel], "phi_prime_0": d0, "phi_tip": tip},
        rec.dt_stderr / rec.dt,
    )
    values = {"omega": w[sel], "zeta": z[sel], "phi_prime_0": d0, "phi_tip": tip}
    n_above = _determined_above(values, stderr, modes, band)
    req = {k: v[:modes] for k, v in values.items()}
    above = {k: v[modes : modes + n_above] for k, v in values.items()}
    above["stderr"] = {k: v[modes : modes + n_above] for k, v in stderr.items() if k != "J"}
    stderr = {k: (v if k == "J" else v[:modes]) for k, v in stderr.items()}
    yc, yt = rec.theta_c, rec.theta_t
    rc, rt = r[:N], r[N:]
    vaf = {
        "theta_c": 100.0 * (1.0 - np.var(rc) / max(np.var(yc), 1e-300)),
        "theta_t": 100.0 * (1.0 - np.var(rt) / max(np.var(yt), 1e-300)),
    }
    out = Identification(
        J=float(J),
        omega=req["omega"],
        zeta=req["zeta"],
        phi_prime_0=req["phi_prime_0"],
        phi_tip=req["phi_tip"],
        length=float(length),
        stderr=stderr,
        above=above if n_above else {},
        fit_state={
            "modes": m,
            "x": x,
            "c": c,
            "delay": delay,
            "motor": motor,
            "friction": friction,
        },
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
        fc, cv = prob.hub_friction(x)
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
    out.extra["residual_whiteness"] = fit.whiteness
    _say_whiteness(fit.whiteness, say)
    xc = input_correlation(rec.u, r)
    out.extra["residual_input_correlation"] = xc
    _say_input_correlation(xc, say)
    say(
        f"done in {out.seconds:.2f} s: command acts {tau:.3f} samples late"
        + (" (estimated)" if delay is None else " (given)")
        + f"; VAF {vaf['theta_c']:.4f} % (hub), "
        f"{vaf['theta_t']:.4f} % (tip)"
    )
    return out


#: a fitted mode above the requested ones is kept in the arm's model (``Identification.above``)
#: when its frequency is known to this relative standard error and its hub and tip shapes to
#: ABOVE_SHAPE_SIGMAS standard errors, inside the excited band
ABOVE_OMEGA_RSE = 0.01
ABOVE_SHAPE_SIGMAS = 3.0


def _determined_above(values: dict, stderr: dict, modes: int, band) -> int:
    """How many of the fitted modes above the requested ``modes`` are determined (from the
    lowest up, the first that is not ends the count): frequency inside the excited band and
    known to ABOVE_OMEGA_RSE, both mode shapes beyond ABOVE_SHAPE_SIGMAS standard errors.
    """
    n = 0
    for i in range(modes, values["omega"].size):
        w, se_w = values["omega"][i], stderr["omega"][i]
        ok = (
            w / (2.0 * math.pi) <= band[1]
            and se_w <= ABOVE_OMEGA_RSE * w
            and abs(values["phi_prime_0"][i]) > ABOVE_SHAPE_SIGMAS * stderr["phi_prime_0"][i]
            and abs(values["phi_tip"][i]) > ABOVE_SHAPE_SIGMAS * stderr["phi_tip"][i]
        )
        if not ok:
            break
        n += 1
    return n


def _say_input_correlation(xc: dict, say) -> None:
    """A warning when the residuals correlate with the torque before them beyond the bound
    (:func:`~flexlink_control.tools.identify.fit.input_correlation`, at 1 % for the largest of
    the lags).
    """
    worst = max(("theta_c", "theta_t"), key=lambda c: xc[c]["ratio"])
    if xc[worst]["ratio"] <= 1.0:
        return
    name = "hub" if worst == "theta_c" else "tip"
    say(
        f"WARNING: the {name} residuals correlate with the torque {xc[worst]['lag']} samples "
        f"before them ({xc[worst]['ratio']:.2f}x the 1 % bound; hub "
        f"{xc['theta_c']['ratio']:.2f}x, tip {xc['theta_t']['ratio']:.2f}x, lags 1..{xc['lags']}):"
        " the model misses dynamics the torque drives (a mode, the delay, friction); check it "
        "on another recording (--validate)"
    )


def _say_whiteness(white: dict, say) -> None:
    """A warning when the residuals are far from white (robust_covariance's inflation)."""
    if white["inflation"] <= WHITE_INFLATION:
        return
    say(
        "WARNING: the residuals are not white (lag-1 autocorrelation hub "
        f"{white['lag1']['theta_c']:.3f}, tip {white['lag1']['theta_t']:.3f}): the model "
        "misses part of what the arm did (friction it lacks, a drift, a mode, a sensor's step); "
        f"the standard errors are the correlation-robust ones ({white['lags']} lags), up to "
        f"{white['inflation']:.1f}x the white-noise ones. Check the model against a move before "
        "trusting it (residuals.png with --plots)"
    )

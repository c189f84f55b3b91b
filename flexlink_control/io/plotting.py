"""Figures like the paper's (figs. 2-7): positions, sliding variable, control input."""

from __future__ import annotations

from pathlib import Path
from typing import Mapping

import numpy as np

__all__ = ["paper_figures", "plan_figure", "robustness_figure", "identification_figures"]


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


#: the band of the settling rule, drawn on the tip-error panel [rad]
SETTLE_BAND = 1e-3


def tip_error_panel(ax, t, cols, overlay=None, overlay_label: str = "") -> None:
    """theta_t - theta_d in mrad with the 1 mrad band, zoomed to where the band can be seen
    (the positions span the whole move: a mrad is a hair's width there).

    Parameters
    ----------
    ax : matplotlib Axes
        Where to draw.
    t : numpy.ndarray
        Time [s].
    cols : mapping
        The run's columns (theta_t, theta_d).
    overlay : mapping, optional
        Another run's columns, dashed.
    overlay_label : str
        Its legend.
    """
    band = SETTLE_BAND * 1e3
    ax.axhspan(-band, band, color="tab:green", alpha=0.15, lw=0, label="within 1 mrad")
    err = (np.asarray(cols["theta_t"]) - np.asarray(cols["theta_d"])) * 1e3
    ax.plot(t, err, lw=1.0, label=r"$\theta_t - \theta_d$")
    if overlay is not None and "theta_t" in overlay and "theta_d" in overlay:
        e2 = (np.asarray(overlay["theta_t"]) - np.asarray(overlay["theta_d"])) * 1e3
        ax.plot(overlay["t"], e2, "--", lw=0.9, label=overlay_label)
    fin = err[np.isfinite(err)]
    tail = np.abs(fin[fin.size // 2 :]) if fin.size else np.zeros(1)
    lim = max(5.0 * band, 1.5 * float(np.max(tail)) if tail.size else 0.0)
    ax.set_ylim(-lim, lim)
    ax.set_ylabel("tip error [mrad]")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right", fontsize=8)


def paper_figures(
    cols: Mapping[str, np.ndarray],
    out_dir: str | Path,
    *,
    title: str = "",
    overlay: Mapping[str, np.ndarray] | None = None,
    overlay_label: str = "offline simulation",
    u_max: float | None = None,
) -> list[Path]:
    """Write positions.png, sliding.png and control.png; returns their paths.

    ``cols`` has t, theta, theta_c, theta_t, theta_d, sigma, u (missing
    theta is skipped, as in a hardware run without ground truth).

    Parameters
    ----------
    cols : mapping of str to ndarray
        The run's columns.
    out_dir : str or Path
        The folder written.
    title : str
        The figures' title.
    overlay : mapping of str to ndarray, optional
        Another run's columns drawn dashed (an offline simulation).
    overlay_label : str
        Its legend.
    u_max : float, optional
        The torque limit drawn.
    """
    plt = _plt()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t = cols["t"]
    paths = []

    fig, axes = plt.subplots(
        4, 1, figsize=(7.5, 9.5), sharex=True, gridspec_kw={"height_ratios": [1, 1, 1, 1.2]}
    )
    for ax, key, label in zip(
        axes[:3],
        ("theta_c", "theta_t", "theta"),
        (r"clamped angle $\theta_c$", r"tip angle $\theta_t$", r"centre-of-mass angle $\theta$"),
        strict=True,
    ):
        if key in cols and cols[key] is not None and len(cols[key]):
            ax.plot(t, cols[key], lw=1.2, label=label)
        if overlay is not None and key in overlay:
            ax.plot(overlay["t"], overlay[key], "--", lw=1.0, label=f"{key}, {overlay_label}")
        ax.plot(t, cols["theta_d"], "k:", lw=1.0, label=r"reference $\theta_d$")
        ax.set_ylabel("rad")
        ax.grid(alpha=0.3)
        ax.legend(loc="lower right", fontsize=8)
    tip_error_panel(axes[3], t, cols, overlay, overlay_label)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(f"Position angles{': ' + title if title else ''}")
    fig.tight_layout()
    p = out / "positions.png"
    fig.savefig(p, dpi=110)
    plt.close(fig)
    paths.append(p)

    suffix = f": {title}" if title else ""
    paths.append(
        _one(
            plt,
            t,
            cols["sigma"],
            r"$\hat\sigma$",
            overlay,
            "sigma",
            overlay_label,
            r"sliding variable $\sigma$",
            f"Sliding surface{suffix}",
            out / "sliding.png",
            [0.0],
        )
    )
    paths.append(
        _one(
            plt,
            t,
            cols["u"],
            r"torque $u$ applied",
            overlay,
            "u",
            overlay_label,
            "N m",
            f"Control input{suffix}",
            out / "control.png",
            [-u_max, u_max] if u_max else [],
        )
    )
    return paths


def _one(plt, t, y, label, overlay, key, overlay_label, ylabel, title, path, hlines):
    """One signal against time, with an optional overlay and reference lines."""
    fig, ax = plt.subplots(figsize=(7.5, 3.5))
    ax.plot(t, y, lw=1.1, label=label)
    if overlay is not None and key in overlay:
        ax.plot(overlay["t"], overlay[key], "--", lw=1.0, label=overlay_label)
    for h in hlines:
        ax.axhline(h, color="k" if h == 0.0 else "r", lw=0.6, ls="-" if h == 0.0 else ":")
    ax.set_xlabel("time [s]")
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def robustness_figure(report: Mapping, path: str | Path) -> Path:
    """The settling-time distribution and the worst late tip errors of a Monte Carlo report
    (``montecarlo.run_robustness``).

    Parameters
    ----------
    report : mapping
        The Monte Carlo report.
    path : str or Path
        The PNG written.
    """
    plt = _plt()
    res = report["results"]
    ts = np.array([r["settling_time"] for r in res])
    late = np.array([r["late_peak_tip_error"] for r in res]) * 1e3
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
    fin = ts[np.isfinite(ts)]
    a.hist(fin, bins=40, color="tab:blue")
    a.set_xlabel("within 1 mrad from [s]")
    a.set_ylabel("samples")
    a.set_title(f"{len(fin)} of {len(ts)} settle; pass {report['pass_fraction'] * 100:.1f} %")
    order = np.sort(late[np.isfinite(late)])[::-1]
    b.semilogy(np.arange(1, order.size + 1), np.maximum(order, 1e-6), ".", ms=3)
    b.axhline(1.0, color="tab:red", lw=0.8, label="1 mrad")
    b.set_xlabel("sample, worst first")
    b.set_ylabel("peak |tip error| after settle_by [mrad]")
    b.legend()
    fig.suptitle(report["pass_rule"], fontsize=8)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plan_figure(plan, path: str | Path) -> Path:
    """A planned move (:class:`~flexlink_control.core.planning.Plan`): its torque, and the hub and
    tip angles of the model along it.

    Parameters
    ----------
    plan : Plan
        The plan.
    path : str or Path
        The PNG written.
    """
    plt = _plt()
    t = np.arange(plan.x.shape[0]) * plan.dt
    fig, (a, b) = plt.subplots(2, 1, figsize=(7.5, 6), sharex=True)
    a.plot(t, plan.hub(), lw=1.2, label=r"clamped angle $\theta_c$")
    a.plot(t, plan.tip(), lw=1.2, label=r"tip angle $\theta_t$")
    a.axhline(plan.target, color="k", lw=0.6, ls=":")
    a.set_ylabel("angle [rad]")
    a.legend()
    a.set_title(
        f"minimum-time move, {plan.modes}-mode model: {plan.horizon:.3f} s "
        f"(rigid bound {plan.rigid_bound:.3f} s)"
    )
    b.step(t[:-1], plan.u, where="post", lw=1.0)
    for s in (-1, 1):
        b.axhline(s * plan.u_max, color="tab:red", lw=0.8)
        b.axhline(s * plan.u_limit, color="tab:red", lw=0.6, ls="--")
    b.set_ylabel(f"command [{plan.modal.actuator.unit}]")
    b.set_xlabel("t [s]")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def empirical_frf(u: np.ndarray, y: np.ndarray, dt: float, nperseg: int):
    """(f [Hz], H = P_yu / P_uu, coherence) by Welch's averaged periodograms (scipy.signal,
    Hann windows, half overlap): the measured frequency response from command to angle.
    """
    from scipy import signal

    fs = 1.0 / dt
    f, puu = signal.welch(u, fs=fs, nperseg=nperseg)
    _, pyu = signal.csd(u, y, fs=fs, nperseg=nperseg)
    _, coh = signal.coherence(u, y, fs=fs, nperseg=nperseg)
    return f[1:], (pyu / puu)[1:], coh[1:]


def model_frf(ss, f: np.ndarray, dt: float, delay: float = 0.0) -> np.ndarray:
    """The frequency response (2 x len(f)) of the continuous model ``ss`` from its input to
    [theta_c, theta_t], with the zero-order hold's and ``delay`` samples' phase.
    """
    w = 2.0 * np.pi * f
    n = ss.A.shape[0]
    out = np.empty((2, f.size), dtype=complex)
    for k, wk in enumerate(w):
        out[:, k] = (ss.C @ np.linalg.solve(1j * wk * np.eye(n) - ss.A, ss.B))[:, 0]
    hold = np.sinc(f * dt) * np.exp(-1j * w * dt * (0.5 + delay))  # ZOH: sin(x)/x e^{-j w h/2}
    return out * hold


def measured_phase(H: np.ndarray, M: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The model's unwrapped phase [deg] and the measured one on the same branch: the model's
    plus the measured response's wrapped deviation from it (two curves unwrapped apart can sit
    360 degrees apart; noisy measured points break an unwrap of their own).

    Parameters
    ----------
    H : numpy.ndarray
        The measured frequency response.
    M : numpy.ndarray
        The model's, at the same frequencies.
    """
    ph_m = np.degrees(np.unwrap(np.angle(M)))
    return ph_m, ph_m + np.degrees(np.angle(H / M))


def identification_figures(rec, ident, out_dir: str | Path) -> list[Path]:
    """frf.png (measured against fitted frequency response of hub and tip, from the recorded
    command, with the coherence) and residuals.png (the fit's residuals and their
    autocorrelation, with the 95 % band of white noise); returns the paths.

    Parameters
    ----------
    rec : Recording
        The recording identified.
    ident : Identification
        The model identified.
    out_dir : str or Path
        The folder written.
    """
    from flexlink_control.core.model import state_space

    plt = _plt()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    dt = rec.dt
    nper = int(min(rec.samples // 4, 2 ** round(np.log2(4.0 / dt))))
    ss = state_space(ident.modal())
    unit = ident.actuator.unit
    lo, hi = ident.band_hz
    fig, ax = plt.subplots(3, 2, figsize=(11, 8), sharex=True)
    for j, (name, y) in enumerate((("hub", rec.theta_c), ("tip", rec.theta_t))):
        f, H, coh = empirical_frf(rec.u, y, dt, nper)
        keep = (f >= lo / 2) & (f <= hi)  # where the command excites the arm
        f, H, coh = f[keep], H[keep], coh[keep]
        M = model_frf(ss, f, dt, ident.extra.get("delay_samples", 0.0))[j]
        ax[0, j].loglog(f, np.abs(H), ".", ms=2.5, color="0.45", label="measured (Welch)")
        ax[0, j].loglog(f, np.abs(M), lw=1.3, color="tab:blue", label="identified model")
        ax[0, j].set_ylabel(f"|{name} / command| [rad/{unit}]")
        ax[0, j].set_title(f"{name} angle, {ident.nmodes} modes")
        ax[0, j].legend(fontsize=8)
        ph_m, ph_h = measured_phase(H, M)
        ax[1, j].semilogx(f, ph_h, ".", ms=2.5, color="0.45")
        ax[1, j].semilogx(f, ph_m, lw=1.3, color="tab:blue")
        ax[1, j].set_ylabel("phase [deg]")
        ax[2, j].semilogx(f, coh, lw=1.0, color="tab:green")
        ax[2, j].set_ylim(0.0, 1.05)
        ax[2, j].set_ylabel("coherence")
        ax[2, j].set_xlabel("frequency [Hz]")
        for w in ident.omega:
            for a in ax[:, j]:
                a.axvline(w / (2 * np.pi), color="tab:red", lw=0.6, ls=":")  # fitted omega_i
    fig.tight_layout()
    p1 = out / "frf.png"
    fig.savefig(p1, dpi=110)
    plt.close(fig)

    res = ident.residuals
    fig, ax = plt.subplots(2, 2, figsize=(11, 6))
    lags = np.arange(0, min(300, rec.samples // 10))
    for j, name in enumerate(("theta_c", "theta_t")):
        r = res[name]
        ax[0, j].plot(rec.t, r * 1e3, lw=0.5)
        ax[0, j].set_ylabel(f"residual {name} [mrad]")
        ax[0, j].set_xlabel("t [s]")
        r0 = r - r.mean()
        ac = np.correlate(r0, r0, mode="full")[r0.size - 1 :][: lags.size]
        ac = ac / ac[0] if ac[0] > 0 else ac
        band = 1.96 / np.sqrt(r.size)
        ax[1, j].vlines(lags * dt * 1e3, 0.0, ac, lw=0.8)
        ax[1, j].axhspan(-band, band, color="tab:orange", alpha=0.3, label="95 % of white noise")
        ax[1, j].set_xlabel("lag [ms]")
        ax[1, j].set_ylabel("autocorrelation")
        ax[1, j].legend(fontsize=8)
    fig.tight_layout()
    p2 = out / "residuals.png"
    fig.savefig(p2, dpi=110)
    plt.close(fig)
    return [p1, p2]

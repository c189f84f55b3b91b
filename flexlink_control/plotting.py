"""Figures like the paper's (figs. 2-7): positions, sliding variable, control input."""

from __future__ import annotations

from pathlib import Path
from typing import Mapping

import numpy as np

__all__ = ["paper_figures", "plan_figure", "robustness_figure"]


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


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
    """
    plt = _plt()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t = cols["t"]
    paths = []

    fig, axes = plt.subplots(3, 1, figsize=(7.5, 7.5), sharex=True)
    for ax, key, label in zip(
        axes,
        ("theta_c", "theta_t", "theta"),
        (r"clamped angle $\theta_c$", r"tip angle $\theta_t$", r"centre-of-mass angle $\theta$"),
    ):
        if key in cols and cols[key] is not None and len(cols[key]):
            ax.plot(t, cols[key], lw=1.2, label=label)
        if overlay is not None and key in overlay:
            ax.plot(overlay["t"], overlay[key], "--", lw=1.0, label=f"{key}, {overlay_label}")
        ax.plot(t, cols["theta_d"], "k:", lw=1.0, label=r"reference $\theta_d$")
        ax.set_ylabel("rad")
        ax.grid(alpha=0.3)
        ax.legend(loc="lower right", fontsize=8)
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
    (``montecarlo.run_robustness``)."""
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
    """A planned move (:class:`~flexlink_control.planning.Plan`): its torque, and the hub and
    tip angles of the model along it."""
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
    b.set_ylabel("torque [N m]")
    b.set_xlabel("t [s]")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path

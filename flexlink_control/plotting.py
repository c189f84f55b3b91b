"""Figures like the paper's (figs. 2-7): positions, sliding variable, control input."""
from __future__ import annotations

from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

__all__ = ["paper_figures"]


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
    for ax, key, label in zip(axes, ("theta_c", "theta_t", "theta"), (r"clamped angle $\theta_c$", r"tip angle $\theta_t$", r"centre-of-mass angle $\theta$")):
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

    fig, ax = plt.subplots(figsize=(7.5, 3.5))
    ax.plot(t, cols["sigma"], lw=1.2, label=r"$\hat\sigma$")
    if overlay is not None and "sigma" in overlay:
        ax.plot(overlay["t"], overlay["sigma"], "--", lw=1.0, label=overlay_label)
    ax.axhline(0.0, color="k", lw=0.6)
    ax.set_xlabel("time [s]")
    ax.set_ylabel(r"sliding variable $\sigma$")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"Sliding surface{': ' + title if title else ''}")
    fig.tight_layout()
    p = out / "sliding.png"
    fig.savefig(p, dpi=110)
    plt.close(fig)
    paths.append(p)

    fig, ax = plt.subplots(figsize=(7.5, 3.5))
    ax.plot(t, cols["u"], lw=1.0, label=r"torque $u$ applied")
    if overlay is not None and "u" in overlay:
        ax.plot(overlay["t"], overlay["u"], "--", lw=1.0, label=overlay_label)
    if u_max:
        for s in (-1, 1):
            ax.axhline(s * u_max, color="r", lw=0.6, ls=":")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("N m")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"Control input{': ' + title if title else ''}")
    fig.tight_layout()
    p = out / "control.png"
    fig.savefig(p, dpi=110)
    plt.close(fig)
    paths.append(p)
    return paths

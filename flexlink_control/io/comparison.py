"""The comparison's table (docs/comparison.md) and figures: one block, one figure per scenario."""

from __future__ import annotations

import math

__all__ = ["TABLE_KEYS", "table", "figures"]

#: The columns of comparison.md.
TABLE_KEYS = (
    "settling_time_1mrad",
    "peak_command",
    "final_tip_error_rad",
    "rms_tip_error_rad",
    "torque_std",
)


def _fmt(key: str, v) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "never"
    if key == "settling_time_1mrad":
        return f"{v:.3f}"
    if key in ("final_tip_error_rad", "rms_tip_error_rad"):
        return f"{v * 1e3:.3g}"
    return f"{v:.3g}"


def table(doc: dict) -> str:
    """comparison.md's table: one block per scenario, one row per law (the command in its unit:
    N m, or V for a motor arm).

    Parameters
    ----------
    doc : dict
        The comparison's result (:func:`~flexlink_control.tools.compare.compare`): its
        ``scenarios``, ``controllers`` (law -> scenario -> metrics) and ``command_unit``.
    """
    unit = doc.get("command_unit", "N m")
    what = "torque" if unit == "N m" else "command"
    lines = [
        f"| scenario | law | settles within 1 mrad [s] | peak {what} [{unit}] | final tip error "
        f"[mrad] | rms tip error [mrad] | {what} std [{unit}] |",
        "|---|---|---|---|---|---|---|",
    ]
    laws = list(doc["controllers"])
    for s in doc["scenarios"]:
        for law in laws:
            m = doc["controllers"][law].get(s)
            if m is None:  # a planned law on a scenario that is not a move
                continue
            lines.append(
                f"| {s} | {law} | " + " | ".join(_fmt(k, m.get(k)) for k in TABLE_KEYS) + " |"
            )
    return "\n".join(lines)


def figures(traces: dict, out, u_max: float) -> list:
    """One figure per scenario: the tip error and the torque of every law; returns their paths.

    Parameters
    ----------
    traces : dict
        scenario -> law -> (t [s], tip error [rad], torque [N m]).
    out : Path
        The folder the figures go to (``<scenario>.png``).
    u_max : float
        The torque limit drawn on the torque plot [N m].
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = []
    for s, by_law in traces.items():
        fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
        for law, (t, e, u) in by_law.items():
            a1.plot(t, e * 1e3, label=law, lw=1)
            a2.plot(t, u, label=law, lw=0.8)
        a1.axhspan(-1, 1, color="0.85", lw=0)
        a1.set_ylim(-30, 30)
        a1.set_ylabel("tip error [mrad]")
        a2.axhline(u_max, color="k", ls=":", lw=0.8)
        a2.axhline(-u_max, color="k", ls=":", lw=0.8)
        a2.set_ylabel("torque [N m]")
        a2.set_xlabel("time [s]")
        a1.legend(ncol=3, fontsize=8)
        a1.set_title(f"{s}: tip error (band +-1 mrad, clipped at +-30) and torque")
        fig.tight_layout()
        p = out / f"{s}.png"
        fig.savefig(p, dpi=90)
        plt.close(fig)
        paths.append(p)
    return paths

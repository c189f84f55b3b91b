"""The link's motion from a recording, as a GIF (Pillow) or an MP4 (ffmpeg): ``flexlink animate``.

The link is drawn with :mod:`flexlink_control.core.model.beam`: from the plant's ground truth when
the bag has it (the cubic through the hub slope theta_c - theta and the tip deflection), else
from the measured theta_c and theta_t (a cantilever in the frame of theta_c). With the time, the
torque as a bar and the reference tip.
"""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np

from flexlink_control.core.model.beam import cubic_points, measured_points
from flexlink_control.io.bagerrors import BagError

__all__ = ["animate", "frame_times"]


def frame_times(t: np.ndarray, fps: float, speed: float) -> np.ndarray:
    """The run's times shown, one per frame: every ``speed / fps`` seconds of the run.

    Parameters
    ----------
    t : ndarray
        The run's sample times [s].
    fps : float
        Frames per second of the animation.
    speed : float
        Seconds of the run per second of the animation.
    """
    n = int(math.floor((t[-1] - t[0]) * fps / speed + 1e-9)) + 1
    return t[0] + np.arange(n) * speed / fps


def animate(
    bag: str | Path,
    out: str | Path,
    *,
    fps: float = 30.0,
    speed: float = 1.0,
    length: float = 1.0,
    exaggerate: float = 1.0,
    dpi: int = 80,
) -> dict:
    """Write the animation; returns {frames, duration, shape source, path}.

    Parameters
    ----------
    bag : str or Path
        The recorded run (a rosbag2 directory).
    out : str or Path
        The GIF written.
    fps : float
        Frames per second.
    speed : float
        Seconds of the run per second of the animation.
    length : float
        The link's length drawn [m].
    exaggerate : float
        Factor on the deflection drawn.
    dpi : int
        The figure's resolution.
    """
    from matplotlib import animation

    from flexlink_control.io.bagreport import read_run
    from flexlink_control.io.plotting import _plt

    if not (math.isfinite(fps) and fps > 0):
        raise BagError(f"--fps must be positive; got {fps}")
    if not (math.isfinite(speed) and speed > 0):
        raise BagError(f"--speed must be positive; got {speed}")
    if not (math.isfinite(exaggerate) and exaggerate > 0):
        raise BagError(f"--exaggerate must be positive; got {exaggerate}")
    out = Path(out)
    suffix = out.suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise BagError(f"--out must end in .gif or .mp4; got {out.name}")
    if suffix == ".mp4" and shutil.which("ffmpeg") is None:
        raise BagError("an .mp4 needs ffmpeg, which is not installed here; write a .gif instead")
    run = read_run(bag)
    t = run["t"]
    if t.size < 2:
        raise BagError(f"bag {bag} holds fewer than two controller steps")
    truth = "tip_deflection" in run and np.all(np.isfinite(run["tip_deflection"]))
    times = frame_times(t, fps, speed)
    idx = np.minimum(np.searchsorted(t, times - 1e-9), t.size - 1)
    u_lim = max(float(np.nanmax(np.abs(run["u"]))), 1e-9)

    def points(i):
        if truth:
            th = run["theta"][i]
            dc = run["theta_c_true"][i] - th
            x, y = cubic_points(
                th, th + exaggerate * dc, exaggerate * run["tip_deflection"][i], length
            )
        else:
            tc = run["theta_c"][i]
            x, y = measured_points(tc, tc + exaggerate * (run["theta_t"][i] - tc), length)
        return x, y

    plt = _plt()
    fig, (ax, axu) = plt.subplots(
        1, 2, figsize=(6.4, 4.0), gridspec_kw={"width_ratios": [5, 1]}, dpi=dpi
    )
    ax.set_aspect("equal")
    ax.set_xlim(-0.15 * length, 1.15 * length)
    ax.set_ylim(-0.15 * length, 1.15 * length)
    ax.plot([0], [0], "ks", ms=8)
    th_all = np.concatenate([run["theta_c"], run["theta_d"]])
    arc = np.linspace(np.nanmin(th_all), np.nanmax(th_all), 50)
    ax.plot(length * np.cos(arc), length * np.sin(arc), color="0.85", lw=1, zorder=0)
    (link,) = ax.plot([], [], color="tab:blue", lw=3)
    (tip,) = ax.plot([], [], "o", color="tab:orange", ms=8, label="tip")
    (ref,) = ax.plot([], [], "o", mfc="none", mec="tab:green", ms=12, mew=2, label="reference")
    label = "ground truth" if truth else "measured angles"
    if exaggerate != 1.0:
        label += f", deflection x{exaggerate:g}"
    ax.set_title(f"flexible link ({label})", fontsize=9)
    ax.legend(loc="lower right", fontsize=8)
    clock = ax.text(0.02, 0.95, "", transform=ax.transAxes, fontsize=9, va="top")
    axu.set_xlim(-0.5, 0.5)
    axu.set_ylim(-u_lim * 1.05, u_lim * 1.05)
    axu.set_xticks([])
    axu.set_title("torque [N m]", fontsize=9)
    axu.axhline(0.0, color="0.5", lw=0.8)
    bar = axu.bar([0.0], [0.0], width=0.6, color="tab:red")[0]
    fig.tight_layout()

    def draw(k):
        i = idx[k]
        x, y = points(i)
        link.set_data(x, y)
        tip.set_data([x[-1]], [y[-1]])
        td = run["theta_d"][i]
        ref.set_data([length * math.cos(td)], [length * math.sin(td)])
        clock.set_text(f"t = {times[k]:.2f} s")
        u = float(run["u"][i])
        bar.set_y(min(0.0, u))
        bar.set_height(abs(u))
        return link, tip, ref, clock, bar

    anim = animation.FuncAnimation(fig, draw, frames=len(times), blit=False)
    writer = (
        animation.PillowWriter(fps=fps) if suffix == ".gif" else animation.FFMpegWriter(fps=fps)
    )
    out.parent.mkdir(parents=True, exist_ok=True)
    anim.save(str(out), writer=writer)
    plt.close(fig)
    return {
        "path": str(out),
        "frames": int(len(times)),
        "seconds_of_run": float(times[-1] - times[0]),
        "fps": fps,
        "speed": speed,
        "shape": "ground truth (cubic)" if truth else "measured angles (cantilever)",
        "bytes": out.stat().st_size,
    }

"""What a recording excited (the band of the torque's spectrum where it drives the tip) and
whether it can give the model at all.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import signal

from flexlink_control.tools.identify.recording import IdentificationError, Recording

#: A record must span this many periods of the lowest mode it is asked to identify.
MIN_PERIODS = 5.0
#: Torque counts as "mostly saturated" when more than this fraction sits at its extreme.
MAX_SATURATED_FRACTION = 0.2
#: The excited band: where the torque's spectrum is within this factor of its peak ...
BAND_FLOOR = 1e-3
#: ... and its coherence with the tip angle at least this.
MIN_COHERENCE = 0.5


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

"""The starting modes: subspace identification (``nfoursid``: N4SID / PO-MOESP) of the
decimated data.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import signal

from flexlink_control.tools.identify.band import MIN_PERIODS
from flexlink_control.tools.identify.recording import IdentificationError, Recording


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

"""The identified model against a recording the fit did not use (``flexlink identify --validate``).

The fit's model (its modes, inertia, residues, delay and friction: every parameter the fit
found, fixed) is driven by the other recording's torque; only what any recording has of its
own is fitted to it by linear least squares: the outputs' offsets and slow trends, and the free
response of its initial state (the nuisance columns of the fit's separable problem). What is
left is what the model does not explain on data it was not made from: its VAF and rms per
channel beside the fit's own, and a warning when it is far worse (a model that learnt the
record's noise, a mode or friction the second record shows and the first did not).
"""

from __future__ import annotations

import numpy as np

from flexlink_control.tools.identify.fit import _Problem
from flexlink_control.tools.identify.recording import IdentificationError, Recording

__all__ = ["validate", "VALIDATION_RMS_RATIO"]

#: the validation's rms residual beyond this many times the fit's own on a channel: a warning
VALIDATION_RMS_RATIO = 2.0


def validate(ident, rec: Recording) -> dict:
    """The identified model on ``rec`` (not used in its fit).

    Parameters
    ----------
    ident : Identification
        The result of :func:`~flexlink_control.tools.identify.identify` (its ``fit_state``).
    rec : Recording
        The other recording, at the fit's sample period.

    Returns
    -------
    dict
        ``samples``, ``vaf_percent`` and ``rms_residual_rad`` per channel (theta_c, theta_t),
        the fit's own ``fit_rms_residual_rad``, ``rms_ratio`` per channel and ``worse`` (a
        channel's ratio beyond VALIDATION_RMS_RATIO).

    Raises
    ------
    IdentificationError
        Without the fit's state, or for a recording at another period or too short.
    """
    st = ident.fit_state
    if st is None:
        raise IdentificationError("validation needs the fit itself (identify's result)")
    if abs(rec.dt - ident.dt) > 1e-6 * ident.dt:
        raise IdentificationError(
            f"the validation recording's period {rec.dt:.6g} s is not the fit's {ident.dt:.6g} s"
        )
    m = st["modes"]
    prob = _Problem(rec, m, st["delay"], motor=st["motor"], friction=st["friction"])
    if rec.samples < 2 * prob.ncols:
        raise IdentificationError(
            f"the validation recording has {rec.samples} samples; it needs {2 * prob.ncols}"
        )
    P = prob.matrix(st["x"])
    j = prob.nmodel  # the model's columns; the nuisance after them
    c = st["c"]
    y = prob.y - P[:, :j] @ c[:j]
    Pn = P[:, j:]
    s = np.linalg.norm(Pn, axis=0)
    s[s == 0.0] = 1.0
    cn, *_ = np.linalg.lstsq(Pn / s, y, rcond=None)
    r = y - (Pn / s) @ cn
    N = rec.samples
    out = {"samples": int(N), "vaf_percent": {}, "rms_residual_rad": {}, "rms_ratio": {}}
    for name, ys, rs in (("theta_c", rec.theta_c, r[:N]), ("theta_t", rec.theta_t, r[N:])):
        out["vaf_percent"][name] = float(100.0 * (1.0 - np.var(rs) / max(np.var(ys), 1e-300)))
        rms = float(np.std(rs))
        out["rms_residual_rad"][name] = rms
        out["rms_ratio"][name] = rms / max(ident.rms_residual[name], 1e-300)
    out["fit_rms_residual_rad"] = {k: float(v) for k, v in ident.rms_residual.items()}
    out["worse"] = any(v > VALIDATION_RMS_RATIO for v in out["rms_ratio"].values())
    return out

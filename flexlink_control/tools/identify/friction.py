"""The hub's friction from a friction experiment's recording (``excite.waveform: friction``,
:mod:`flexlink_control.core.laws.frictiontest`): Coulomb, viscous and breakaway, with errors.

Both parts are found in the recording itself, not in a schedule:

* **cruises**: the plateau of each move one way (the longest stretch of at least
  ``min_cruise`` s with the hub's rate over ``rate_window`` s within ``steady`` of the move's
  median). Each gives its speed (the slope of a line through its angles, which a quantised
  reading does not bias), its mean torque and the drift of the arm's speed over it (the
  tip's, which carries most of the inertia). At a steady speed the torque is the friction's:
  ``u = F_c sgn(w) + c_v w + b + J a``, fitted by least squares over the cruises with the
  covariance of their spread (``b``: a constant torque, an offset of the driver's or the
  arm's weight, which would otherwise pass for friction one way; ``a``: the speed's drift,
  with ``J`` fitted too: a PD that still swung by 10 % over a cruise put 0.003 N m into the
  mean torque of a 0.003 N m arm);
* **breakaways**: the runs in which the torque ramps exactly (the experiment's PD is off)
  while the hub is stuck; a ramp's breakaway torque is the torque at the last sample before
  the hub's reading first moves the ramp's way (by more than half the encoder's step, or
  four times its noise without one). Each way the largest counts: a link still ringing from
  the last slip adds its root moment and pushes the hub off early, never late. The ramp over
  the time the hub takes to move one step is in it (a coarse encoder reads a breakaway a
  little high where the stiction is no more than the Coulomb level: the hub creeps off).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["FrictionFit", "fit_friction"]


@dataclass
class FrictionFit:
    """The hub friction a friction experiment found [N m, N m s/rad]."""

    coulomb: float
    coulomb_stderr: float
    viscous: float
    viscous_stderr: float
    offset: float
    offset_stderr: float
    breakaway: float | None
    breakaway_stderr: float | None
    cruises: list = field(default_factory=list)  # (speed [rad/s], mean torque [N m], n)
    breakaways: list = field(default_factory=list)  # (direction, torque [N m])

    @property
    def stiction(self) -> float:
        """The breakaway torque for plant_sim's ``friction.stiction`` (at least Coulomb)."""
        return max(self.breakaway or 0.0, self.coulomb)

    def as_dict(self) -> dict:
        """For identify's ``extra["hub_friction"]`` (the keys the excitation's fit uses)."""
        return {
            "coulomb_N_m": self.coulomb,
            "coulomb_stderr": self.coulomb_stderr,
            "viscous_N_m_s_per_rad": self.viscous,
            "viscous_stderr": self.viscous_stderr,
            "offset_N_m": self.offset,
            "offset_stderr": self.offset_stderr,
            "breakaway_N_m": self.breakaway,
            "breakaway_stderr": self.breakaway_stderr,
            "source": "friction experiment",
            "cruises": [[float(v), float(u), int(n)] for v, u, n in self.cruises],
            "breakaways": [[int(s), float(u)] for s, u in self.breakaways],
        }

    def summary(self) -> str:
        """One line for the log."""
        b = (
            f", breakaway {self.breakaway:.4g} +- {self.breakaway_stderr:.2g} N m "
            f"({len(self.breakaways)} ramps)"
            if self.breakaway is not None
            else ", no breakaway seen"
        )
        return (
            f"hub friction (friction experiment, {len(self.cruises)} cruises): Coulomb "
            f"{self.coulomb:.4g} +- {self.coulomb_stderr:.2g} N m, viscous {self.viscous:.4g} +- "
            f"{self.viscous_stderr:.2g} N m s/rad, offset {self.offset:+.3g} N m" + b
        )


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(start, end) of the runs of True in ``mask`` (end exclusive)."""
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1), strict=True))


def _rate(x: np.ndarray, w: int, dt: float) -> np.ndarray:
    """The rate of ``x`` as a central difference over ``2 w`` samples (0 at the ends)."""
    r = np.zeros_like(x)
    r[w:-w] = (x[2 * w :] - x[: -2 * w]) / (2 * w * dt)
    return r


def _cruises(t, th, u, dt, rate_window, min_cruise, steady, tip=None):
    """Each move one way (a run of the hub's rate over ``rate_window`` beyond 5 mrad/s): its
    plateau (the longest stretch with the rate within ``steady`` of the median of the move's
    middle half), without its ends, if at least ``min_cruise`` s are left; as (speed, mean
    torque, samples, the drift of the arm's speed over it [rad/s^2]: the tip's where it is
    measured, which carries most of the arm's inertia, else the hub's).
    """
    w = max(1, int(round(0.5 * rate_window / dt)))
    rate = _rate(th, w, dt)
    arm = rate if tip is None else _rate(tip, w, dt)
    out = []
    for s in (1, -1):
        for a, b in _runs(s * rate > 0.005):
            n = b - a
            if n * dt < min_cruise:
                continue
            med = float(np.median(rate[a + n // 4 : b - n // 4]))
            flat = _runs(np.abs(rate[a:b] - med) <= steady * abs(med))
            c, d = max(flat, key=lambda r: r[1] - r[0])
            c, d = a + c + w, a + d - w  # the rate window's half: samples of the plateau only
            if (d - c) * dt < min_cruise:
                continue
            v = float(np.polyfit(t[c:d] - t[c], th[c:d], 1)[0])
            drift = (arm[d] - arm[c]) / ((d - c) * dt)
            out.append((v, float(np.mean(u[c:d])), d - c, drift))
    return out


def _breakaways(th, u, quantum, min_ramp):
    du = np.diff(u)
    ramp = np.zeros(u.size, dtype=bool)
    # an exact ramp: the same nonzero step as the next sample's, pointing away from zero
    same = np.abs(du[1:] - du[:-1]) <= 1e-9 * (np.abs(du[1:]) + 1e-12)
    ramp[1:-1] = same & (du[1:] != 0.0) & (np.sign(du[1:]) == np.sign(u[1:-1]))
    out = []
    for a, b in _runs(ramp):
        if b - a < min_ramp:
            continue
        a = max(a - 1, 0)  # the ramp's first sample
        ref = th[a]
        if quantum > 0.0:  # a reading that flickers between two steps is no motion yet
            tol = 0.5 * quantum
        else:
            head = th[a : a + max(min_ramp // 4, 2)]
            tol = max(4.0 * float(np.std(head - np.median(head))), 1e-9)
        sign = np.sign(u[b - 1])
        x = (th[a : b + 2] - ref) * sign  # (the reading that ended the ramp: the next sample)
        moved = np.flatnonzero(x > tol)
        if moved.size == 0 or moved[0] == 0:
            continue
        k = a + int(moved[0]) - 1  # the last sample still stuck
        out.append((int(sign), float(abs(u[k]))))
    return out


def fit_friction(
    t: np.ndarray,
    theta_c: np.ndarray,
    u: np.ndarray,
    *,
    quantum: float = 0.0,
    theta_t=None,
    rate_window: float = 0.3,
    min_cruise: float = 0.5,
    steady: float = 0.15,
) -> FrictionFit:
    """The hub friction of a friction experiment's recording.

    Parameters
    ----------
    t : ndarray
        Sample times [s] (uniform).
    theta_c : ndarray
        The hub angle of every sample [rad].
    theta_t : ndarray, optional
        The tip angle of every sample [rad] (the arm's speed drift over a cruise; else the
        hub's).
    u : ndarray
        The torque commanded after each sample [N m].
    quantum : float
        The hub encoder's step [rad] (0: none).
    rate_window : float
        The hub rate for the cruises' search: a difference over this long [s].
    min_cruise : float
        The shortest plateau that counts as a cruise [s].
    steady : float
        A plateau's rate stays within this share of the move's median.

    Raises
    ------
    ValueError
        With fewer than three cruises (two each way are needed, at two speeds at least).
    """
    t, th, u = (np.asarray(x, dtype=float) for x in (t, theta_c, u))
    dt = float(np.median(np.diff(t)))
    tip = None if theta_t is None else np.asarray(theta_t, dtype=float)
    cr = _cruises(t, th, u, dt, rate_window, min_cruise, steady, tip)
    if len(cr) < 5 or len({np.sign(c[0]) for c in cr}) < 2:
        raise ValueError(
            f"a friction fit needs five cruises, both ways; found {len(cr)} "
            "(record the friction experiment: excite.waveform friction)"
        )
    v = np.array([c[0] for c in cr])
    y = np.array([c[1] for c in cr])
    acc = np.array([c[3] for c in cr])
    X = np.column_stack([np.sign(v), v, np.ones_like(v), acc])
    coef, *_ = np.linalg.lstsq(X, y, rcond=None)
    res = y - X @ coef
    dof = max(len(y) - X.shape[1], 1)
    s2 = float(res @ res) / dof
    cov = s2 * np.linalg.pinv(X.T @ X)
    se = np.sqrt(np.maximum(np.diag(cov), 0.0))
    br = _breakaways(th, u, quantum, min_ramp=max(20, int(round(0.05 / dt))))
    b_mean = b_se = None
    if br:
        # each way the largest: a link still ringing from the last slip pushes the hub off
        # early (its root moment adds to the torque), never late; the two ways' spread (and
        # the ramp's step at least) as the error
        ways = [max(b for s, b in br if s == w) for w in (1, -1) if any(s == w for s, _ in br)]
        vals = np.array(ways)
        b_mean = float(vals.mean())
        step = float(np.median(np.abs(np.diff(u)))) if u.size > 1 else 0.0
        spread = float(vals.std(ddof=1) / math.sqrt(vals.size)) if vals.size > 1 else 0.0
        b_se = max(spread, step)
    return FrictionFit(
        coulomb=float(coef[0]),
        coulomb_stderr=float(se[0]),
        viscous=float(coef[1]),
        viscous_stderr=float(se[1]),
        offset=float(coef[2]),
        offset_stderr=float(se[2]),
        breakaway=b_mean,
        breakaway_stderr=b_se,
        cruises=[c[:3] for c in cr],
        breakaways=br,
    )

"""Recordings: the torque and both angles, their stamps' gaps, the noise and resolution of a
signal, and a simulated recording of an excitation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flexlink_control.core.errors import FlexlinkError

#: A step between two stamps beyond this many median periods is a gap (lost samples): well
#: beyond a software stamp's jitter, below the two periods of one lost sample.
GAP_STEPS = 1.5
#: ... and the stamps on either side of it stay shifted (medians over this many samples).
GAP_WINDOW = 8


class IdentificationError(FlexlinkError):
    """A recording that cannot give the model (too short, not excited, saturated, malformed)."""


@dataclass(frozen=True)
class Gaps:
    """The gaps of a recording's stamps: steps beyond :data:`GAP_STEPS` median periods."""

    #: index k of each gap (between sample k and k + 1)
    at: np.ndarray
    #: samples missing in each gap (the step over the median period, less one)
    missing: np.ndarray
    #: the median period [s]
    period: float
    #: the longest stretch without a gap: (first, last) sample index
    longest: tuple[int, int]

    @property
    def count(self) -> int:
        """How many gaps."""
        return int(self.at.size)


def white_noise_std(r: np.ndarray) -> float:
    """The std of the white part of a residual: its second difference's std / sqrt(6) (white
    noise of std s gives 6 s^2; a smooth misfit of amplitude a at f Hz only (2 pi f dt)^2 a).

    Parameters
    ----------
    r : numpy.ndarray
        The residual, one sample per period.
    """
    r = np.asarray(r, dtype=float)
    if r.size < 3:
        return float(np.std(r))
    d2 = r[2:] - 2.0 * r[1:-1] + r[:-2]
    return float(np.std(d2) / math.sqrt(6.0))


def quantum(y: np.ndarray) -> float:
    """The step of a quantised signal (an encoder's resolution) [its unit], 0 when it is not
    quantised: the smallest nonzero change between samples, when every change is a whole
    multiple of it (within 1 %) and it is not tiny against the signal's range.

    Parameters
    ----------
    y : numpy.ndarray
        The signal.
    """
    d = np.abs(np.diff(np.asarray(y, dtype=float)))
    nz = d[d > 0.0]
    if nz.size < 10:
        return 0.0
    q = float(np.min(nz))
    span = float(np.ptp(y))
    if not (q > 1e-9 * max(span, 1e-300) and span / q < 1e7):
        return 0.0
    k = nz / q
    if np.max(np.abs(k - np.rint(k))) > 0.01:
        return 0.0
    return q


def find_gaps(t: np.ndarray) -> Gaps:
    """The gaps of increasing stamps ``t`` [s] (:class:`Gaps`).

    Parameters
    ----------
    t : numpy.ndarray
        The stamps [s], increasing.
    """
    t = np.asarray(t, dtype=float)
    d = np.diff(t)
    med = float(np.median(d)) if d.size else 0.0
    cand = np.flatnonzero(d > GAP_STEPS * med) if med > 0 else np.zeros(0, dtype=int)
    # a long step is a gap when the stamps stay shifted after it: software stamps that jitter
    # (one late sample) make a long step and a short one, lost samples a lasting shift by a
    # period each (the medians of the offsets from k T over GAP_WINDOW samples either side)
    off = t - med * np.arange(t.size)
    at, missing = [], []
    for k in cand:
        before = np.median(off[max(0, k + 1 - GAP_WINDOW) : k + 1])
        after = np.median(off[k + 1 : k + 1 + GAP_WINDOW])
        n = int(np.rint((after - before) / med))
        if n >= 1:
            at.append(int(k))
            missing.append(n)
    at, missing = np.asarray(at, dtype=int), np.asarray(missing, dtype=int)
    edges = np.concatenate([[-1], at, [t.size - 1]])
    runs = np.diff(edges)
    i = int(np.argmax(runs))
    return Gaps(at, missing, med, (int(edges[i] + 1), int(edges[i + 1])))


def describe_gaps(t: np.ndarray, gaps: Gaps) -> str:
    """One line on a recording's gaps: how many, the samples missing, the largest and where,
    the longest stretch without one.

    Parameters
    ----------
    t : numpy.ndarray
        The stamps [s] from the first sample.
    gaps : Gaps
        Its gaps (:func:`find_gaps`).
    """
    k = int(np.argmax(gaps.missing))
    a, b = gaps.longest
    first = ", ".join(f"{t[i]:.3f} s" for i in gaps.at[:3]) + (", ..." if gaps.count > 3 else "")
    return (
        f"{gaps.count} gap(s) in the stamps, {int(gaps.missing.sum())} samples missing "
        f"({100 * gaps.missing.sum() / (t.size + gaps.missing.sum()):.2g} %; the largest "
        f"{(gaps.missing[k] + 1) * gaps.period * 1e3:.4g} ms at t = {t[gaps.at[k]]:.3f} s; at "
        f"{first}); the longest stretch without one: t = {t[a]:.3f}..{t[b]:.3f} s "
        f"({b - a + 1} samples)"
    )


@dataclass(frozen=True)
class Recording:
    """Uniformly sampled torque and angles (SI units).

    ``u[k]`` is the torque applied over ``[t[k], t[k+1])``; ``theta_c[k]``, ``theta_t[k]`` are
    measured at ``t[k]`` (so ``theta[k+1]`` is the first to feel ``u[k]``).
    """

    t: np.ndarray
    u: np.ndarray
    theta_c: np.ndarray
    theta_t: np.ndarray
    source: str = ""
    #: the samples are uniform and only the stamps jitter (a driver that samples on its own
    #: clock and stamps in software): the stamps' least-squares line replaces them
    uniform: bool = False
    #: standard error of the period (s) that replaced the stamps (uniform), 0 when the stamps
    #: are taken as they are; identify adds it to the model's standard errors
    dt_stderr: float = 0.0
    #: what the recorder said of its losses (", the recorder lost 12 of ..."), for the refusal
    #: of a recording with gaps
    losses: str = ""

    def __post_init__(self) -> None:
        """Check the recording (IdentificationError)."""
        arrays = {}
        for name in ("t", "u", "theta_c", "theta_t"):
            a = np.asarray(getattr(self, name), dtype=float).ravel()
            if not np.all(np.isfinite(a)):
                bad = int(np.flatnonzero(~np.isfinite(a))[0])
                raise IdentificationError(f"{self._where()}{name} is not finite at sample {bad}")
            arrays[name] = a
            object.__setattr__(self, name, a)
        sizes = {k: v.size for k, v in arrays.items()}
        if len(set(sizes.values())) != 1:
            raise IdentificationError(f"{self._where()}columns differ in length: {sizes}")
        t = arrays["t"]
        if t.size < 3:
            raise IdentificationError(f"{self._where()}holds {t.size} samples; at least 3 needed")
        d = np.diff(t)
        if np.any(d <= 0.0):
            k = int(np.flatnonzero(d <= 0.0)[0])
            raise IdentificationError(
                f"{self._where()}stamps do not increase at sample {k + 1} "
                f"(t = {t[k]:.6f} then {t[k + 1]:.6f} s)"
            )
        med = float(np.median(d))
        gaps = find_gaps(t)
        if gaps.count:
            a, b = gaps.longest
            raise IdentificationError(
                f"{self._where()}{describe_gaps(t - t[0], gaps)}: samples were lost"
                f"{self.losses}; a fit across a gap is wrong (uniform or not): record again, "
                f"or identify the stretch without one (--span {t[a] - t[0]:.3f}:"
                f"{t[b] - t[0]:.3f})"
            )
        if self.uniform:
            # the period as the slope of the stamps against the sample index (unbiased for
            # stamps that jitter about the samples; the median step is not, for skewed jitter)
            k = np.arange(t.size, dtype=float)
            kc = k - k.mean()
            T = float(np.dot(kc, t - t.mean()) / np.dot(kc, kc))
            a = float(t.mean() - T * k.mean())
            res = t - (a + T * k)
            se = math.sqrt(float(np.dot(res, res)) / max(t.size - 2, 1) / float(np.dot(kc, kc)))
            object.__setattr__(self, "t", a + T * k)
            object.__setattr__(self, "dt_stderr", se)
            return
        dev = np.abs(d - med) / med
        if np.max(dev) > 0.01:
            k = int(np.argmax(dev))
            raise IdentificationError(
                f"{self._where()}is not uniformly sampled: step {d[k] * 1e3:.4g} ms at sample "
                f"{k + 1} against the median {med * 1e3:.4g} ms "
                f"({np.mean(dev > 0.01) * 100:.3g} % "
                "of the steps off by more than 1 %): resample it, or, if the arm was sampled on a "
                "steady clock and only the stamps jitter, pass --uniform"
            )

    def _where(self) -> str:
        return f"{self.source}: " if self.source else ""

    @property
    def dt(self) -> float:
        """The sample period [s]."""
        return float((self.t[-1] - self.t[0]) / (self.t.size - 1))

    @property
    def duration(self) -> float:
        """The recording's length [s]."""
        return float(self.t[-1] - self.t[0])

    @property
    def samples(self) -> int:
        """Number of samples."""
        return int(self.t.size)


def record_excitation(law, plant, *, source: str = "simulated"):
    """Run an excitation law (:class:`~flexlink_control.core.laws.excitation.Excitation`) on
    ``plant`` from its current state until the law's sequence ends; returns the
    :class:`Recording` (the torque applied, both measured angles): a simulated recording to
    identify.

    Parameters
    ----------
    law : Excitation
        The excitation law, at the start of its sequence.
    plant : Plant
        The plant, from its present state.
    source : str
        What the recording says it came from.
    """
    n = int(round(law.cfg.total / plant.dt))
    t = np.arange(n) * plant.dt
    u = np.empty(n)
    y = np.empty((n, 2))
    for k in range(n):
        yc, yt = plant.measure()
        y[k] = yc, yt
        u[k] = plant.step(law.step(yc, yt).u_applied)
    return Recording(t, u, y[:, 0], y[:, 1], source=source)

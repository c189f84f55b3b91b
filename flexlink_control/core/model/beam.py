"""The deflected link as points in the plane of rotation, for markers and animations.

A point at arc length s of a link at rigid angle theta with transverse deflection w(s) is

    x = s cos(theta) - w(s) sin(theta),   y = s sin(theta) + w(s) cos(theta),

with w(s, t) = sum_i phi_i(s) p_i(t). The mode shapes phi_i(s) are the model's own for the
``physics`` source. The ``table`` source (the paper's Table 1) gives only each shape's slope at the
hub phi_i'(0) and its value at the tip phi_i(l), which no consistent shape has; there each shape is
the cubic with those two values and a moment-free tip (phi_i''(l) = 0):

    phi(s) = a s + b s^2 + c s^3,  a = phi'(0),  c = (a l - phi(l)) / (2 l^3),  b = -3 c l,

so the drawn link leaves the hub at the measured hub angle theta_c and ends exactly at the model's
tip deflection w(l) = sum_i phi_i(l) p_i. The cubic is linear in (phi'(0), phi(l)): the link of
a state is the same cubic with a = theta_c - theta and phi(l) = w(l), which is what
:func:`cubic_points` draws from a recording's ground truth. From measurements alone (theta_c,
theta_t) the link is drawn as a cantilever in the frame of theta_c: a = 0, w(l) = l tan(theta_t -
theta_c).
"""

from __future__ import annotations

import math

import numpy as np

from flexlink_control.core.model import ModalData, mode_shape

__all__ = ["BeamShape", "cubic_points", "measured_points"]


def _cubic(a: np.ndarray, wl: np.ndarray, s: np.ndarray, length: float) -> np.ndarray:
    """Cubic(s) per column: slope a at 0, value wl at length, zero curvature at length."""
    c = (a * length - wl) / (2.0 * length**3)
    b = -3.0 * c * length
    s = s[:, None]
    return a * s + b * s**2 + c * s**3


class BeamShape:
    """Deflection per modal coordinate at ``points`` arc lengths 0..l (the hub and the tip
    included).

    Parameters
    ----------
    modal : ModalData
        The modes (their shapes exact for a physics model, cubic otherwise).
    points : int
        Points along the link (>= 2).
    """

    def __init__(self, modal: ModalData, points: int = 41) -> None:
        if points < 2:
            raise ValueError(f"a beam needs at least 2 points; got {points}")
        self.length = float(modal.length)
        self.s = np.linspace(0.0, self.length, int(points))
        self.exact = modal.source == "physics" and modal.coeffs is not None
        if self.exact:
            W = np.column_stack([mode_shape(modal, i, self.s) for i in range(modal.nmodes)])
        else:
            W = _cubic(
                np.asarray(modal.phi_prime_0, float),
                np.asarray(modal.phi_tip, float),
                self.s,
                self.length,
            )
        # The ends exactly: w(0) = 0 at the clamped hub, w(l) = sum phi_i(l) p_i at the tip (the
        # ground truth's tip_deflection), not their rounding through the shape functions.
        W[0] = 0.0
        W[-1] = np.asarray(modal.phi_tip, dtype=float)
        self.W = W  # (points, modes): w(s_j) = W[j] @ p
        self.source = "model mode shapes" if self.exact else "cubic approximation"

    def xy(self, theta: float, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """x, y [m] of the points for rigid angle theta and modal coordinates p.

        Parameters
        ----------
        theta : float
            The rigid angle [rad].
        p : ndarray
            The modal coordinates.
        """
        w = self.W @ np.asarray(p, dtype=float)
        c, sn = math.cos(theta), math.sin(theta)
        return self.s * c - w * sn, self.s * sn + w * c


def cubic_points(
    theta: float, theta_c: float, tip_deflection: float, length: float, points: int = 41
) -> tuple[np.ndarray, np.ndarray]:
    """x, y of the cubic link from a state's ground truth (module docstring).

    Parameters
    ----------
    theta : float
        The rigid angle [rad].
    theta_c : float
        The hub angle [rad] (the link's slope at the hub).
    tip_deflection : float
        The tip's deflection w(l) [m].
    length : float
        The link's length [m].
    points : int
        Points along the link.
    """
    s = np.linspace(0.0, length, points)
    w = _cubic(np.array([theta_c - theta]), np.array([tip_deflection]), s, length)[:, 0]
    c, sn = math.cos(theta), math.sin(theta)
    return s * c - w * sn, s * sn + w * c


def measured_points(
    theta_c: float, theta_t: float, length: float, points: int = 41
) -> tuple[np.ndarray, np.ndarray]:
    """x, y of a cantilever in the frame of theta_c whose tip is seen at theta_t.

    Parameters
    ----------
    theta_c, theta_t : float
        The measured hub and tip angles [rad].
    length : float
        The link's length [m].
    points : int
        Points along the link.
    """
    return cubic_points(theta_c, theta_c, length * (theta_t - theta_c), length, points)

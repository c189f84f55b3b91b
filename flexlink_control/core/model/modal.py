"""Modal data: the link's physical parameters, its modes (from the physics or a table) and what
its tip channel measures.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from flexlink_control.core.errors import ModelError
from flexlink_control.core.model.actuator import TORQUE, Actuator
from flexlink_control.core.validation import check_finite_array, check_nonnegative, check_positive

#: What the model's second output can measure (``ModalData.tip_sensor``; a deflection sensor's
#: alpha is read as the tip angle theta_c + alpha, so it is ``angle`` here).
TIP_SENSORS = ("angle", "root_strain", "tip_acceleration")


@dataclass(frozen=True)
class PhysicalParams:
    """Physical parameters of the link (SI units).

    Parameters
    ----------
    rho : float
        Linear mass density [kg/m], > 0.
    length : float
        Link length l [m], > 0.
    EI : float
        Flexural rigidity [N m^2], > 0.
    J0 : float
        Hub inertia [kg m^2], >= 0 (``inf`` gives a clamped root).
    m_p : float
        Payload mass [kg], >= 0.
    J_p : float
        Payload inertia [kg m^2], >= 0.
    zeta : float
        Modal damping ratio [-], >= 0.
    """

    rho: float
    length: float
    EI: float
    J0: float = 0.0
    m_p: float = 0.0
    J_p: float = 0.0
    zeta: float = 0.0

    def __post_init__(self) -> None:
        """Check the modal data (ModelError)."""
        check_positive("rho", self.rho)
        check_positive("length", self.length)
        check_positive("EI", self.EI)
        check_nonnegative("J0", self.J0, allow_inf=True)
        check_nonnegative("m_p", self.m_p)
        check_nonnegative("J_p", self.J_p)
        check_nonnegative("zeta", self.zeta)

    @property
    def total_inertia(self) -> float:
        """J = J0 + rho l^3 / 3 + J_p + m_p l^2 (the paper's eq. 1b)."""
        return self.J0 + self.rho * self.length**3 / 3.0 + self.J_p + self.m_p * self.length**2


@dataclass(frozen=True)
class ModalData:
    """Modal description used by the state-space model.

    Attributes
    ----------
    omega : ndarray, shape (n,)
        Natural frequencies [rad/s], increasing.
    phi_prime_0 : ndarray, shape (n,)
        Mode-shape slopes at the hub phi_i'(0) [1/(m sqrt(kg))].
    phi_tip : ndarray, shape (n,)
        Mode-shape values at the tip phi_i(l).
    J : float
        Total inertia [kg m^2].
    length : float
        Link length [m] (the tip angle is theta + sum phi_i(l) p_i / l).
    zeta : float or ndarray, shape (n,)
        Modal damping ratio: one for every mode, or one per mode.
    beta : ndarray or None
        Spatial frequencies [1/m] when computed from physics.
    source : str
        ``"physics"`` or ``"table"``.
    actuator : Actuator
        What the command drives (:mod:`flexlink_control.core.model.actuator`): the hub torque, or
        a DC motor's voltage (its gain and back-EMF damping enter :func:`state_space`).
    tip_sensor : {"angle", "root_strain", "tip_acceleration"}
        What the model's second output measures: the tip angle, a strain gauge at the root
        (:func:`root_strain_row`), or a tip accelerometer's tangential acceleration l theta_t''
        [m/s^2] (with the command's feedthrough, :attr:`StateSpace.feedthrough`);
        :attr:`StateSpace.tip_row` is the tip angle either way.
    """

    omega: np.ndarray
    phi_prime_0: np.ndarray
    phi_tip: np.ndarray
    J: float
    length: float
    zeta: float | np.ndarray
    beta: np.ndarray | None = None
    source: str = "table"
    coeffs: np.ndarray | None = field(default=None, repr=False)
    actuator: Actuator = TORQUE
    tip_sensor: str = "angle"

    @property
    def nmodes(self) -> int:
        """Number of flexible modes."""
        return int(self.omega.size)

    @property
    def J_command(self) -> float:
        """J / b: the rigid inertia per command unit (J for a torque actuator), so that the
        rigid time-optimal move of ``theta`` at the limit ``u_max`` takes 2 sqrt(theta
        J_command / u_max) (a DC motor's back-EMF only lengthens it).
        """
        return self.J / self.actuator.gain

    def truncated(self, n: int) -> "ModalData":
        """The first ``n`` modes.

        Parameters
        ----------
        n : int
            Modes kept (1..nmodes).
        """
        if not 1 <= n <= self.nmodes:
            raise ModelError(
                f"number of modes must be between 1 and {self.nmodes} for this modal source; got "
                f"{n}"
            )
        return ModalData(
            omega=self.omega[:n].copy(),
            phi_prime_0=self.phi_prime_0[:n].copy(),
            phi_tip=self.phi_tip[:n].copy(),
            J=self.J,
            length=self.length,
            zeta=self.zeta[:n].copy() if np.ndim(self.zeta) else self.zeta,
            beta=None if self.beta is None else self.beta[:n].copy(),
            source=self.source,
            coeffs=None if self.coeffs is None else self.coeffs[:n].copy(),
            actuator=self.actuator,
            tip_sensor=self.tip_sensor,
        )

    def with_frequency_scale(self, scale: float) -> "ModalData":
        """A copy with every omega multiplied by ``scale`` (robustness studies).

        Parameters
        ----------
        scale : float
            The factor (> 0).
        """
        check_positive("frequency scale", scale)
        return ModalData(
            omega=self.omega * scale,
            phi_prime_0=self.phi_prime_0.copy(),
            phi_tip=self.phi_tip.copy(),
            J=self.J,
            length=self.length,
            zeta=self.zeta,
            beta=self.beta,
            source=self.source,
            actuator=self.actuator,
            tip_sensor=self.tip_sensor,
        )


def modal_from_table(
    omega: Sequence[float],
    phi_prime_0: Sequence[float],
    phi_tip: Sequence[float],
    *,
    J: float,
    length: float,
    zeta: float,
) -> ModalData:
    """Modal data given as a table (for instance the paper's Table 1).

    Parameters
    ----------
    omega : sequence of float
        The modes' frequencies [rad/s].
    phi_prime_0 : sequence of float
        The mode shapes' slopes at the hub.
    phi_tip : sequence of float
        The mode shapes' values at the tip [m].
    J : float
        The arm's inertia about the hub [kg m^2].
    length : float
        The link's length [m].
    zeta : float
        The modes' damping ratio (one for all).
    """
    om = check_finite_array("omega", omega, ndim=1)
    d0 = check_finite_array("phi_prime_0", phi_prime_0, ndim=1)
    pl = check_finite_array("phi_tip", phi_tip, ndim=1)
    if om.size < 1:
        raise ModelError("omega must hold at least one natural frequency")
    if not (om.size == d0.size == pl.size):
        raise ModelError(
            f"omega, phi_prime_0 and phi_tip must have the same length; got {om.size}, {d0.size} "
            f"and {pl.size}"
        )
    if np.any(om <= 0.0):
        raise ModelError(f"omega must be positive; got {om.tolist()}")
    check_positive("J", J)
    check_positive("length", length)
    check_nonnegative("zeta", zeta)
    return ModalData(
        omega=om, phi_prime_0=d0, phi_tip=pl, J=float(J), length=float(length), zeta=float(zeta)
    )


def tip_sensor(tip_signal: str) -> str:
    """The model's tip output for a node's ``tip_signal``: itself when the model measures it
    (:data:`TIP_SENSORS`), else the tip angle (a deflection is read as theta_c + alpha).

    Parameters
    ----------
    tip_signal : str
        A node's joints.tip_signal.
    """
    return tip_signal if tip_signal in TIP_SENSORS else "angle"


def root_strain_row(m: "ModalData") -> np.ndarray:
    """The tip channel of a strain gauge at the root, per modal coordinate: s = sum_i c_i p_i.

    The strain at the hub is proportional to the curvature w''(0) = sum_i phi_i''(0) p_i, and the
    hub's boundary condition EI phi_i''(0) = -J0 omega_i^2 phi_i'(0) gives c_i proportional to
    omega_i^2 phi_i'(0) for any modal source. The gain calibrates the gauge to an angle, as
    Quanser calibrates its strain gauge: the first mode reads as its deflection alpha = theta_t -
    theta_c (c_1 = phi_1(l) / l - phi_1'(0)); a higher mode, with more curvature at the root per
    unit deflection, reads larger than its alpha.

    Parameters
    ----------
    m : ModalData
        The modes.
    """
    w2d = m.omega**2 * m.phi_prime_0
    alpha_1 = m.phi_tip[0] / m.length - m.phi_prime_0[0]
    return w2d * (alpha_1 / w2d[0])

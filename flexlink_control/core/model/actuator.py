"""What the command drives: a hub torque, or a geared DC motor driven by a voltage.

A torque actuator applies the command itself [N m]. A DC motor behind gears (the Quanser
SRV02 of the rotary flexible link, a hobby servo with its controller bypassed) takes a voltage
V; with the armature inductance neglected (its electrical time constant, 0.07 ms on the SRV02,
is far below a 1 ms period) the torque at the load is

    tau = eta_g eta_m K_g k_t (V - K_g k_m theta_c') / R_m = b V - d theta_c'

so the motor is a gain ``b`` [N m/V] and a viscous hub damping ``d`` [N m s/rad] (the back-EMF,
plus the servo's own viscous damping B_eq when it is known).
Both enter the model (:func:`flexlink_control.core.model.state_space`): the observer, the sliding
surface, the planner and the checks of ``flexlink design`` then work in volts. An amplifier's
current limit clips the voltage to ``K_g k_m theta_c' +- i_max R_m``; it is simulated by the
plant only (the design keeps the voltage limit).

Nothing in this module imports ROS.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from flexlink_control.core.errors import ConfigError

__all__ = ["Actuator", "TORQUE", "ACTUATOR_TYPES"]

#: The actuator models (``actuator.type``).
ACTUATOR_TYPES = ("torque", "dc_motor")
#: The ``actuator.*`` parameters and the :class:`Actuator` fields they set.
PARAM_FIELDS = {
    "actuator.type": "kind",
    "actuator.resistance": "resistance",
    "actuator.torque_constant": "torque_constant",
    "actuator.back_emf_constant": "back_emf_constant",
    "actuator.gear_ratio": "gear_ratio",
    "actuator.motor_efficiency": "motor_efficiency",
    "actuator.gear_efficiency": "gear_efficiency",
    "actuator.current_limit": "current_limit",
    "actuator.viscous": "viscous",
}


@dataclass(frozen=True)
class Actuator:
    """The actuator of the hub (SI units).

    Parameters
    ----------
    kind : {"torque", "dc_motor"}
        ``torque``: the command is the hub torque. ``dc_motor``: the command is the motor
        voltage, and the fields below describe the motor.
    resistance : float
        Armature resistance R_m [Ohm], > 0 for a motor.
    torque_constant : float
        Current-torque constant k_t [N m/A], > 0 for a motor.
    back_emf_constant : float
        Back-EMF constant k_m [V s/rad], >= 0.
    gear_ratio : float
        Total gear ratio K_g (motor turns per hub turn), > 0.
    motor_efficiency, gear_efficiency : float
        eta_m, eta_g in (0, 1].
    current_limit : float
        The amplifier's current limit [A]; 0 for none.
    viscous : float
        The actuator's own viscous damping at the hub [N m s/rad] (a servo's B_eq: bearings
        and gears), known to the design; >= 0, for either kind.
    """

    kind: str = "torque"
    resistance: float = 0.0
    torque_constant: float = 0.0
    back_emf_constant: float = 0.0
    gear_ratio: float = 1.0
    motor_efficiency: float = 1.0
    gear_efficiency: float = 1.0
    current_limit: float = 0.0
    viscous: float = 0.0

    def __post_init__(self) -> None:
        """Check the actuator's parameters (ConfigError)."""
        if self.kind not in ACTUATOR_TYPES:
            raise ConfigError(
                f"actuator.type must be one of {', '.join(ACTUATOR_TYPES)}; got {self.kind!r}"
            )
        for name in (
            "resistance",
            "torque_constant",
            "back_emf_constant",
            "current_limit",
            "viscous",
        ):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ConfigError(f"actuator.{name} must be finite and >= 0; got {v!r}")
        if not self.motor:
            return
        for name in ("resistance", "torque_constant", "gear_ratio"):
            if not getattr(self, name) > 0.0:
                raise ConfigError(
                    f"actuator.{name} must be > 0 for a dc_motor actuator; got "
                    f"{getattr(self, name)!r}"
                )
        for name in ("motor_efficiency", "gear_efficiency"):
            v = getattr(self, name)
            if not 0.0 < v <= 1.0:
                raise ConfigError(f"actuator.{name} must be in (0, 1]; got {v!r}")

    @classmethod
    def from_params(cls, p) -> "Actuator":
        """From flat ``actuator.*`` parameters (every one present).

        Parameters
        ----------
        p : mapping
            Flat parameters holding every actuator.* name.
        """
        return cls(**{f: p[name] for name, f in PARAM_FIELDS.items()})

    def params(self) -> dict:
        """The flat ``actuator.*`` parameters (every one: a fragment replaces a motor whole)."""
        return {name: getattr(self, f) for name, f in PARAM_FIELDS.items()}

    @property
    def motor(self) -> bool:
        """True for a voltage-driven DC motor."""
        return self.kind == "dc_motor"

    @property
    def unit(self) -> str:
        """The command's unit."""
        return "V" if self.motor else "N m"

    @property
    def gain(self) -> float:
        """b: torque at the hub per command unit (1, or eta_g eta_m K_g k_t / R_m [N m/V])."""
        if not self.motor:
            return 1.0
        return (
            self.gear_efficiency
            * self.motor_efficiency
            * self.gear_ratio
            * self.torque_constant
            / self.resistance
        )

    @property
    def back_emf(self) -> float:
        """K_g k_m: the motor's voltage per rad/s of the hub [V s/rad] (0 for a torque)."""
        return self.gear_ratio * self.back_emf_constant if self.motor else 0.0

    @property
    def damping(self) -> float:
        """The damping d = b K_g k_m + B_eq: the back-EMF's and the actuator's own viscous hub
        damping [N m s/rad] (B_eq alone for a torque).
        """
        return self.gain * self.back_emf + self.viscous

    def command_bounds(self, u_max: float, hub_rate: float) -> tuple[float, float]:
        """The commands the actuator passes at the hub rate ``hub_rate``: |u| <= u_max and,
        with a current limit, |V - K_g k_m theta_c'| <= i_max R_m.

        Parameters
        ----------
        u_max : float
            The command limit (V for a motor, N m for a torque).
        hub_rate : float
            The hub's angular velocity theta_c' [rad/s].
        """
        lo, hi = -u_max, u_max
        if self.motor and self.current_limit > 0.0:
            emf, room = self.back_emf * hub_rate, self.current_limit * self.resistance
            lo, hi = max(lo, emf - room), min(hi, emf + room)
            if lo > hi:  # driven beyond its no-load speed: the limit nearest the back-EMF
                lo = hi = u_max if emf > 0.0 else -u_max
        return lo, hi

    def current(self, u: float, hub_rate: float) -> float:
        """The armature current [A] at voltage ``u`` and hub rate ``hub_rate`` (a motor).

        Parameters
        ----------
        u : float
            The voltage [V].
        hub_rate : float
            The hub's angular velocity theta_c' [rad/s].
        """
        if not self.motor:
            raise ConfigError("a torque actuator has no armature current")
        return (u - self.back_emf * hub_rate) / self.resistance


#: The default: the command is the hub torque.
TORQUE = Actuator()

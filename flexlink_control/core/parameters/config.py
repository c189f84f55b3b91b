"""Typed configurations: the flat, validated parameters of a node turned into frozen dataclasses.

A parameters file (or a node's declared parameters) is a flat ``{dotted.name: value}`` dict.
It is validated once, at the edge, against the schema (:mod:`.schema`: type, range, choices,
length) and then becomes one of these configs, which the builders (:mod:`.assembly`,
:mod:`.loader`), :class:`~flexlink_control.core.guards.safety.SafeLoop` and the plant take.
Nothing below the edge sees a dict of parameters.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Mapping

import numpy as np

from flexlink_control.core.errors import ConfigError
from flexlink_control.core.guards.monitor import MonitorConfig
from flexlink_control.core.guards.safety import SafetyConfig
from flexlink_control.core.model import (
    ModalData,
    PhysicalParams,
    compute_modes,
    modal_from_table,
    tip_sensor,
)
from flexlink_control.core.model.actuator import Actuator
from flexlink_control.core.parameters.schema import (
    FO_SMC_NODE_PARAMS,
    FO_SMC_PARAMS,
    PLANT_NODE_PARAMS,
    PLANT_PARAMS,
)
from flexlink_control.core.params import (
    merge_defaults,
    section,
    strip_node_params,
    unknown_parameter,
)

__all__ = [
    "ModelConfig",
    "SurfaceConfig",
    "ObserverConfig",
    "ControlConfig",
    "ReferenceConfig",
    "VerifyConfig",
    "JointsConfig",
    "ControllerConfig",
    "PlantConfig",
    "TimingFaults",
    "RtConfig",
    "safety_config",
]


def _tuple(v) -> tuple:
    return tuple(v)


def _validated(schema, node_schema, params: Mapping, strict: bool) -> dict:
    """``params`` without the node-only names, checked against ``schema``, defaults filled in;
    an unknown name is matched against both schemas for the "did you mean".
    """
    given = strip_node_params(dict(params), node_schema)
    if strict:
        known = {s.name for s in schema} | {s.name for s in node_schema}
        for name in given:
            if name not in known:
                raise unknown_parameter(name, known)
    return merge_defaults(schema, given, strict=strict)


@dataclass(frozen=True)
class ModelConfig:
    """``model.*``: where the modal data come from (a table, or the physics of the link)."""

    source: str
    omega: tuple[float, ...]
    phi_prime_0: tuple[float, ...]
    phi_tip: tuple[float, ...]
    J: float
    rho: float
    length: float
    EI: float
    J0: float
    m_p: float
    J_p: float
    zeta: float | tuple[float, ...]  # one for every mode, or one per mode
    actuator: Actuator = Actuator()
    tip_sensor: str = "angle"  # root_strain: the model's tip output is a root strain

    @classmethod
    def from_params(cls, p: Mapping) -> "ModelConfig":
        """The model section of a validated parameter dict.

        Parameters
        ----------
        p : mapping
            Validated flat parameters (every name of the section present).
        """
        return section(
            cls,
            p,
            "model.",
            actuator=Actuator.from_params(p),
            # the tip channel (fo_smc: joints.tip_signal, plant_sim: tip_signal): a root strain
            # changes the model's output; angle and deflection do not (theta_c + alpha)
            tip_sensor=tip_sensor(p.get("joints.tip_signal", p.get("tip_signal", "angle"))),
        )

    @property
    def physical(self) -> PhysicalParams:
        """The physical parameters (model.source: physical)."""
        return PhysicalParams(
            rho=self.rho,
            length=self.length,
            EI=self.EI,
            J0=self.J0,
            m_p=self.m_p,
            J_p=self.J_p,
            zeta=0.0 if isinstance(self.zeta, tuple) else self.zeta,
        )

    def modal(self, nmodes: int) -> ModalData:
        """Modal data with at least ``nmodes`` modes.

        Parameters
        ----------
        nmodes : int
            Modes wanted (>= 1).
        """
        if isinstance(nmodes, bool) or not isinstance(nmodes, int) or nmodes < 1:
            raise ConfigError(f"number of modes must be an integer >= 1; got {nmodes!r}")
        phys = self.physical
        if isinstance(self.zeta, tuple) and len(self.zeta) < nmodes:
            raise ConfigError(
                f"model.zeta lists {len(self.zeta)} damping ratios but {nmodes} modes are needed "
                "(give one value for all modes, or one per mode)"
            )
        if self.source == "physics":
            md = compute_modes(phys, nmodes)
        else:
            J = self.J or phys.total_inertia
            md = modal_from_table(
                self.omega, self.phi_prime_0, self.phi_tip, J=J, length=phys.length, zeta=phys.zeta
            )
            if md.nmodes < nmodes:
                raise ConfigError(f"model.omega lists {md.nmodes} modes but {nmodes} are needed")
            md = md.truncated(nmodes)
        if isinstance(self.zeta, tuple):
            md = replace(md, zeta=np.asarray(self.zeta[: md.nmodes], dtype=float))
        if self.actuator != Actuator():
            md = replace(md, actuator=self.actuator)
        return replace(md, tip_sensor=self.tip_sensor) if self.tip_sensor != "angle" else md


@dataclass(frozen=True)
class SurfaceConfig:
    """``surface.*``: the sliding surface, given (Gamma) or placed (poles), and k1, k2."""

    mode: str
    gamma: tuple[float, ...]
    poles: tuple[complex, ...]
    k1: float
    k2: float
    auto_speed: float = 4.0
    auto_move: float = math.pi / 8

    @classmethod
    def from_params(cls, p: Mapping) -> "SurfaceConfig":
        """The surface section of a validated parameter dict.

        Parameters
        ----------
        p : mapping
            Validated flat parameters (every name of the section present).
        """
        pr, pi = p["surface.poles_real"], p["surface.poles_imag"]
        if len(pr) != len(pi):
            raise ConfigError(
                f"surface.poles_real ({len(pr)} values) and surface.poles_imag ({len(pi)} "
                "values) must have the same length"
            )
        return section(
            cls, p, "surface.", poles=tuple(complex(a, b) for a, b in zip(pr, pi, strict=True))
        )


@dataclass(frozen=True)
class ObserverConfig:
    """``observer.*``: the free parameters N, L (and optionally G, D, H, T) and their domain."""

    time_domain: str
    order: int
    disturbance: bool
    N: tuple[float, ...]
    L: tuple[float, ...]
    G: tuple[float, ...]
    D: tuple[float, ...]
    H: tuple[float, ...]
    T: tuple[float, ...]

    @classmethod
    def from_params(cls, p: Mapping) -> "ObserverConfig":
        """The observer section of a validated parameter dict.

        Parameters
        ----------
        p : mapping
            Validated flat parameters (every name of the section present).
        """
        return section(cls, p, "observer.")

    @property
    def explicit(self) -> bool:
        """G, D, H and T are given (not computed from N and L)."""
        given = [bool(getattr(self, k)) for k in "GDHT"]
        if any(given) and not all(given):
            raise ConfigError(
                "observer.G, observer.D, observer.H and observer.T must be given together (or "
                "all left empty)"
            )
        return all(given)


@dataclass(frozen=True)
class ControlConfig:
    """``control.*``: saturation, boundary layer, rate limit (``inf``: none)."""

    u_max: float
    boundary_layer: float
    rate_limit: float
    delay_periods: int = -1  # -1: auto (the node's clock decides; 0 offline)
    dither_amplitude: float = 0.0
    dither_frequency: float = 100.0
    friction_compensation: float = 0.0

    @classmethod
    def from_params(cls, p: Mapping) -> "ControlConfig":
        """The control section of a validated parameter dict.

        Parameters
        ----------
        p : mapping
            Validated flat parameters (every name of the section present).
        """
        rl = p["control.rate_limit"]
        return section(cls, p, "control.", rate_limit=rl if rl > 0.0 else float("inf"))


@dataclass(frozen=True)
class ReferenceConfig:
    """``reference.*``; mode ``topic`` means the node takes theta_d from a topic."""

    mode: str
    target: float
    initial: float
    step_time: float
    rate: float
    feedforward: str = "rigid"
    plan_file: str = ""
    plan_margin: float = 0.2
    replan: bool = False
    replan_identify: float = 0.2
    replan_handover: float = 0.3

    @classmethod
    def from_params(cls, p: Mapping) -> "ReferenceConfig":
        """The reference section of a validated parameter dict.

        Parameters
        ----------
        p : mapping
            Validated flat parameters (every name of the section present).
        """
        return section(cls, p, "reference.")


@dataclass(frozen=True)
class VerifyConfig:
    """``verify.*``: the truth model the closed loop is checked against when a design loads."""

    truth_modes: int
    require_truth_stable: bool
    require_delay_stable: bool = True
    require_friction_stable: bool = False
    #: the sensors' noise std (hub, tip channel) the design is judged at; (0, 0): ideal
    sensor_noise: tuple[float, float] = (0.0, 0.0)

    @property
    def noisy_sensors(self) -> bool:
        """Whether verify.sensor_noise declares noise on either channel."""
        return any(s > 0.0 for s in self.sensor_noise)


@dataclass(frozen=True)
class JointsConfig:
    """Joint names and what the tip joint carries (joints.*)."""

    hub: str
    tip: str
    command: tuple[str, ...]
    tip_signal: str = "angle"  # or "deflection": the tip joint carries theta_t - theta_c

    @property
    def command_index(self) -> int:
        """The hub's slot in the command array."""
        if self.hub not in self.command:
            raise ConfigError(
                f"joints.command {list(self.command)} must contain the hub joint {self.hub!r}"
            )
        return self.command.index(self.hub)


@dataclass(frozen=True)
class ControllerConfig:
    """Everything fo_smc's design and law need (the node-only parameters are elsewhere)."""

    model: ModelConfig
    design_modes: int
    rate_hz: float
    surface: SurfaceConfig
    observer: ObserverConfig
    verify: VerifyConfig
    control: ControlConfig
    reference: ReferenceConfig
    joints: JointsConfig

    @property
    def dt(self) -> float:
        """The control period [s]."""
        return 1.0 / self.rate_hz

    @classmethod
    def from_params(cls, params: Mapping, *, strict: bool = True) -> "ControllerConfig":
        """Validate flat fo_smc parameters against the schema (defaults filled in) once.

        With ``strict`` an unknown name is an error; node-only names (safety, executor, ...)
        are accepted and left out.

        Parameters
        ----------
        params : mapping
            Flat parameters (a fragment is filled in with the schema's defaults).
        strict : bool
            Refuse names the schema does not know.
        """
        p = _validated(FO_SMC_PARAMS, FO_SMC_NODE_PARAMS, params, strict)
        return cls(
            model=ModelConfig.from_params(p),
            design_modes=p["model.design_modes"],
            rate_hz=p["rate_hz"],
            surface=SurfaceConfig.from_params(p),
            observer=ObserverConfig.from_params(p),
            verify=VerifyConfig(
                p["verify.truth_modes"],
                p["verify.require_truth_stable"],
                p["verify.require_delay_stable"],
                p["verify.require_friction_stable"],
                (float(p["verify.sensor_noise"][0]), float(p["verify.sensor_noise"][1])),
            ),
            control=ControlConfig.from_params(p),
            reference=ReferenceConfig.from_params(p),
            joints=JointsConfig(
                p["joints.hub"],
                p["joints.tip"],
                _tuple(p["joints.command"]),
                p.get("joints.tip_signal", "angle"),
            ),
        )

    @classmethod
    def coerce(cls, cfg: "ControllerConfig | Mapping") -> "ControllerConfig":
        """A config as it is, or flat parameters validated into one.

        Parameters
        ----------
        cfg : ControllerConfig or mapping
            A config, or fo_smc's parameters.
        """
        return cfg if isinstance(cfg, cls) else cls.from_params(cfg)


@dataclass(frozen=True)
class TimingFaults:
    """``faults.*``: what the link between controller and driver does wrong (offline, lockstep)."""

    late_probability: float = 0.0
    late_periods: int = 3
    lost_probability: float = 0.0
    stall_period: float = 0.0
    stall_duration: float = 0.0
    seed: int = 0

    @property
    def active(self) -> bool:
        """Whether any timing fault is simulated."""
        return bool(
            self.late_probability
            or self.lost_probability
            or (self.stall_period and self.stall_duration)
        )

    @classmethod
    def from_params(cls, p: Mapping) -> "TimingFaults":
        """The faults section of a validated parameter dict.

        Parameters
        ----------
        p : mapping
            Validated flat parameters (every name of the section present).
        """
        return section(cls, p, "faults.")


@dataclass(frozen=True)
class PlantConfig:
    """The simulated plant (plant_sim's model, rate, initial state and imperfections)."""

    model: ModelConfig
    modes: int
    rate_hz: float
    initial_state: tuple[float, ...]
    u_max: float
    noise_std: tuple[float, float]
    quantization: tuple[float, float]
    disturbance: float
    disturbance_amplitude: float
    disturbance_frequency: float
    friction_coulomb: float
    friction_viscous: float
    friction_stiction: float
    delay: float
    substeps: int
    seed: int
    faults: TimingFaults = TimingFaults()
    tip_signal: str = "angle"

    @property
    def start_angle(self) -> float:
        """The hub's (rigid) angle the plant starts at [rad] (0 without an initial state)."""
        return float(self.initial_state[0]) if len(self.initial_state) else 0.0

    @property
    def dt(self) -> float:
        """The simulation period [s]."""
        return 1.0 / self.rate_hz

    @classmethod
    def from_params(cls, params: Mapping, *, strict: bool = True) -> "PlantConfig":
        """plant_sim's configuration from its parameters (validated; ``strict``: unknown names
        refused).

        Parameters
        ----------
        params : mapping
            Flat parameters (a fragment is filled in with the schema's defaults).
        strict : bool
            Refuse names the schema does not know.
        """
        p = _validated(PLANT_PARAMS, PLANT_NODE_PARAMS, params, strict)
        return section(
            cls,
            p,
            "",
            model=ModelConfig.from_params(p),
            modes=p["model.modes"],
            friction_coulomb=p["friction.coulomb"],
            friction_viscous=p["friction.viscous"],
            friction_stiction=p["friction.stiction"],
            faults=TimingFaults.from_params(p),
        )

    @classmethod
    def coerce(cls, cfg: "PlantConfig | Mapping") -> "PlantConfig":
        """A PlantConfig as it is, or made from a parameter dict.

        Parameters
        ----------
        cfg : PlantConfig or mapping
            A config, or plant_sim's parameters.
        """
        return cfg if isinstance(cfg, cls) else cls.from_params(cfg)


@dataclass(frozen=True)
class RtConfig:
    """``rt.*``: process-level real-time measures of a node."""

    gc: str
    priority: int
    cpus: tuple[int, ...]
    lock_memory: bool = False

    @classmethod
    def from_params(cls, p: Mapping) -> "RtConfig":
        """The rt section (scheduling, memory locking) of a validated parameter dict.

        Parameters
        ----------
        p : mapping
            Validated flat parameters (every name of the section present).
        """
        return section(cls, p, "rt.", cpus=tuple(int(c) for c in p["rt.cpus"] if c >= 0))


def safety_config(p: Mapping, dt: float) -> SafetyConfig:
    """``safety.*`` of fo_smc (watchdog in periods of ``dt``) as a :class:`SafetyConfig`.

    Parameters
    ----------
    p : mapping
        fo_smc's validated parameters.
    dt : float
        The control period [s].
    """
    lo, hi = p["safety.tip_limits"]
    hlo, hhi = p["safety.hub_limits"]
    if not (lo < hi and hlo < hhi):
        raise ConfigError(
            f"safety.tip_limits {[lo, hi]} and safety.hub_limits {[hlo, hhi]} must be [min, max] "
            "with min < max"
        )
    return SafetyConfig(
        watchdog_timeout=p["safety.watchdog_periods"] * dt,
        reinit_after=p["safety.reinit_after"],
        safe_torque=p["safety.safe_torque"],
        max_jump=p["safety.max_jump"],
        tip_limits=(lo, hi),
        hub_limits=(hlo, hhi),
    )


def monitor_config(p: Mapping) -> MonitorConfig | None:
    """``monitor.*`` of a controller node as a
    :class:`~flexlink_control.core.guards.monitor.MonitorConfig`
    (None when ``monitor.enabled`` is false).
    """
    if not p["monitor.enabled"]:
        return None
    return section(MonitorConfig, p, "monitor.")


def payload_truths(params: Mapping, masses, modes: int) -> dict[str, ModalData]:
    """The truths of a payload range by label (``m_p=0.05kg``): the arm of fo_smc's flat
    ``params`` with each tip mass ``model.m_p`` [kg], ``modes`` modes, for
    :func:`plan_move`'s ``robust_truths``.

    Parameters
    ----------
    params : mapping
        fo_smc's parameters (flat; ``model.source`` must be ``physics``).
    masses : sequence of float
        The tip masses [kg], each >= 0.
    modes : int
        Modes of each truth.

    Raises
    ------
    ConfigError
        For a table model (it has no mode shapes for another payload) or a bad mass.
    """
    if any(not (math.isfinite(m) and m >= 0.0) for m in masses):
        raise ConfigError(f"payload masses must be >= 0 kg; got {list(masses)!r}")
    if params.get("model.source", "table") != "physics":
        raise ConfigError(
            "a payload range needs model.source physics (the modes of the arm with a tip mass); "
            "a table model has no mode shapes for another payload"
        )
    return {
        f"m_p={m:g}kg": ControllerConfig.coerce(dict(params, **{"model.m_p": m})).model.modal(
            modes
        )
        for m in masses
    }

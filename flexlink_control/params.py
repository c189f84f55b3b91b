"""Parameter schemas of the nodes: the single source of truth.

Each node's parameters are declared from these lists (type, default, unit,
description, read-only flag); the offline tools read the same names from the
same YAML files.  Matrices are row-major 1-D arrays (ROS parameters cannot be
nested lists).  ``load_params_file`` reads a ROS 2 parameters file
(``node_name: ros__parameters: {...}``, ``/**`` wildcards accepted) into a
flat ``{dotted.name: value}`` dict, exactly what rclpy would declare.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from .errors import ConfigError

__all__ = [
    "ParamSpec",
    "MODEL_PARAMS",
    "FO_SMC_PARAMS",
    "PLANT_PARAMS",
    "FO_SMC_NODE_PARAMS",
    "PLANT_NODE_PARAMS",
    "strip_node_params",
    "load_params_file",
    "merge_defaults",
    "flatten",
]


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: type (from the default), unit, read-only flag and what values are allowed.

    ``lo``/``hi`` bound a number or every element of an array (``lo_open``/``hi_open``
    make the bound strict); ``choices`` lists the allowed strings; ``length`` is the
    exact length of an array (cross-parameter lengths, such as N being v x v, are
    checked where the design is built). Doubles must be finite unless ``finite`` is
    False. :func:`coerce` enforces all of it with a one-line error.
    """

    name: str
    default: Any
    description: str
    unit: str = ""
    read_only: bool = False
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    choices: tuple[str, ...] | None = None
    length: int | None = None
    finite: bool = True
    nonempty: bool = False

    @property
    def kind(self) -> str:
        d = self.default
        if isinstance(d, bool):
            return "bool"
        if isinstance(d, int):
            return "int"
        if isinstance(d, float):
            return "double"
        if isinstance(d, str):
            return "string"
        if isinstance(d, list):
            if d and all(isinstance(x, str) for x in d):
                return "string_array"
            return "double_array"
        raise TypeError(self.name)

    @property
    def allowed(self) -> str:
        """What values are allowed, in words (for the docs and the error messages)."""
        parts = []
        if self.choices:
            parts.append("one of " + ", ".join(repr(c) for c in self.choices))
        if self.lo is not None and self.hi is not None:
            parts.append(
                f"{'(' if self.lo_open else '['}{self.lo:g}, "
                f"{self.hi:g}{')' if self.hi_open else ']'}"
            )
        elif self.lo is not None:
            parts.append(f"{'>' if self.lo_open else '>='} {self.lo:g}")
        elif self.hi is not None:
            parts.append(f"{'<' if self.hi_open else '<='} {self.hi:g}")
        if self.length is not None:
            parts.append(f"{self.length} values")
        if self.nonempty:
            parts.append("not empty")
        if (
            self.kind in ("double", "double_array")
            and self.finite
            and self.lo is None
            and self.hi is None
        ):
            parts.append("finite")
        return "; ".join(parts)


def _range(lo=None, hi=None, *, lo_open=False, hi_open=False) -> dict:
    return {"lo": lo, "hi": hi, "lo_open": lo_open, "hi_open": hi_open}


#: Shorthands for the allowed ranges below.
POSITIVE = _range(0.0, None, lo_open=True)
NONNEGATIVE = _range(0.0)
ANGLE = _range(-1000.0, 1000.0)  # rad: a generous bound that still catches an absurd magnitude
MATRIX = _range(-1e6, 1e6)  # elements of N, L, G, D, H, T and Gamma

#: The modal description shared by the controller (design model) and the plant (truth).
MODEL_PARAMS = [
    ParamSpec(
        "model.source",
        "table",
        "Modal source: 'table' (omega, phi_prime_0, phi_tip given) or 'physics' (computed from "
        "rho, length, EI, J0, m_p, J_p)",
        read_only=True,
        choices=("table", "physics"),
    ),
    ParamSpec(
        "model.omega",
        [20.53, 55.88, 101.36, 177.66, 286.84],
        "Natural frequencies, table source (paper Table 1)",
        "rad/s",
        True,
        **_range(0.0, 1e5, lo_open=True),
    ),
    ParamSpec(
        "model.phi_prime_0",
        [32.8184, 10.4096, 6.1588, 3.8529, 2.4422],
        "Mode slopes at the hub phi_i'(0), table source (paper Table 1)",
        "1/(m sqrt(kg))",
        True,
        **MATRIX,
    ),
    ParamSpec(
        "model.phi_tip",
        [0.3214, -1.6407, 2.4586, -2.3010, 2.1568],
        "Mode values at the tip phi_i(l), table source (paper Table 1)",
        "1/sqrt(kg)",
        True,
        **MATRIX,
    ),
    ParamSpec(
        "model.J",
        0.0,
        "Total inertia J for the table source; 0 computes J0 + rho l^3/3 + J_p + m_p l^2",
        "kg m^2",
        True,
        **_range(0.0, 1e4),
    ),
    ParamSpec(
        "model.rho", 0.5, "Linear mass density", "kg/m", True, **_range(0.0, 1e4, lo_open=True)
    ),
    ParamSpec("model.length", 1.0, "Link length l", "m", True, **_range(0.0, 100.0, lo_open=True)),
    ParamSpec(
        "model.EI", 1.0, "Flexural rigidity", "N m^2", True, **_range(0.0, 1e9, lo_open=True)
    ),
    ParamSpec("model.J0", 0.002, "Hub inertia", "kg m^2", True, **_range(0.0, 1e4)),
    ParamSpec("model.m_p", 0.0, "Payload mass", "kg", True, **_range(0.0, 1e4)),
    ParamSpec("model.J_p", 0.0, "Payload inertia", "kg m^2", True, **_range(0.0, 1e4)),
    ParamSpec("model.zeta", 0.05, "Modal damping ratio", "-", True, **_range(0.0, 1.0)),
]

#: The shipped FO-SMC design: the paper's Gamma, k1, k2 with an order-4
#: discrete observer whose free parameters (N, L) were found by
#: ``flexlink tune`` (see docs/design.md).
DEFAULT_N = [
    -83.66801552646811,
    0.0,
    0.0,
    0.0,
    0.0,
    -18.39770965787501,
    0.0,
    0.0,
    0.0,
    0.0,
    -13.491130108623912,
    0.0,
    0.0,
    0.0,
    0.0,
    -65.95057702289954,
]
DEFAULT_L = [
    0.1658026047142762,
    4.5681982543766555,
    -0.008198579113557437,
    0.4616359550816177,
    0.03240303501286959,
    -1.4647472522243912,
    0.08204772936110732,
    4.521490636792222,
]

FO_SMC_PARAMS = MODEL_PARAMS + [
    ParamSpec(
        "model.design_modes",
        2,
        "Number of modes of the design model (the paper uses 2)",
        "",
        True,
        **_range(1, 10),
    ),
    ParamSpec(
        "rate_hz",
        1000.0,
        "Control rate the observer is discretised for; measurements should arrive at this rate",
        "Hz",
        True,
        **_range(1.0, 1e5),
    ),
    ParamSpec(
        "surface.mode",
        "given",
        "'given' (surface.gamma) or 'poles' (surface.poles_real/imag placed in regular form)",
        "",
        True,
        choices=("given", "poles"),
    ),
    ParamSpec(
        "surface.gamma",
        [6.3461, 1.8134, 4.1048, 0.8301, -0.0635, -0.1765],
        "Sliding surface Gamma (paper Table 2)",
        "",
        False,
        **MATRIX,
    ),
    ParamSpec(
        "surface.poles_real",
        [-10.0, -20.0, -20.0, -40.0, -40.0],
        "Real parts of the sliding-mode poles (surface.mode = poles)",
        "1/s",
        False,
        **_range(-1e4, 0.0, hi_open=True),
    ),
    ParamSpec(
        "surface.poles_imag",
        [0.0, 20.0, -20.0, 50.0, -50.0],
        "Imaginary parts of the sliding-mode poles",
        "rad/s",
        False,
        **_range(-1e4, 1e4),
    ),
    ParamSpec(
        "surface.k1",
        67.71,
        "Linear reaching gain k1 (paper Table 2)",
        "1/s",
        False,
        **_range(0.0, 1e4, lo_open=True),
    ),
    ParamSpec(
        "surface.k2", 0.001, "Switching gain k2 (paper Table 2)", "", False, **_range(0.0, 1e3)
    ),
    ParamSpec(
        "observer.time_domain",
        "continuous",
        "'continuous' (N Hurwitz in 1/s, discretised by ZOH at rate_hz) or 'discrete' (N Schur, "
        "for rate_hz only)",
        "",
        True,
        choices=("continuous", "discrete"),
    ),
    ParamSpec("observer.order", 4, "Observer order v", "", True, **_range(1, 40)),
    ParamSpec(
        "observer.N",
        DEFAULT_N,
        "Observer matrix N (v x v, row-major; 1/s when continuous)",
        "",
        False,
        **MATRIX,
    ),
    ParamSpec("observer.L", DEFAULT_L, "Observer gain L (v x 2, row-major)", "", False, **MATRIX),
    ParamSpec("observer.G", [], "G (2 x 2); empty: computed from N and L", "", True, **MATRIX),
    ParamSpec("observer.D", [], "D (2 x v); empty: computed from N and L", "", True, **MATRIX),
    ParamSpec("observer.H", [], "H (v x 1); empty: computed as T B", "", True, **MATRIX),
    ParamSpec(
        "observer.T", [], "T (v x 2n+2); empty: solved from T A - N T = L C", "", True, **MATRIX
    ),
    ParamSpec(
        "verify.truth_modes",
        5,
        "Modes of the truth model the closed loop is checked against when the design loads (0: "
        "skip)",
        "",
        True,
        **_range(0, 20),
    ),
    ParamSpec(
        "verify.require_truth_stable",
        True,
        "Refuse a design whose linear closed loop with the truth model is not stable",
        "",
        True,
    ),
    ParamSpec(
        "control.u_max",
        0.5,
        "Torque saturation (paper: within +-0.5 N m)",
        "N m",
        True,
        **_range(0.0, 1e4, lo_open=True),
    ),
    ParamSpec(
        "control.boundary_layer",
        0.0,
        "Boundary layer phi of sat(sigma/phi); 0 uses sgn(sigma)",
        "",
        False,
        **_range(0.0, 1e3),
    ),
    ParamSpec(
        "control.rate_limit",
        0.0,
        "Largest torque change per sample; 0 for none",
        "N m/sample",
        False,
        **_range(0.0, 1e4),
    ),
    ParamSpec(
        "reference.mode",
        "regulation",
        "Reference: regulation | tracking | step | ramp | topic",
        "",
        choices=("regulation", "tracking", "step", "ramp", "topic"),
    ),
    ParamSpec("reference.target", math.pi / 4, "Target angle (paper: pi/4)", "rad", **ANGLE),
    ParamSpec("reference.initial", 0.0, "Initial angle for step and ramp", "rad", **ANGLE),
    ParamSpec("reference.step_time", 0.0, "Time of the step", "s", **_range(0.0, 1e6)),
    ParamSpec("reference.rate", 0.5, "Ramp rate", "rad/s", **_range(-100.0, 100.0)),
    ParamSpec(
        "joints.hub",
        "hub",
        "Joint name of the clamped (hub) angle theta_c in JointState",
        "",
        True,
        nonempty=True,
    ),
    ParamSpec(
        "joints.tip",
        "tip",
        "Joint name of the tip angle theta_t in JointState",
        "",
        True,
        nonempty=True,
    ),
    ParamSpec(
        "joints.command",
        ["hub"],
        "Joint names of the command array (the hub torque goes in the hub's slot, 0 elsewhere)",
        "",
        True,
        nonempty=True,
    ),
]

PLANT_PARAMS = MODEL_PARAMS + [
    ParamSpec(
        "model.modes", 5, "Number of simulated modes (truth model)", "", True, **_range(1, 20)
    ),
    ParamSpec("rate_hz", 1000.0, "Simulation and publishing rate", "Hz", True, **_range(1.0, 1e5)),
    ParamSpec(
        "timing",
        "realtime",
        "'realtime' (wall clock, latest command held) or 'lockstep' (wait for the answer to each "
        "measurement, publish /clock)",
        "",
        True,
        choices=("realtime", "lockstep"),
    ),
    ParamSpec(
        "initial_state",
        [
            math.pi / 8,
            0.001,
            0.002,
            0.002,
            0.002,
            0.001,
            0.0,
            0.0001,
            0.0002,
            0.0002,
            0.0003,
            0.0002,
        ],
        "Initial state X(0) = [theta, p_1..p_n, theta', p_1'..p_n'] (paper), zero-padded",
        "rad, rad/s",
        True,
        **ANGLE,
    ),
    ParamSpec(
        "u_max", 0.5, "Actuator torque saturation", "N m", True, **_range(0.0, 1e4, lo_open=True)
    ),
    ParamSpec(
        "noise_std",
        [0.0, 0.0],
        "Measurement noise standard deviation on theta_c, theta_t",
        "rad",
        True,
        **_range(0.0, 10.0),
        length=2,
    ),
    ParamSpec(
        "quantization", 0.0, "Encoder resolution (0: none)", "rad", True, **_range(0.0, 1.0)
    ),
    ParamSpec("disturbance", 0.0, "Constant disturbance torque", "N m", True, **_range(-1e4, 1e4)),
    ParamSpec("seed", 0, "Seed of the measurement noise", "", True, **_range(0, 2**32 - 1)),
    ParamSpec(
        "duration",
        0.0,
        "Stop after this much simulated time (0: run until stopped)",
        "s",
        True,
        **_range(0.0, 1e6),
    ),
    ParamSpec(
        "lockstep_timeout",
        5.0,
        "Lockstep: give up waiting for a command after this long (wall clock)",
        "s",
        True,
        **_range(0.0, 3600.0, lo_open=True),
    ),
    ParamSpec("joints.hub", "hub", "Joint name of theta_c", "", True, nonempty=True),
    ParamSpec("joints.tip", "tip", "Joint name of theta_t", "", True, nonempty=True),
]


#: Parameters of the fo_smc node that are not part of the design (executor, safety, real time).
FO_SMC_NODE_PARAMS = [
    ParamSpec(
        "autostart",
        True,
        "Configure and activate at start-up (a plain ros2 run just works)",
        "",
        True,
    ),
    ParamSpec(
        "executor",
        "single",
        "'single' (SingleThreadedExecutor: locks onto one /joint_states publisher by its GID) or "
        "'events' (rclpy.experimental.EventsExecutor: lower latency, no publisher identity; "
        "refuses measurements while /joint_states has more than one publisher)",
        "",
        True,
        choices=("events", "single"),
    ),
    ParamSpec("publish_signals", True, "Publish ~/signals for recording and plotting", "", True),
    ParamSpec(
        "safety.watchdog_periods",
        10,
        "Command the safe torque when no valid measurement arrived for this many control periods",
        "periods",
        True,
        **_range(1, 100000),
    ),
    ParamSpec(
        "safety.reinit_after",
        0.1,
        "After a watchdog trip, restart the observer from the rest state only if the gap was "
        "longer than this",
        "s",
        True,
        **_range(0.0, 3600.0),
    ),
    ParamSpec(
        "safety.safe_torque",
        0.0,
        "Torque commanded by the watchdog, a safe stop and deactivation",
        "N m",
        True,
        **_range(-1e4, 1e4),
    ),
    ParamSpec(
        "safety.max_jump",
        0.5,
        "Reject a measurement that moved more than this since the previous one",
        "rad",
        True,
        **_range(0.0, 1000.0, lo_open=True),
    ),
    ParamSpec(
        "safety.tip_limits",
        [-math.pi, math.pi],
        "Safe stop (latched until re-activation) when theta_t leaves [min, max]",
        "rad",
        True,
        **ANGLE,
        length=2,
    ),
    ParamSpec(
        "safety.hub_limits",
        [-1000.0, 1000.0],
        "Safe stop when theta_c leaves [min, max] (default: effectively none)",
        "rad",
        True,
        **ANGLE,
        length=2,
    ),
    ParamSpec(
        "rt.gc",
        "freeze",
        "'freeze': no cyclic garbage collection in the loop (default); 'default': Python's "
        "collector",
        "",
        True,
        choices=("freeze", "default"),
    ),
    ParamSpec(
        "rt.priority",
        0,
        "SCHED_FIFO priority for the process (0: normal scheduling; needs CAP_SYS_NICE)",
        "",
        True,
        **_range(0, 99),
    ),
    ParamSpec(
        "rt.cpus",
        [-1.0],
        "CPUs to pin the process to; [-1] for no pinning (default)",
        "",
        True,
        **_range(-1.0, 4096.0),
    ),
    ParamSpec(
        "diagnostics_period",
        1.0,
        "Period of /diagnostics (also published on every change)",
        "s",
        True,
        **_range(0.0, 3600.0, lo_open=True),
    ),
]

#: Parameters of the plant_sim node that are not part of the plant model.
PLANT_NODE_PARAMS = [
    ParamSpec(
        "executor", "events", "'events' or 'single'", "", True, choices=("events", "single")
    ),
    ParamSpec(
        "rt.gc",
        "freeze",
        "'freeze': no cyclic garbage collection in the loop (default); 'default': Python's "
        "collector",
        "",
        True,
        choices=("freeze", "default"),
    ),
    ParamSpec(
        "rt.priority",
        0,
        "SCHED_FIFO priority for the process (0: normal scheduling; needs CAP_SYS_NICE)",
        "",
        True,
        **_range(0, 99),
    ),
    ParamSpec(
        "rt.cpus",
        [-1.0],
        "CPUs to pin the process to; [-1] for no pinning (default)",
        "",
        True,
        **_range(-1.0, 4096.0),
    ),
    ParamSpec(
        "stats_file", "", "Write loop statistics as JSON here at exit ('' for none)", "", True
    ),
    ParamSpec(
        "latency_file",
        "",
        "Write per-sample publish times and command latencies (.npz) here at exit ('' for none)",
        "",
        True,
    ),
    ParamSpec(
        "command_timeout",
        0.0,
        "Apply zero torque when no command arrived for this long, as a safe driver does (0: hold "
        "the last command forever, as a JointGroupEffortController)",
        "s",
        True,
        **_range(0.0, 3600.0),
    ),
    ParamSpec(
        "wait_for_controller",
        10.0,
        "Wait up to this long for a controller on /effort_controller/commands before starting (0: "
        "start at once)",
        "s",
        True,
        **_range(0.0, 3600.0),
    ),
    ParamSpec(
        "min_subscribers",
        1,
        "Start only when /joint_states has this many subscribers (controller plus recorders)",
        "",
        True,
        **_range(0, 1000),
    ),
]


def flatten(tree: dict, prefix: str = "") -> dict:
    out: dict = {}
    for k, v in tree.items():
        name = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(flatten(v, name + "."))
        else:
            out[name] = v
    return out


def load_params_file(path: str | Path, node_name: str) -> dict:
    """Flat parameters of ``node_name`` from a ROS 2 parameters file.

    Sections ``/**``, ``node_name`` and ``/node_name`` are merged in that
    order (later wins), as rcl does for a node without namespace.
    """
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as exc:
        raise ConfigError(f"cannot read parameters file {p}: {exc.strerror}") from None
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError(
            f"parameters file {p} is not valid YAML: {str(exc).splitlines()[0]}"
        ) from None
    if not isinstance(doc, dict):
        raise ConfigError(f"parameters file {p} must map node names to 'ros__parameters'")
    found = False
    out: dict = {}
    for key in ("/**", node_name, "/" + node_name):
        sec = doc.get(key)
        if sec is None:
            continue
        if not isinstance(sec, dict) or "ros__parameters" not in sec:
            raise ConfigError(f"section {key!r} of {p} has no 'ros__parameters'")
        found = True
        out.update(flatten(sec["ros__parameters"] or {}))
    if not found:
        raise ConfigError(
            f"parameters file {p} has no section for node {node_name!r} (sections: "
            f"{', '.join(map(str, doc))})"
        )
    return out


def merge_defaults(schema: list[ParamSpec], given: dict, *, strict: bool = True) -> dict:
    """Schema defaults overridden by ``given``; unknown names and wrong types are errors."""
    specs = {s.name: s for s in schema}
    out = {s.name: s.default for s in schema}
    for name, value in given.items():
        if name not in specs:
            if strict:
                raise ConfigError(f"unknown parameter {name!r}")
            continue
        out[name] = _coerce(specs[name], value)
    return out


def coerce(spec: ParamSpec, value: Any) -> Any:
    """``value`` checked against and converted to the type of ``spec``."""
    return _coerce(spec, value)


def _coerce(spec: ParamSpec, value: Any) -> Any:
    value = _coerce_type(spec, value)
    _check_allowed(spec, value)
    return value


def _refuse(spec: ParamSpec, value: Any, why: str) -> ConfigError:
    shown = (
        repr(value) if not isinstance(value, list) or len(value) <= 8 else f"[{len(value)} values]"
    )
    return ConfigError(
        f"parameter {spec.name} = {shown} is refused: {why} (allowed: {spec.allowed or spec.kind})"
    )


def _check_allowed(spec: ParamSpec, value: Any) -> None:
    if spec.choices is not None and value not in spec.choices:
        raise _refuse(spec, value, "not one of the choices")
    if isinstance(value, list):
        if spec.length is not None and len(value) != spec.length:
            raise _refuse(spec, value, f"{len(value)} values instead of {spec.length}")
        if spec.nonempty and (not value or any(not x for x in value)):
            raise _refuse(spec, value, "empty")
        items = value if spec.kind == "double_array" else []
    else:
        if spec.nonempty and not value:
            raise _refuse(spec, value, "empty")
        items = [value] if spec.kind in ("double", "int") else []
    for x in items:
        if spec.finite and not math.isfinite(x):
            raise _refuse(spec, value, "not finite")
        if spec.lo is not None and (x < spec.lo or (spec.lo_open and x == spec.lo)):
            raise _refuse(spec, value, f"below the lower bound {spec.lo:g}")
        if spec.hi is not None and (x > spec.hi or (spec.hi_open and x == spec.hi)):
            raise _refuse(spec, value, f"above the upper bound {spec.hi:g}")


def _coerce_type(spec: ParamSpec, value: Any) -> Any:
    kind = spec.kind
    bad = ConfigError(f"parameter {spec.name} must be of type {kind}; got {value!r}")
    if kind == "bool":
        if not isinstance(value, bool):
            raise bad
        return value
    if kind == "int":
        if isinstance(value, float) and value.is_integer():
            return int(value)
        if isinstance(value, bool) or not isinstance(value, int):
            raise bad
        return value
    if kind == "double":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise bad
        return float(value)
    if kind == "string":
        if not isinstance(value, str):
            raise bad
        return value
    if kind == "string_array":
        if not isinstance(value, (list, tuple)) or not all(isinstance(x, str) for x in value):
            raise bad
        return list(value)
    # double array
    if not isinstance(value, (list, tuple)) or any(
        isinstance(x, bool) or not isinstance(x, (int, float)) for x in value
    ):
        raise bad
    return [float(x) for x in value]


def strip_node_params(params: dict, node_schema: list[ParamSpec]) -> dict:
    """The parameters of a node's file without its node-only ones (and use_sim_time).

    One parameters file serves the node and the offline tools: these keys
    configure the node (executor, safety, real time), not the design or the plant.
    """
    names = {s.name for s in node_schema} | {"use_sim_time"}
    return {k: v for k, v in params.items() if k not in names}

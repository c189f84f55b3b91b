"""What more than one node's schema shares: the allowed ranges' shorthands, the modal
description (design model and truth), the process-level real-time settings, the command topic.
"""

from __future__ import annotations

from flexlink_control.core.model import paper
from flexlink_control.core.model.actuator import ACTUATOR_TYPES
from flexlink_control.core.params import ParamSpec, bounds

#: Shorthands for the allowed ranges below.
POSITIVE = bounds(0.0, None, lo_open=True)
NONNEGATIVE = bounds(0.0)
ANGLE = bounds(-1000.0, 1000.0)  # rad: a generous bound that still catches an absurd magnitude
MATRIX = bounds(-1e6, 1e6)  # elements of N, L, G, D, H, T and Gamma
#: What the tip joint of a JointState carries (joints.tip_signal, plant_sim's tip_signal).
TIP_SIGNALS = ("angle", "deflection", "root_strain", "tip_acceleration")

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
        list(paper.TABLE1["omega"]),
        "Natural frequencies, table source (paper Table 1)",
        unit="rad/s",
        read_only=True,
        **bounds(0.0, 1e5, lo_open=True),
    ),
    ParamSpec(
        "model.phi_prime_0",
        list(paper.TABLE1["phi_prime_0"]),
        "Mode slopes at the hub phi_i'(0), table source (paper Table 1)",
        unit="1/(m sqrt(kg))",
        read_only=True,
        **MATRIX,
    ),
    ParamSpec(
        "model.phi_tip",
        list(paper.TABLE1["phi_tip"]),
        "Mode values at the tip phi_i(l), table source (paper Table 1)",
        unit="1/sqrt(kg)",
        read_only=True,
        **MATRIX,
    ),
    ParamSpec(
        "model.J",
        0.0,
        "Total inertia J for the table source; 0 computes J0 + rho l^3/3 + J_p + m_p l^2",
        unit="kg m^2",
        read_only=True,
        **bounds(0.0, 1e4),
    ),
    ParamSpec(
        "model.rho",
        paper.PHYSICAL["rho"],
        "Linear mass density",
        unit="kg/m",
        read_only=True,
        **bounds(0.0, 1e4, lo_open=True),
    ),
    ParamSpec(
        "model.length",
        paper.PHYSICAL["length"],
        "Link length l",
        unit="m",
        read_only=True,
        **bounds(0.0, 100.0, lo_open=True),
    ),
    ParamSpec(
        "model.EI",
        paper.PHYSICAL["EI"],
        "Flexural rigidity",
        unit="N m^2",
        read_only=True,
        **bounds(0.0, 1e9, lo_open=True),
    ),
    ParamSpec(
        "model.J0",
        paper.PHYSICAL["J0"],
        "Hub inertia",
        unit="kg m^2",
        read_only=True,
        **bounds(0.0, 1e4),
    ),
    ParamSpec("model.m_p", 0.0, "Payload mass", unit="kg", read_only=True, **bounds(0.0, 1e4)),
    ParamSpec(
        "model.J_p", 0.0, "Payload inertia", unit="kg m^2", read_only=True, **bounds(0.0, 1e4)
    ),
    ParamSpec(
        "model.zeta",
        paper.PHYSICAL["zeta"],
        "Modal damping ratio: one value for every mode, or a list with one per mode",
        unit="-",
        read_only=True,
        per_item=True,
        **bounds(0.0, 1.0),
    ),
    ParamSpec(
        "actuator.type",
        "torque",
        "What the command drives: torque (the hub torque, N m) | dc_motor (a geared DC motor's "
        "voltage, V: its gain and back-EMF damping enter the design model; control.u_max and "
        "plant_sim's u_max are then volts)",
        read_only=True,
        choices=ACTUATOR_TYPES,
    ),
    ParamSpec(
        "actuator.resistance",
        0.0,
        "dc_motor: armature resistance R_m",
        unit="Ohm",
        read_only=True,
        **bounds(0.0, 1e4),
    ),
    ParamSpec(
        "actuator.torque_constant",
        0.0,
        "dc_motor: current-torque constant k_t",
        unit="N m/A",
        read_only=True,
        **bounds(0.0, 1e3),
    ),
    ParamSpec(
        "actuator.back_emf_constant",
        0.0,
        "dc_motor: back-EMF constant k_m",
        unit="V s/rad",
        read_only=True,
        **bounds(0.0, 1e3),
    ),
    ParamSpec(
        "actuator.gear_ratio",
        1.0,
        "dc_motor: total gear ratio K_g (motor turns per hub turn)",
        read_only=True,
        **bounds(0.0, 1e5, lo_open=True),
    ),
    ParamSpec(
        "actuator.motor_efficiency",
        1.0,
        "dc_motor: motor efficiency eta_m",
        read_only=True,
        **bounds(0.0, 1.0, lo_open=True),
    ),
    ParamSpec(
        "actuator.gear_efficiency",
        1.0,
        "dc_motor: gearbox efficiency eta_g",
        read_only=True,
        **bounds(0.0, 1.0, lo_open=True),
    ),
    ParamSpec(
        "actuator.current_limit",
        0.0,
        "dc_motor: the amplifier's current limit, simulated by plant_sim (0: none; the design "
        "keeps the voltage limit)",
        unit="A",
        read_only=True,
        **bounds(0.0, 1e4),
    ),
    ParamSpec(
        "actuator.viscous",
        0.0,
        "The actuator's own viscous hub damping known to the design (a servo's B_eq: bearings "
        "and gears seen at the hub), either type; plant_sim adds friction.viscous on top",
        unit="N m s/rad",
        read_only=True,
        **bounds(0.0, 1e4),
    ),
]


#: Process-level real-time settings, the same for both nodes.
RT_PARAMS = [
    ParamSpec(
        "rt.gc",
        "freeze",
        "'freeze': no cyclic garbage collection in the loop (default); 'default': Python's "
        "collector",
        read_only=True,
        choices=("freeze", "default"),
    ),
    ParamSpec(
        "rt.priority",
        50,
        "SCHED_FIFO priority for the process (0: normal scheduling). Needs the privilege (an "
        "rtprio limit for the user's group, or CAP_SYS_NICE); without it the node warns once "
        "and runs with normal scheduling",
        read_only=True,
        **bounds(0, 99),
    ),
    ParamSpec(
        "rt.lock_memory",
        True,
        "Lock the process's memory (mlockall), so that the loop never waits for a page; "
        "needs a memlock limit or CAP_IPC_LOCK, else one warning",
        read_only=True,
    ),
    ParamSpec(
        "rt.cpus",
        [-1.0],
        "CPUs to pin the process to; [-1] for no pinning (default)",
        read_only=True,
        **bounds(-1.0, 4096.0),
    ),
]


#: The command topic of the controller nodes and plant_sim: a ros2_control forward command
#: controller's (a JointGroupEffortController for torque, another for a voltage interface).
COMMAND_TOPIC = ParamSpec(
    "command_topic",
    "/effort_controller/commands",
    "Where commands go (std_msgs/Float64MultiArray, one value per joint of joints.command): the "
    "ros2_control command interface's controller, /effort_controller/commands for a "
    "JointGroupEffortController, for example /voltage_controller/commands for a voltage "
    "interface (actuator.type dc_motor)",
    read_only=True,
    nonempty=True,
)


def by_name(schema: list[ParamSpec], *names: str) -> list[ParamSpec]:
    """The specs of ``names`` from ``schema``, in that order."""
    found = {s.name: s for s in schema}
    return [found[n] for n in names]

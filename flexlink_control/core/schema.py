"""The parameter schemas of the nodes: the single source of truth for names, types, defaults,
units, allowed values and read-only flags.

``FO_SMC_PARAMS`` and ``PLANT_PARAMS`` describe the design and the plant (the offline tools read
them from the same YAML files as the nodes); ``FO_SMC_NODE_PARAMS`` and ``PLANT_NODE_PARAMS`` are
what only the nodes use (executor, safety, real time, statistics). The parameter tables of
docs/parameters.md are generated from these lists (scripts/param_docs.py).
"""

from __future__ import annotations

import math

from flexlink_control.core import paper
from flexlink_control.core.actuator import ACTUATOR_TYPES
from flexlink_control.core.params import ParamSpec, bounds

__all__ = [
    "MODEL_PARAMS",
    "FO_SMC_PARAMS",
    "PLANT_PARAMS",
    "FO_SMC_NODE_PARAMS",
    "PLANT_NODE_PARAMS",
    "RT_PARAMS",
    "DEFAULT_N",
    "DEFAULT_L",
    "EXCITE_PARAMS",
    "BASELINE_PARAMS",
]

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
        "rad/s",
        True,
        **bounds(0.0, 1e5, lo_open=True),
    ),
    ParamSpec(
        "model.phi_prime_0",
        list(paper.TABLE1["phi_prime_0"]),
        "Mode slopes at the hub phi_i'(0), table source (paper Table 1)",
        "1/(m sqrt(kg))",
        True,
        **MATRIX,
    ),
    ParamSpec(
        "model.phi_tip",
        list(paper.TABLE1["phi_tip"]),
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
        **bounds(0.0, 1e4),
    ),
    ParamSpec(
        "model.rho",
        paper.PHYSICAL["rho"],
        "Linear mass density",
        "kg/m",
        True,
        **bounds(0.0, 1e4, lo_open=True),
    ),
    ParamSpec(
        "model.length",
        paper.PHYSICAL["length"],
        "Link length l",
        "m",
        True,
        **bounds(0.0, 100.0, lo_open=True),
    ),
    ParamSpec(
        "model.EI",
        paper.PHYSICAL["EI"],
        "Flexural rigidity",
        "N m^2",
        True,
        **bounds(0.0, 1e9, lo_open=True),
    ),
    ParamSpec("model.J0", paper.PHYSICAL["J0"], "Hub inertia", "kg m^2", True, **bounds(0.0, 1e4)),
    ParamSpec("model.m_p", 0.0, "Payload mass", "kg", True, **bounds(0.0, 1e4)),
    ParamSpec("model.J_p", 0.0, "Payload inertia", "kg m^2", True, **bounds(0.0, 1e4)),
    ParamSpec(
        "model.zeta",
        paper.PHYSICAL["zeta"],
        "Modal damping ratio: one value for every mode, or a list with one per mode",
        "-",
        True,
        per_item=True,
        **bounds(0.0, 1.0),
    ),
    ParamSpec(
        "actuator.type",
        "torque",
        "What the command drives: torque (the hub torque, N m) | dc_motor (a geared DC motor's "
        "voltage, V: its gain and back-EMF damping enter the design model; control.u_max and "
        "plant_sim's u_max are then volts)",
        "",
        True,
        choices=ACTUATOR_TYPES,
    ),
    ParamSpec(
        "actuator.resistance",
        0.0,
        "dc_motor: armature resistance R_m",
        "Ohm",
        True,
        **bounds(0.0, 1e4),
    ),
    ParamSpec(
        "actuator.torque_constant",
        0.0,
        "dc_motor: current-torque constant k_t",
        "N m/A",
        True,
        **bounds(0.0, 1e3),
    ),
    ParamSpec(
        "actuator.back_emf_constant",
        0.0,
        "dc_motor: back-EMF constant k_m",
        "V s/rad",
        True,
        **bounds(0.0, 1e3),
    ),
    ParamSpec(
        "actuator.gear_ratio",
        1.0,
        "dc_motor: total gear ratio K_g (motor turns per hub turn)",
        "",
        True,
        **bounds(0.0, 1e5, lo_open=True),
    ),
    ParamSpec(
        "actuator.motor_efficiency",
        1.0,
        "dc_motor: motor efficiency eta_m",
        "",
        True,
        **bounds(0.0, 1.0, lo_open=True),
    ),
    ParamSpec(
        "actuator.gear_efficiency",
        1.0,
        "dc_motor: gearbox efficiency eta_g",
        "",
        True,
        **bounds(0.0, 1.0, lo_open=True),
    ),
    ParamSpec(
        "actuator.current_limit",
        0.0,
        "dc_motor: the amplifier's current limit, simulated by plant_sim (0: none; the design "
        "keeps the voltage limit)",
        "A",
        True,
        **bounds(0.0, 1e4),
    ),
    ParamSpec(
        "actuator.viscous",
        0.0,
        "The actuator's own viscous hub damping known to the design (a servo's B_eq: bearings "
        "and gears seen at the hub), either type; plant_sim adds friction.viscous on top",
        "N m s/rad",
        True,
        **bounds(0.0, 1e4),
    ),
]

#: The shipped FO-SMC design: the paper's Gamma, k1, k2 with an order-5 discrete observer of
#: [F1 x - d; Gamma x] (the disturbance estimate d) whose free parameters (N, L) were found by
#: ``flexlink tune`` (see docs/design.md).
DEFAULT_N = [
    -70.05148305130905,
    0.0,
    0.0,
    0.0,
    0.0,
    0.0,
    -15.463063173127368,
    0.0,
    0.0,
    0.0,
    0.0,
    0.0,
    -14.447670331151379,
    0.0,
    0.0,
    0.0,
    0.0,
    0.0,
    -54.30463394987243,
    0.0,
    0.0,
    0.0,
    0.0,
    0.0,
    -6.160101731983624,
]
DEFAULT_L = [
    0.15441028171657067,
    4.504799575248682,
    -0.01050000529189013,
    1.5209786825063356,
    0.006993660322464599,
    -1.002435244016805,
    0.022851595057153982,
    1.2960337476343051,
    0.024859341046143766,
    0.5530662326983048,
]

FO_SMC_PARAMS = MODEL_PARAMS + [
    ParamSpec(
        "model.design_modes",
        2,
        "Number of modes of the design model (the paper uses 2)",
        "",
        True,
        **bounds(1, 10),
    ),
    ParamSpec(
        "rate_hz",
        1000.0,
        "Control rate the observer is discretised for; measurements should arrive at this rate",
        "Hz",
        True,
        **bounds(1.0, 1e5),
    ),
    ParamSpec(
        "surface.mode",
        "given",
        "'given' (surface.gamma), 'poles' (surface.poles_real/imag placed in regular form) or "
        "'auto' (the optimal sliding surface of the arm: docs/design.md)",
        "",
        True,
        choices=("given", "poles", "auto"),
    ),
    ParamSpec(
        "surface.auto_speed",
        4.0,
        "surface.mode auto: the tip's convergence rate lambda in units of 1 / T_rigid, T_rigid = "
        "2 sqrt(surface.auto_move J / control.u_max)",
        "",
        True,
        **bounds(0.1, 100.0),
    ),
    ParamSpec(
        "surface.auto_move",
        math.pi / 8,
        "surface.mode auto: the move [rad] whose rigid time-optimal time T_rigid sets the time "
        "scale (the paper's X(0) to pi/4)",
        "rad",
        True,
        **bounds(1e-4, 100.0, lo_open=True),
    ),
    ParamSpec(
        "surface.gamma",
        list(paper.TABLE2["gamma"]),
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
        **bounds(-1e4, 0.0, hi_open=True),
    ),
    ParamSpec(
        "surface.poles_imag",
        [0.0, 20.0, -20.0, 50.0, -50.0],
        "Imaginary parts of the sliding-mode poles",
        "rad/s",
        False,
        **bounds(-1e4, 1e4),
    ),
    ParamSpec(
        "surface.k1",
        paper.TABLE2["k1"],
        "Linear reaching gain k1 (paper Table 2)",
        "1/s",
        False,
        **bounds(0.0, 1e4, lo_open=True),
    ),
    ParamSpec(
        "surface.k2",
        paper.TABLE2["k2"],
        "Switching gain k2 (paper Table 2)",
        "",
        False,
        **bounds(0.0, 1e3),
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
    ParamSpec("observer.order", 5, "Observer order v", "", True, **bounds(1, 40)),
    ParamSpec(
        "observer.disturbance",
        True,
        "Estimate a constant matched disturbance torque d (design model augmented with d' = 0, "
        "observer for [F1 x - d; Gamma x]) so that the law cancels it; order v = 2 n + 1",
        "",
        True,
    ),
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
        **bounds(0, 20),
    ),
    ParamSpec(
        "verify.require_truth_stable",
        True,
        "Refuse a design whose linear closed loop with the truth model is not stable",
        "",
        True,
    ),
    ParamSpec(
        "verify.require_delay_stable",
        True,
        "Refuse a design whose closed loop (truth model) is unstable when the command reaches "
        "the plant one period late",
        "",
        True,
    ),
    ParamSpec(
        "verify.require_friction_stable",
        False,
        "Refuse a design whose closed loop (truth model) is unstable for some viscous hub "
        "damping: such a loop hunts (a limit cycle) under Coulomb friction on the hub",
        "",
        True,
    ),
    ParamSpec(
        "verify.sensor_noise",
        [0.0, 0.0],
        "The sensors' noise std on theta_c and on the tip channel, what the design is judged at "
        "(flexlink identify measures it from the fit's residuals): flexlink tune weighs the "
        "command noise it causes by default and flexlink design reports it; 0: ideal sensors",
        "rad (tip channel: its unit)",
        True,
        **bounds(0.0, 10.0),
        length=2,
    ),
    ParamSpec(
        "control.u_max",
        paper.U_MAX,
        "Command limit: the torque (paper: within +-0.5 N m), or the voltage with actuator.type "
        "dc_motor",
        "N m | V",
        True,
        **bounds(0.0, 1e4, lo_open=True),
    ),
    ParamSpec(
        "control.boundary_layer",
        0.0,
        "Boundary layer phi of sat(sigma/phi); 0 uses sgn(sigma)",
        "",
        False,
        **bounds(0.0, 1e3),
    ),
    ParamSpec(
        "control.rate_limit",
        0.0,
        "Largest torque change per sample; 0 for none",
        "N m/sample",
        False,
        **bounds(0.0, 1e4),
    ),
    ParamSpec(
        "control.dither_amplitude",
        0.0,
        "Amplitude of a sinusoidal dither added to the command (the observer is told it): a hub "
        "with Coulomb friction and stiction below it never sticks, so its friction acts like "
        "viscous damping and the loop does not hunt (docs/design.md, 'Friction: dither'); 0 "
        "for none. About 2x the hub's stiction (flexlink identify estimates the Coulomb part)",
        "N m | V",
        False,
        **bounds(0.0, 1e4),
    ),
    ParamSpec(
        "control.dither_frequency",
        100.0,
        "Frequency of the dither, well above the modes the design controls and below the "
        "Nyquist frequency (one period in whole samples: rate_hz / dither_frequency rounded)",
        "Hz",
        False,
        **bounds(0.0, 1e5, lo_open=True),
    ),
    ParamSpec(
        "control.friction_compensation",
        0.0,
        "The hub's Coulomb friction compensated under the dither (needs control."
        "dither_amplitude): F (2 / pi) asin(v / W) added to the command, v the hub rate measured "
        "over one dither period, W the hub's rate amplitude under the dither (from the design "
        "model); the observer is fed the command without it, so that the disturbance estimate "
        "does not learn the friction during a move. 0 for none; flexlink identify estimates F",
        "N m | V",
        False,
        **bounds(0.0, 1e4),
    ),
    ParamSpec(
        "control.delay_periods",
        -1,
        "Periods from a measurement to the action of its command under the driver's timing "
        "contract; -1: auto, 1 on the wall clock (a ros2_control driver's tick, plant_sim's "
        "realtime next_tick) and 0 on simulated time (lockstep plant_sim, delay 0). The observer "
        "is fed each command as it is computed (the loop verify.require_delay_stable checks) and "
        "corrected only by a reported effort that differs from the command sent this many "
        "periods before (a late, lost or clamped one)",
        "periods",
        False,
        **bounds(-1, 100),
    ),
    ParamSpec(
        "reference.mode",
        "regulation",
        "Reference: regulation | tracking | step | ramp | topic | planned (the move of "
        "reference.plan_file, made by 'flexlink plan')",
        "",
        choices=("regulation", "tracking", "step", "ramp", "topic", "planned"),
    ),
    ParamSpec("reference.target", paper.TARGET, "Target angle (paper: pi/4)", "rad", **ANGLE),
    ParamSpec("reference.initial", 0.0, "Initial angle for step and ramp", "rad", **ANGLE),
    ParamSpec("reference.step_time", 0.0, "Time of the step", "s", **bounds(0.0, 1e6)),
    ParamSpec("reference.rate", 0.5, "Ramp rate", "rad/s", **bounds(-100.0, 100.0)),
    ParamSpec(
        "reference.feedforward",
        "rigid",
        "Reference state x_d: rigid (the paper's: the link straight on theta_d) | quasi_static "
        "(with the modes' deflection under the torque J theta_d'', the truth modes' taken off "
        "the measurement; for tracking, docs/design.md)",
        "",
        choices=("rigid", "quasi_static"),
    ),
    ParamSpec(
        "reference.plan_file",
        "",
        "With reference.mode planned: the plan file of 'flexlink plan' (its state is x_d, its "
        "torque the feedforward; time from the first measurement); '' in fo_smc: hold the first "
        "measured angle and plan a move to every goal on ~/goal",
        "",
    ),
    ParamSpec(
        "reference.plan_margin",
        0.2,
        "Torque margin of the moves fo_smc plans for goals: within u_max (1 - margin), so that "
        "the feedback keeps authority (docs/design.md)",
        "",
        **bounds(0.0, 0.95),
    ),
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
        "joints.tip_signal",
        "angle",
        "What the tip joint's position is: angle (theta_t) | deflection (alpha = theta_t - "
        "theta_c, relative to the hub: a strain gauge calibrated to an angle, the Quanser "
        "convention; theta_t = theta_c + alpha) | root_strain (the curvature at the hub, "
        "calibrated so that the first mode reads as its alpha; the observer is designed for it) "
        "| tip_acceleration (a tip accelerometer's l theta_t'' [m/s^2]; the command's "
        "feedthrough taken off)",
        "",
        True,
        choices=TIP_SIGNALS,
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
        "model.modes", 5, "Number of simulated modes (truth model)", "", True, **bounds(1, 20)
    ),
    ParamSpec("rate_hz", 1000.0, "Simulation and publishing rate", "Hz", True, **bounds(1.0, 1e5)),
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
        list(paper.X0),
        "Initial state X(0) = [theta, p_1..p_n, theta', p_1'..p_n'] (paper), zero-padded",
        "rad, rad/s",
        True,
        **ANGLE,
    ),
    ParamSpec(
        "u_max",
        paper.U_MAX,
        "Actuator saturation: the torque, or the voltage with actuator.type dc_motor",
        "N m | V",
        True,
        **bounds(0.0, 1e4, lo_open=True),
    ),
    ParamSpec(
        "noise_std",
        [0.0, 0.0],
        "Measurement noise standard deviation on theta_c, theta_t",
        "rad",
        True,
        **bounds(0.0, 10.0),
        length=2,
    ),
    ParamSpec(
        "quantization",
        [0.0, 0.0],
        "Encoder resolution of theta_c, theta_t (0: none)",
        "rad",
        True,
        **bounds(0.0, 1.0),
        length=2,
    ),
    ParamSpec(
        "tip_signal",
        "angle",
        "What the tip joint's position carries: angle (theta_t) | deflection (alpha = theta_t - "
        "theta_c; noise_std[1] and quantization[1] then act on alpha) | root_strain (a root "
        "strain gauge calibrated on the first mode's alpha; ground_truth keeps theta_t) | "
        "tip_acceleration (l theta_t'' just before the sample [m/s^2]; noise_std[1] in m/s^2)",
        "",
        True,
        choices=TIP_SIGNALS,
    ),
    ParamSpec(
        "disturbance",
        0.0,
        "Constant disturbance torque on the hub (d0 of d0 + a sin(2 pi f t))",
        "N m",
        True,
        **bounds(-1e4, 1e4),
    ),
    ParamSpec(
        "disturbance_amplitude",
        0.0,
        "Amplitude a of the sinusoidal disturbance torque",
        "N m",
        True,
        **bounds(-1e4, 1e4),
    ),
    ParamSpec(
        "disturbance_frequency",
        0.0,
        "Frequency f of the sinusoidal disturbance torque",
        "Hz",
        True,
        **bounds(0.0, 1e4),
    ),
    ParamSpec(
        "friction.coulomb",
        0.0,
        "Coulomb friction torque on the hub, coulomb sgn(d theta_c / dt)",
        "N m",
        True,
        **bounds(0.0, 1e4),
    ),
    ParamSpec(
        "friction.viscous",
        0.0,
        "Viscous friction on the hub, viscous d theta_c / dt",
        "N m s/rad",
        True,
        **bounds(0.0, 1e4),
    ),
    ParamSpec(
        "friction.stiction",
        0.0,
        "Breakaway torque of a stuck hub (0: equal to friction.coulomb; else >= it)",
        "N m",
        True,
        **bounds(0.0, 1e4),
    ),
    ParamSpec(
        "delay",
        0.0,
        "Input delay: the command of sample k acts from t_k + delay h (offline and lockstep; "
        "realtime uses the real arrival times)",
        "samples",
        True,
        **bounds(0.0, 100.0),
    ),
    ParamSpec(
        "substeps",
        20,
        "Sub-steps per period for Coulomb friction, delays and realtime arrival times",
        "",
        True,
        **bounds(1, 1000),
    ),
    ParamSpec("seed", 0, "Seed of the measurement noise", "", True, **bounds(0, 2**32 - 1)),
    ParamSpec(
        "faults.late_probability",
        0.0,
        "Offline and lockstep: probability per period that the command misses its tick and "
        "arrives 1..faults.late_periods periods later (uniform); later commands queue behind it, "
        "as on an in-order channel",
        "",
        True,
        **bounds(0.0, 1.0),
    ),
    ParamSpec(
        "faults.late_periods",
        3,
        "Largest extra delay of a late command",
        "periods",
        True,
        **bounds(1, 1000),
    ),
    ParamSpec(
        "faults.lost_probability",
        0.0,
        "Offline and lockstep: probability per period that the command never arrives (the "
        "driver holds the previous one)",
        "",
        True,
        **bounds(0.0, 1.0),
    ),
    ParamSpec(
        "faults.stall_period",
        0.0,
        "Offline: the controller stalls every this long (0: never), as a process preempted or "
        "stopped; it then steps its observer through the measurements that waited and answers "
        "only the newest (fo_smc's no-burst rule)",
        "s",
        True,
        **bounds(0.0, 3600.0),
    ),
    ParamSpec(
        "faults.stall_duration",
        0.0,
        "Offline: how long each stall lasts",
        "s",
        True,
        **bounds(0.0, 10.0),
    ),
    ParamSpec(
        "faults.seed",
        0,
        "Seed of the late and lost draws",
        "",
        True,
        **bounds(0, 2**32 - 1),
    ),
    ParamSpec(
        "duration",
        0.0,
        "Stop after this much simulated time (0: run until stopped)",
        "s",
        True,
        **bounds(0.0, 1e6),
    ),
    ParamSpec(
        "lockstep_timeout",
        5.0,
        "Lockstep: give up waiting for a command after this long (wall clock)",
        "s",
        True,
        **bounds(0.0, 3600.0, lo_open=True),
    ),
    ParamSpec("joints.hub", "hub", "Joint name of theta_c", "", True, nonempty=True),
    ParamSpec("joints.tip", "tip", "Joint name of theta_t", "", True, nonempty=True),
]


#: Process-level real-time settings, the same for both nodes.
RT_PARAMS = [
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
        50,
        "SCHED_FIFO priority for the process (0: normal scheduling). Needs the privilege (an "
        "rtprio limit for the user's group, or CAP_SYS_NICE); without it the node warns once "
        "and runs with normal scheduling",
        "",
        True,
        **bounds(0, 99),
    ),
    ParamSpec(
        "rt.lock_memory",
        True,
        "Lock the process's memory (mlockall), so that the loop never waits for a page; "
        "needs a memlock limit or CAP_IPC_LOCK, else one warning",
        "",
        True,
    ),
    ParamSpec(
        "rt.cpus",
        [-1.0],
        "CPUs to pin the process to; [-1] for no pinning (default)",
        "",
        True,
        **bounds(-1.0, 4096.0),
    ),
]

#: Parameters of the fo_smc node that are not part of the design (executor, safety, real time).
#: The command topic of the controller nodes and plant_sim: a ros2_control forward command
#: controller's (a JointGroupEffortController for torque, another for a voltage interface).
COMMAND_TOPIC = ParamSpec(
    "command_topic",
    "/effort_controller/commands",
    "Where commands go (std_msgs/Float64MultiArray, one value per joint of joints.command): the "
    "ros2_control command interface's controller, /effort_controller/commands for a "
    "JointGroupEffortController, for example /voltage_controller/commands for a voltage "
    "interface (actuator.type dc_motor)",
    "",
    True,
    nonempty=True,
)

FO_SMC_NODE_PARAMS = [
    COMMAND_TOPIC,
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
        "The executor of the node's services, timers and goal/reference topics: 'single' "
        "(SingleThreadedExecutor) or 'events' (rclpy.experimental.EventsExecutor); the "
        "measurements are taken by the loop's own wait set in its own thread either way (with "
        "their publisher GID for the source lock)",
        "",
        True,
        choices=("events", "single"),
    ),
    ParamSpec(
        "publish_signals",
        True,
        "Publish ~/signals for recording and plotting (only while a subscriber is matched)",
        "",
        True,
    ),
    ParamSpec(
        "signals_batch",
        10,
        "Samples per ~/signals message (std_msgs/Float64MultiArray, a samples x columns matrix "
        "of stamp and signals; docs/ros-interface.md): 10 at 1 kHz is 100 messages a second, "
        "every sample kept",
        "samples",
        True,
        **bounds(1, 1000),
    ),
    ParamSpec(
        "safety.hold_window",
        0.25,
        "Wall clock: the window over which the loop's hold is judged (answers later than one "
        "period beyond the transport's, or withheld after a stall); 0 disables the check",
        "s",
        True,
        **bounds(0.0, 60.0),
    ),
    ParamSpec(
        "safety.hold_limit",
        0.5,
        "Brake to rest and stop when more than this share of the window's answers was late or "
        "withheld (the design is verified with the command one period late, no more); a "
        "WARNING beyond 10 %",
        "",
        True,
        **bounds(0.0, 1.0),
    ),
    ParamSpec(
        "safety.watchdog_periods",
        10,
        "Command the safe torque when no valid measurement arrived for this many control periods",
        "periods",
        True,
        **bounds(1, 100000),
    ),
    ParamSpec(
        "safety.reinit_after",
        0.1,
        "After a watchdog trip, restart the observer from the rest state only if the gap was "
        "longer than this",
        "s",
        True,
        **bounds(0.0, 3600.0),
    ),
    ParamSpec(
        "safety.source_timeout",
        0.5,
        "Move the lock to another publisher of the hub/tip joints only after the locked one was "
        "silent this long (a restarted driver takes longer; a stall must not hand the arm over)",
        "s",
        True,
        **bounds(0.001, 3600.0),
    ),
    ParamSpec(
        "safety.safe_torque",
        0.0,
        "Torque commanded by the watchdog, a safe stop and deactivation",
        "N m",
        True,
        **bounds(-1e4, 1e4),
    ),
    ParamSpec(
        "safety.max_jump",
        0.5,
        "Reject a measurement that moved more than this since the previous one",
        "rad",
        True,
        **bounds(0.0, 1000.0, lo_open=True),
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
        "measurement.source_node",
        "plant_sim",
        "The node whose /joint_states are the arm's (its name, or /namespace/name): plant_sim, "
        "or on hardware your driver (for example joint_state_broadcaster); the source lock goes "
        "only to its publisher and never elsewhere. Empty: no name; refuse to command while "
        "more than one node may send the joints, and stop when a second source appears while "
        "running",
        "",
        True,
    ),
    ParamSpec(
        "measurement.listen_time",
        1.0,
        "With no source node named: listen this long before the first lock for other senders "
        "of the joints (the graph can name a publisher later than its data arrives); nothing is "
        "commanded meanwhile",
        "s",
        True,
        **bounds(0.0, 60.0),
    ),
    ParamSpec(
        "measurement.use_effort",
        True,
        "Correct the observer with the hub torque the driver reports for the past period "
        "(JointState.effort, when present and finite): a late, lost or clamped command then "
        "does not corrupt the estimate (plant_sim and ros2_control effort state interfaces "
        "report it)",
        "",
        True,
    ),
    ParamSpec(
        "measurement.answer_newest_only",
        True,
        "Wall clock: when several measurements wait in the queue (after a stall), step the "
        "observer through all of them and answer only the newest (the others' commands would "
        "reach the driver late, in a burst); false answers every one",
        "",
        True,
    ),
    ParamSpec(
        "monitor.enabled",
        True,
        "Run the consistency monitor (does the arm answer the commands?) and brake to rest on "
        "a fault, a position limit or a runaway (false: the safe torque at once, no monitor)",
        "",
        True,
    ),
    ParamSpec(
        "monitor.disturbance_limit",
        0.0,
        "Stop when the monitor's estimated input disturbance exceeds this (0: 0.8 u_max)",
        "N m",
        True,
        **bounds(0.0, 1e4),
    ),
    ParamSpec(
        "monitor.response_time",
        0.03,
        "Time for the monitor's disturbance estimate to reach 63 % of a step",
        "s",
        True,
        **bounds(0.001, 10.0),
    ),
    ParamSpec(
        "monitor.residual_limit",
        0.025,
        "Stop when the monitor's rigid angle leaves its open-loop prediction from the commands "
        "by more than this within one window",
        "rad",
        True,
        **bounds(0.0, 10.0, lo_open=True),
    ),
    ParamSpec(
        "monitor.window",
        0.05,
        "Window of the open-loop prediction",
        "s",
        True,
        **bounds(0.001, 10.0),
    ),
    ParamSpec(
        "monitor.arm_after",
        0.1,
        "The monitor's trip rules wait this long after a (re)start while its filter converges",
        "s",
        True,
        **bounds(0.0, 10.0),
    ),
    ParamSpec(
        "monitor.noise_std",
        1e-4,
        "Measurement noise the monitor's filter assumes",
        "rad",
        True,
        **bounds(0.0, 1.0, lo_open=True),
    ),
    ParamSpec(
        "monitor.speed_factor",
        2.0,
        "Runaway: stop when the rigid body moves faster than this times the speed the move "
        "needs (a bang-bang move over its distance, plus the reference's speed)",
        "",
        True,
        **bounds(1.0, 1000.0),
    ),
    ParamSpec(
        "monitor.error_margin",
        0.3,
        "Runaway: stop when the tip error exceeds the move's distance by this",
        "rad",
        True,
        **bounds(0.0, 1000.0, lo_open=True),
    ),
    *RT_PARAMS,
    ParamSpec(
        "diagnostics_period",
        1.0,
        "Period of /diagnostics (also published on every change)",
        "s",
        True,
        **bounds(0.0, 3600.0, lo_open=True),
    ),
]

#: Parameters of the plant_sim node that are not part of the plant model.
PLANT_NODE_PARAMS = [
    ParamSpec(
        "executor", "events", "'events' or 'single'", "", True, choices=("events", "single")
    ),
    COMMAND_TOPIC,
    *RT_PARAMS,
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
        "trajectory_file",
        "",
        "Write the ground truth per sample (t, theta, tip angle theta_t, the torque that acted "
        "over the period) as .npz here at exit, for benchmarks and tests ('' for none)",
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
        **bounds(0.0, 3600.0),
    ),
    ParamSpec(
        "command_timing",
        "next_tick",
        "Realtime: when a command acts. 'next_tick': as a ros2_control driver (read, update, "
        "write each tick), the latest command received by a tick acts over the whole next "
        "period, so the answer to measurement k acts from tick k+1 and the torque of each period "
        "is one command (offline: the plant's delay: 1); 'arrival': from the instant it arrives "
        "(delay 0.3..1+ periods, varying). Lockstep ignores it (the plant's delay applies)",
        "",
        True,
        choices=("next_tick", "arrival"),
    ),
    ParamSpec(
        "wait_for_controller",
        10.0,
        "Wait up to this long for a controller on command_topic before starting (0: "
        "start at once)",
        "s",
        True,
        **bounds(0.0, 3600.0),
    ),
    ParamSpec(
        "min_subscribers",
        1,
        "Start only when /joint_states has this many subscribers (controller plus recorders)",
        "",
        True,
        **bounds(0, 1000),
    ),
    ParamSpec(
        "telemetry_batch",
        10,
        "Samples per ~/ground_truth message (std_msgs/Float64MultiArray in the layout of "
        "fo_smc's ~/signals; docs/ros-interface.md), published only while a subscriber is "
        "matched; every sample kept",
        "samples",
        True,
        **bounds(1, 1000),
    ),
    ParamSpec(
        "beam_rate_hz",
        30.0,
        "Rate of ~/beam (visualization_msgs/MarkerArray: the deflected link, its tip and the "
        "reference tip, for RViz and Foxglove; 0: off)",
        "Hz",
        True,
        **bounds(0.0, 1000.0),
    ),
    ParamSpec(
        "beam_points",
        41,
        "Points of the link's LINE_STRIP in ~/beam",
        "",
        True,
        **bounds(20, 10000),
    ),
    ParamSpec(
        "frame_id",
        "world",
        "Frame of ~/beam (the hub at its origin, rotation about z)",
        "",
        True,
        nonempty=True,
    ),
    ParamSpec(
        "beam_reference_topic",
        "/fo_smc/signals",
        "Where ~/beam reads the reference angle (a controller's ~/signals batch with a theta_d "
        "column, std_msgs/Float64MultiArray; '' for no reference marker)",
        "",
        True,
    ),
]


def _by_name(schema: list[ParamSpec], *names: str) -> list[ParamSpec]:
    found = {s.name: s for s in schema}
    return [found[n] for n in names]


#: The excite node (identification): its loop, joints and torque limit as fo_smc's, the
#: excitation law's parameters (flexlink_control.core.excitation) and fo_smc's node parameters
#: (safety, executor, real time).
EXCITE_PARAMS = [
    ParamSpec(
        "rate_hz",
        1000.0,
        "Loop rate; measurements should arrive at this rate",
        "Hz",
        True,
        **bounds(1.0, 1e5),
    ),
    *_by_name(FO_SMC_PARAMS, "control.u_max", "joints.hub", "joints.tip", "joints.command"),
    ParamSpec(
        "excite.kp",
        1.0,
        "Proportional gain of the collocated PD that holds the hub about the set angle",
        "N m/rad",
        True,
        **POSITIVE,
    ),
    ParamSpec("excite.kd", 0.2, "Derivative gain of the PD", "N m s/rad", True, **POSITIVE),
    ParamSpec(
        "excite.derivative_cutoff_hz",
        50.0,
        "Cut-off of the first-order filter on the hub rate of the PD",
        "Hz",
        True,
        **POSITIVE,
    ),
    ParamSpec("excite.set_angle", 0.0, "Hub set angle of the PD", "rad", True, **ANGLE),
    ParamSpec(
        "excite.relative",
        True,
        "The set angle is about the first measured hub angle (true) or absolute (false)",
        "",
        True,
    ),
    ParamSpec(
        "excite.waveform",
        "chirp",
        "Test torque: 'chirp' (logarithmic sweep) or 'multisine' (Schroeder phases)",
        "",
        True,
        choices=("chirp", "multisine"),
    ),
    ParamSpec("excite.f_low", 0.2, "Lowest frequency of the test torque", "Hz", True, **POSITIVE),
    ParamSpec(
        "excite.f_high",
        100.0,
        "Highest frequency of the test torque (below rate_hz / 2)",
        "Hz",
        True,
        **POSITIVE,
    ),
    ParamSpec(
        "excite.amplitude",
        0.3,
        "Peak of the test torque (below control.u_max: the PD needs the rest)",
        "N m",
        True,
        **POSITIVE,
    ),
    ParamSpec(
        "excite.duration",
        20.0,
        "Length of the test torque",
        "s",
        True,
        **bounds(0.0, 3600.0, lo_open=True),
    ),
    ParamSpec(
        "excite.hold_before",
        1.0,
        "PD only, before the test torque",
        "s",
        True,
        **bounds(0.0, 3600.0),
    ),
    ParamSpec(
        "excite.hold_after",
        2.0,
        "PD only, after the test torque; then the node commands the safe torque and exits",
        "s",
        True,
        **bounds(0.0, 3600.0),
    ),
    ParamSpec("excite.lines", 200, "Lines of the multisine", "", True, **bounds(1, 100000)),
]


def _baseline_params() -> list[ParamSpec]:
    from flexlink_control.core.baselines import DEFAULT_BASELINES

    out = [
        ParamSpec(
            "law",
            "lqg",
            "The control law: pd (collocated PD), pd_zv / pd_zvd (with a ZV / ZVD shaper on the "
            "reference), lqg (LQR + Kalman filter), fo_smc, plan_ol / plan_pd (the controller "
            "file's reference.plan_file open loop / with PD on the deviation from the plan)",
            "",
            True,
            choices=("pd", "pd_zv", "pd_zvd", "lqg", "fo_smc", "plan_ol", "plan_pd"),
        ),
        ParamSpec(
            "controller_file",
            "",
            "fo_smc parameters file whose model, rate, torque limit, reference and joints the law "
            "uses ('' for the installed config/fo_smc.yaml)",
            "",
            True,
        ),
    ]
    for law, params in DEFAULT_BASELINES.items():
        for k, v in params.items():
            what, unit = _BASELINE_DOC[k]
            desc = f"{law}: {what}"
            if isinstance(v, bool):
                out.append(ParamSpec(f"{law}.{k}", v, desc, unit, True))
            elif k == "kt":
                out.append(ParamSpec(f"{law}.{k}", float(v), desc, unit, True, **MATRIX))
            else:
                out.append(
                    ParamSpec(
                        f"{law}.{k}",
                        float(v),
                        desc,
                        unit,
                        True,
                        **bounds(0.0, 1e12, lo_open=k != "q_int"),
                    )
                )
    return out


#: What each baseline parameter is (core/baselines.py), and its unit.
_BASELINE_DOC = {
    "kp": (
        "hub angle gain of u = kp (theta_d - theta_c) + kd (theta_d' - theta_c') + "
        "kt (theta_d - theta_t)",
        "N m/rad",
    ),
    "kd": ("hub rate gain (the filtered hub rate)", "N m s/rad"),
    "kt": ("tip angle gain (may be negative)", "N m/rad"),
    "shaper_scale": ("the shaper's design frequency over the model's first mode", ""),
    "q_tip": ("LQR weight on the tip angle", "1/rad^2"),
    "q_rate": ("LQR weight on the tip rate", "s^2/rad^2"),
    "q_modes": ("LQR weight on every modal coordinate and rate", ""),
    "w": ("Kalman filter: process noise on every state", ""),
    "v": ("Kalman filter: measurement noise on both angles", "rad^2"),
    "r": ("LQR weight on the torque", "1/(N m)^2"),
    "integral": ("integral action on the tip error (an integrator state in the LQR)", ""),
    "q_int": ("LQR weight on the integral of the tip error", ""),
}


#: The baseline node: the law, where its arm comes from, and every law's parameters (the
#: defaults are the untuned starts; config/baselines.yaml holds the tuned ones).
BASELINE_PARAMS = _baseline_params()

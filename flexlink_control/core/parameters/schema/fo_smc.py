"""The fo_smc node's parameters: the design (``FO_SMC_PARAMS``, read by the offline tools
from the same file) and the node's own (``FO_SMC_NODE_PARAMS``: executor, safety, real time).
"""

from __future__ import annotations

import math

from flexlink_control.core.model import paper
from flexlink_control.core.parameters.schema.common import (
    ANGLE,
    COMMAND_TOPIC,
    MATRIX,
    MODEL_PARAMS,
    RT_PARAMS,
    TIP_SIGNALS,
)
from flexlink_control.core.parameters.schema.reference import REFERENCE_PARAMS
from flexlink_control.core.params import ParamSpec, bounds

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
        read_only=True,
        **bounds(1, 10),
    ),
    ParamSpec(
        "rate_hz",
        1000.0,
        "Control rate the observer is discretised for; measurements should arrive at this rate",
        unit="Hz",
        read_only=True,
        **bounds(1.0, 1e5),
    ),
    ParamSpec(
        "surface.mode",
        "given",
        "'given' (surface.gamma), 'poles' (surface.poles_real/imag placed in regular form) or "
        "'auto' (the optimal sliding surface of the arm: docs/design.md)",
        read_only=True,
        choices=("given", "poles", "auto"),
    ),
    ParamSpec(
        "surface.auto_speed",
        4.0,
        "surface.mode auto: the tip's convergence rate lambda in units of 1 / T_rigid, T_rigid = "
        "2 sqrt(surface.auto_move J / control.u_max)",
        read_only=True,
        **bounds(0.1, 100.0),
    ),
    ParamSpec(
        "surface.auto_move",
        math.pi / 8,
        "surface.mode auto: the move [rad] whose rigid time-optimal time T_rigid sets the time "
        "scale (the paper's X(0) to pi/4)",
        unit="rad",
        read_only=True,
        **bounds(1e-4, 100.0, lo_open=True),
    ),
    ParamSpec(
        "surface.gamma",
        list(paper.TABLE2["gamma"]),
        "Sliding surface Gamma (paper Table 2)",
        **MATRIX,
    ),
    ParamSpec(
        "surface.poles_real",
        [-10.0, -20.0, -20.0, -40.0, -40.0],
        "Real parts of the sliding-mode poles (surface.mode = poles)",
        unit="1/s",
        **bounds(-1e4, 0.0, hi_open=True),
    ),
    ParamSpec(
        "surface.poles_imag",
        [0.0, 20.0, -20.0, 50.0, -50.0],
        "Imaginary parts of the sliding-mode poles",
        unit="rad/s",
        **bounds(-1e4, 1e4),
    ),
    ParamSpec(
        "surface.k1",
        paper.TABLE2["k1"],
        "Linear reaching gain k1 (paper Table 2)",
        unit="1/s",
        **bounds(0.0, 1e4, lo_open=True),
    ),
    ParamSpec(
        "surface.k2",
        paper.TABLE2["k2"],
        "Switching gain k2 (paper Table 2)",
        **bounds(0.0, 1e3),
    ),
    ParamSpec(
        "observer.time_domain",
        "continuous",
        "'continuous' (N Hurwitz in 1/s, discretised by ZOH at rate_hz) or 'discrete' (N Schur, "
        "for rate_hz only)",
        read_only=True,
        choices=("continuous", "discrete"),
    ),
    ParamSpec("observer.order", 5, "Observer order v", read_only=True, **bounds(1, 40)),
    ParamSpec(
        "observer.disturbance",
        True,
        "Estimate a constant matched disturbance torque d (design model augmented with d' = 0, "
        "observer for [F1 x - d; Gamma x]) so that the law cancels it; order v = 2 n + 1",
        read_only=True,
    ),
    ParamSpec(
        "observer.N",
        DEFAULT_N,
        "Observer matrix N (v x v, row-major; 1/s when continuous)",
        **MATRIX,
    ),
    ParamSpec("observer.L", DEFAULT_L, "Observer gain L (v x 2, row-major)", **MATRIX),
    ParamSpec(
        "observer.G", [], "G (2 x 2); empty: computed from N and L", read_only=True, **MATRIX
    ),
    ParamSpec(
        "observer.D", [], "D (2 x v); empty: computed from N and L", read_only=True, **MATRIX
    ),
    ParamSpec("observer.H", [], "H (v x 1); empty: computed as T B", read_only=True, **MATRIX),
    ParamSpec(
        "observer.T",
        [],
        "T (v x 2n+2); empty: solved from T A - N T = L C",
        read_only=True,
        **MATRIX,
    ),
    ParamSpec(
        "verify.truth_modes",
        5,
        "Modes of the truth model the closed loop is checked against when the design loads (0: "
        "skip)",
        read_only=True,
        **bounds(0, 20),
    ),
    ParamSpec(
        "verify.require_truth_stable",
        True,
        "Refuse a design whose linear closed loop with the truth model is not stable",
        read_only=True,
    ),
    ParamSpec(
        "verify.require_delay_stable",
        True,
        "Refuse a design whose closed loop (truth model) is unstable when the command reaches "
        "the plant one period late",
        read_only=True,
    ),
    ParamSpec(
        "verify.require_friction_stable",
        False,
        "Refuse a design whose closed loop (truth model) is unstable for some viscous hub "
        "damping: such a loop hunts (a limit cycle) under Coulomb friction on the hub",
        read_only=True,
    ),
    ParamSpec(
        "verify.sensor_noise",
        [0.0, 0.0],
        "The sensors' noise std on theta_c and on the tip channel, what the design is judged at "
        "(flexlink identify measures it from the fit's residuals): flexlink tune weighs the "
        "command noise it causes by default and flexlink design reports it; 0: ideal sensors",
        unit="rad (tip channel: its unit)",
        read_only=True,
        **bounds(0.0, 10.0),
        length=2,
    ),
    ParamSpec(
        "control.u_max",
        paper.U_MAX,
        "Command limit: the torque (paper: within +-0.5 N m), or the voltage with actuator.type "
        "dc_motor",
        unit="N m | V",
        read_only=True,
        **bounds(0.0, 1e4, lo_open=True),
    ),
    ParamSpec(
        "control.boundary_layer",
        0.0,
        "Boundary layer phi of sat(sigma/phi); 0 uses sgn(sigma)",
        **bounds(0.0, 1e3),
    ),
    ParamSpec(
        "control.rate_limit",
        0.0,
        "Largest torque change per sample; 0 for none",
        unit="N m/sample",
        **bounds(0.0, 1e4),
    ),
    ParamSpec(
        "control.dither_amplitude",
        0.0,
        "Amplitude of a sinusoidal dither added to the command (the observer is told it): a hub "
        "with Coulomb friction and stiction below it never sticks, so its friction acts like "
        "viscous damping and the loop does not hunt (docs/design.md, 'Friction: dither'); 0 "
        "for none. About 2x the hub's stiction (flexlink identify estimates the Coulomb part)",
        unit="N m | V",
        **bounds(0.0, 1e4),
    ),
    ParamSpec(
        "control.dither_frequency",
        100.0,
        "Frequency of the dither, well above the modes the design controls and below the "
        "Nyquist frequency (one period in whole samples: rate_hz / dither_frequency rounded)",
        unit="Hz",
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
        unit="N m | V",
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
        unit="periods",
        **bounds(-1, 100),
    ),
    *REFERENCE_PARAMS,
    ParamSpec(
        "joints.hub",
        "hub",
        "Joint name of the clamped (hub) angle theta_c in JointState",
        read_only=True,
        nonempty=True,
    ),
    ParamSpec(
        "joints.tip",
        "tip",
        "Joint name of the tip angle theta_t in JointState",
        read_only=True,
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
        read_only=True,
        choices=TIP_SIGNALS,
    ),
    ParamSpec(
        "joints.command",
        ["hub"],
        "Joint names of the command array (the hub torque goes in the hub's slot, 0 elsewhere)",
        read_only=True,
        nonempty=True,
    ),
]


#: Parameters of the fo_smc node that are not part of the design (executor, safety, real time).
FO_SMC_NODE_PARAMS = [
    COMMAND_TOPIC,
    ParamSpec(
        "autostart",
        True,
        "Configure and activate at start-up (a plain ros2 run just works)",
        read_only=True,
    ),
    ParamSpec(
        "executor",
        "single",
        "The executor of the node's services, timers and goal/reference topics: 'single' "
        "(SingleThreadedExecutor) or 'events' (rclpy.experimental.EventsExecutor); the "
        "measurements are taken by the loop's own wait set in its own thread either way (with "
        "their publisher GID for the source lock)",
        read_only=True,
        choices=("events", "single"),
    ),
    ParamSpec(
        "publish_signals",
        True,
        "Publish ~/signals for recording and plotting (only while a subscriber is matched)",
        read_only=True,
    ),
    ParamSpec(
        "signals_batch",
        10,
        "Samples per ~/signals message (std_msgs/Float64MultiArray, a samples x columns matrix "
        "of stamp and signals; docs/ros-interface.md): 10 at 1 kHz is 100 messages a second, "
        "every sample kept",
        unit="samples",
        read_only=True,
        **bounds(1, 1000),
    ),
    ParamSpec(
        "safety.hold_window",
        0.25,
        "Wall clock: the window over which the loop's hold is judged (answers later than the "
        "design allows beyond the transport's, or withheld after a stall); 0 disables the check",
        unit="s",
        read_only=True,
        **bounds(0.0, 60.0),
    ),
    ParamSpec(
        "safety.hold_limit",
        0.5,
        "Brake to rest and stop when more than this share of the window's answers was late or "
        "withheld; late: more than one period beyond the answer in time, or two where the "
        "design is stable with the command up to three periods late (Design.late_periods); a "
        "WARNING beyond 10 %",
        read_only=True,
        **bounds(0.0, 1.0),
    ),
    ParamSpec(
        "safety.watchdog_periods",
        10,
        "Command the safe torque when no valid measurement arrived for this many control periods",
        unit="periods",
        read_only=True,
        **bounds(1, 100000),
    ),
    ParamSpec(
        "safety.reinit_after",
        0.1,
        "After a watchdog trip, restart the observer from the rest state only if the gap was "
        "longer than this",
        unit="s",
        read_only=True,
        **bounds(0.0, 3600.0),
    ),
    ParamSpec(
        "safety.source_timeout",
        0.5,
        "Move the lock to another publisher of the hub/tip joints only after the locked one was "
        "silent this long (a restarted driver takes longer; a stall must not hand the arm over)",
        unit="s",
        read_only=True,
        **bounds(0.001, 3600.0),
    ),
    ParamSpec(
        "safety.safe_torque",
        0.0,
        "Torque commanded by the watchdog, a safe stop and deactivation",
        unit="N m",
        read_only=True,
        **bounds(-1e4, 1e4),
    ),
    ParamSpec(
        "safety.max_jump",
        0.5,
        "Reject a measurement that moved more than this since the previous one",
        unit="rad",
        read_only=True,
        **bounds(0.0, 1000.0, lo_open=True),
    ),
    ParamSpec(
        "safety.tip_limits",
        [-math.pi, math.pi],
        "Safe stop (latched until re-activation) when theta_t leaves [min, max]",
        unit="rad",
        read_only=True,
        **ANGLE,
        length=2,
    ),
    ParamSpec(
        "safety.hub_limits",
        [-1000.0, 1000.0],
        "Safe stop when theta_c leaves [min, max] (default: effectively none)",
        unit="rad",
        read_only=True,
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
        read_only=True,
    ),
    ParamSpec(
        "measurement.listen_time",
        1.0,
        "With no source node named: listen this long before the first lock for other senders "
        "of the joints (the graph can name a publisher later than its data arrives); nothing is "
        "commanded meanwhile",
        unit="s",
        read_only=True,
        **bounds(0.0, 60.0),
    ),
    ParamSpec(
        "measurement.use_effort",
        True,
        "Correct the observer with the hub torque the driver reports for the past period "
        "(JointState.effort, when present and finite): a late, lost or clamped command then "
        "does not corrupt the estimate (plant_sim and ros2_control effort state interfaces "
        "report it)",
        read_only=True,
    ),
    ParamSpec(
        "measurement.answer_newest_only",
        True,
        "Wall clock: when several measurements wait in the queue (after a stall), step the "
        "observer through all of them and answer only the newest (the others' commands would "
        "reach the driver late, in a burst); false answers every one",
        read_only=True,
    ),
    ParamSpec(
        "monitor.enabled",
        True,
        "Run the consistency monitor (does the arm answer the commands?) and brake to rest on "
        "a fault, a position limit or a runaway (false: the safe torque at once, no monitor)",
        read_only=True,
    ),
    ParamSpec(
        "monitor.disturbance_limit",
        0.0,
        "Stop when the monitor's estimated input disturbance exceeds this (0: 0.8 u_max)",
        unit="N m",
        read_only=True,
        **bounds(0.0, 1e4),
    ),
    ParamSpec(
        "monitor.response_time",
        0.03,
        "Time for the monitor's disturbance estimate to reach 63 % of a step",
        unit="s",
        read_only=True,
        **bounds(0.001, 10.0),
    ),
    ParamSpec(
        "monitor.residual_limit",
        0.025,
        "Stop when the monitor's rigid angle leaves its open-loop prediction from the commands "
        "by more than this within one window",
        unit="rad",
        read_only=True,
        **bounds(0.0, 10.0, lo_open=True),
    ),
    ParamSpec(
        "monitor.window",
        0.05,
        "Window of the open-loop prediction",
        unit="s",
        read_only=True,
        **bounds(0.001, 10.0),
    ),
    ParamSpec(
        "monitor.freeze_motion",
        0.003,
        "Stop when a reading repeats while the commands predict more motion within the window",
        unit="rad",
        read_only=True,
        **bounds(0.0, 10.0, lo_open=True),
    ),
    ParamSpec(
        "monitor.freeze_window",
        0.05,
        "The time within which monitor.freeze_motion is judged",
        unit="s",
        read_only=True,
        **bounds(0.001, 10.0),
    ),
    ParamSpec(
        "monitor.freeze_drift",
        0.02,
        "Stop when the commands' change predicts more motion than this (frozen near rest)",
        unit="rad",
        read_only=True,
        **bounds(0.0, 10.0, lo_open=True),
    ),
    ParamSpec(
        "monitor.hub_friction",
        0.0,
        "The command's change that a hub held by friction does not move under (its breakaway, "
        "with the dither and the friction compensation that ride on the command): "
        "monitor.freeze_drift counts only the commands' change beyond it (a hub held by "
        "friction is not a frozen source); flexlink identify --configs writes the measured one",
        unit="N m",
        read_only=True,
        **bounds(0.0, 1e4),
    ),
    ParamSpec(
        "monitor.arm_after",
        0.1,
        "The monitor's trip rules wait this long after a (re)start while its filter converges",
        unit="s",
        read_only=True,
        **bounds(0.0, 10.0),
    ),
    ParamSpec(
        "monitor.noise_std",
        1e-4,
        "Measurement noise the monitor's filter assumes",
        unit="rad",
        read_only=True,
        **bounds(0.0, 1.0, lo_open=True),
    ),
    ParamSpec(
        "monitor.speed_factor",
        2.0,
        "Runaway: stop when the rigid body moves faster than this times the speed the move "
        "needs (a bang-bang move over its distance, plus the reference's speed)",
        read_only=True,
        **bounds(1.0, 1000.0),
    ),
    ParamSpec(
        "monitor.error_margin",
        0.3,
        "Runaway: stop when the tip error exceeds the move's distance by this",
        unit="rad",
        read_only=True,
        **bounds(0.0, 1000.0, lo_open=True),
    ),
    *RT_PARAMS,
    ParamSpec(
        "diagnostics_period",
        1.0,
        "Period of /diagnostics (also published on every change)",
        unit="s",
        read_only=True,
        **bounds(0.0, 3600.0, lo_open=True),
    ),
]

"""plant_sim's parameters: the truth model (``PLANT_PARAMS``, read by the offline tools from
the same file) and the node's own (``PLANT_NODE_PARAMS``).
"""

from __future__ import annotations

from flexlink_control.core.model import paper
from flexlink_control.core.parameters.schema.common import (
    ANGLE,
    COMMAND_TOPIC,
    MODEL_PARAMS,
    RT_PARAMS,
    TIP_SIGNALS,
)
from flexlink_control.core.params import ParamSpec, bounds

PLANT_PARAMS = MODEL_PARAMS + [
    ParamSpec(
        "model.modes",
        5,
        "Number of simulated modes (truth model)",
        read_only=True,
        **bounds(1, 20),
    ),
    ParamSpec(
        "rate_hz",
        1000.0,
        "Simulation and publishing rate",
        unit="Hz",
        read_only=True,
        **bounds(1.0, 1e5),
    ),
    ParamSpec(
        "timing",
        "realtime",
        "'realtime' (wall clock, latest command held) or 'lockstep' (wait for the answer to each "
        "measurement, publish /clock)",
        read_only=True,
        choices=("realtime", "lockstep"),
    ),
    ParamSpec(
        "initial_state",
        list(paper.X0),
        "Initial state X(0) = [theta, p_1..p_n, theta', p_1'..p_n'] (paper), zero-padded",
        unit="rad, rad/s",
        read_only=True,
        **ANGLE,
    ),
    ParamSpec(
        "u_max",
        paper.U_MAX,
        "Actuator saturation: the torque, or the voltage with actuator.type dc_motor",
        unit="N m | V",
        read_only=True,
        **bounds(0.0, 1e4, lo_open=True),
    ),
    ParamSpec(
        "noise_std",
        [0.0, 0.0],
        "Measurement noise standard deviation on theta_c, theta_t",
        unit="rad",
        read_only=True,
        **bounds(0.0, 10.0),
        length=2,
    ),
    ParamSpec(
        "quantization",
        [0.0, 0.0],
        "Encoder resolution of theta_c, theta_t (0: none)",
        unit="rad",
        read_only=True,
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
        read_only=True,
        choices=TIP_SIGNALS,
    ),
    ParamSpec(
        "disturbance",
        0.0,
        "Constant disturbance torque on the hub (d0 of d0 + a sin(2 pi f t))",
        unit="N m",
        read_only=True,
        **bounds(-1e4, 1e4),
    ),
    ParamSpec(
        "disturbance_amplitude",
        0.0,
        "Amplitude a of the sinusoidal disturbance torque",
        unit="N m",
        read_only=True,
        **bounds(-1e4, 1e4),
    ),
    ParamSpec(
        "disturbance_frequency",
        0.0,
        "Frequency f of the sinusoidal disturbance torque",
        unit="Hz",
        read_only=True,
        **bounds(0.0, 1e4),
    ),
    ParamSpec(
        "friction.coulomb",
        0.0,
        "Coulomb friction torque on the hub, coulomb sgn(d theta_c / dt)",
        unit="N m",
        read_only=True,
        **bounds(0.0, 1e4),
    ),
    ParamSpec(
        "friction.viscous",
        0.0,
        "Viscous friction on the hub, viscous d theta_c / dt",
        unit="N m s/rad",
        read_only=True,
        **bounds(0.0, 1e4),
    ),
    ParamSpec(
        "friction.stiction",
        0.0,
        "Breakaway torque of a stuck hub (0: equal to friction.coulomb; else >= it)",
        unit="N m",
        read_only=True,
        **bounds(0.0, 1e4),
    ),
    ParamSpec(
        "delay",
        0.0,
        "Input delay: the command of sample k acts from t_k + delay h (offline and lockstep; "
        "realtime uses the real arrival times)",
        unit="samples",
        read_only=True,
        **bounds(0.0, 100.0),
    ),
    ParamSpec(
        "substeps",
        20,
        "Sub-steps per period for Coulomb friction, delays and realtime arrival times",
        read_only=True,
        **bounds(1, 1000),
    ),
    ParamSpec("seed", 0, "Seed of the measurement noise", read_only=True, **bounds(0, 2**32 - 1)),
    ParamSpec(
        "faults.late_probability",
        0.0,
        "Offline and lockstep: probability per period that the command misses its tick and "
        "arrives 1..faults.late_periods periods later (uniform); later commands queue behind it, "
        "as on an in-order channel",
        read_only=True,
        **bounds(0.0, 1.0),
    ),
    ParamSpec(
        "faults.late_periods",
        3,
        "Largest extra delay of a late command",
        unit="periods",
        read_only=True,
        **bounds(1, 1000),
    ),
    ParamSpec(
        "faults.lost_probability",
        0.0,
        "Offline and lockstep: probability per period that the command never arrives (the "
        "driver holds the previous one)",
        read_only=True,
        **bounds(0.0, 1.0),
    ),
    ParamSpec(
        "faults.stall_period",
        0.0,
        "Offline: the controller stalls every this long (0: never), as a process preempted or "
        "stopped; it then steps its observer through the measurements that waited and answers "
        "only the newest (fo_smc's no-burst rule)",
        unit="s",
        read_only=True,
        **bounds(0.0, 3600.0),
    ),
    ParamSpec(
        "faults.stall_duration",
        0.0,
        "Offline: how long each stall lasts",
        unit="s",
        read_only=True,
        **bounds(0.0, 10.0),
    ),
    ParamSpec(
        "faults.seed",
        0,
        "Seed of the late and lost draws",
        read_only=True,
        **bounds(0, 2**32 - 1),
    ),
    ParamSpec(
        "duration",
        0.0,
        "Stop after this much simulated time (0: run until stopped)",
        unit="s",
        read_only=True,
        **bounds(0.0, 1e6),
    ),
    ParamSpec(
        "lockstep_timeout",
        5.0,
        "Lockstep: give up waiting for a command after this long (wall clock)",
        unit="s",
        read_only=True,
        **bounds(0.0, 3600.0, lo_open=True),
    ),
    ParamSpec("joints.hub", "hub", "Joint name of theta_c", read_only=True, nonempty=True),
    ParamSpec("joints.tip", "tip", "Joint name of theta_t", read_only=True, nonempty=True),
]


#: Parameters of the plant_sim node that are not part of the plant model.
PLANT_NODE_PARAMS = [
    ParamSpec(
        "executor", "events", "'events' or 'single'", read_only=True, choices=("events", "single")
    ),
    COMMAND_TOPIC,
    *RT_PARAMS,
    ParamSpec(
        "stats_file",
        "",
        "Write loop statistics as JSON here at exit ('' for none)",
        read_only=True,
    ),
    ParamSpec(
        "latency_file",
        "",
        "Write per-sample publish times and command latencies (.npz) here at exit ('' for none)",
        read_only=True,
    ),
    ParamSpec(
        "trajectory_file",
        "",
        "Write the ground truth per sample (t, theta, tip angle theta_t, hub angle theta_c, the "
        "torque that acted over the period) as .npz here at exit, for benchmarks and tests ('' "
        "for none)",
        read_only=True,
    ),
    ParamSpec(
        "command_timeout",
        0.0,
        "Apply zero torque when no command arrived for this long, as a safe driver does (0: hold "
        "the last command forever, as a JointGroupEffortController)",
        unit="s",
        read_only=True,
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
        read_only=True,
        choices=("next_tick", "arrival"),
    ),
    ParamSpec(
        "wait_for_controller",
        10.0,
        "Wait up to this long for a controller on command_topic before starting (0: "
        "start at once)",
        unit="s",
        read_only=True,
        **bounds(0.0, 3600.0),
    ),
    ParamSpec(
        "min_subscribers",
        1,
        "Start only when /joint_states has this many subscribers (controller plus recorders)",
        read_only=True,
        **bounds(0, 1000),
    ),
    ParamSpec(
        "telemetry_batch",
        10,
        "Samples per ~/ground_truth message (std_msgs/Float64MultiArray in the layout of "
        "fo_smc's ~/signals; docs/ros-interface.md), published only while a subscriber is "
        "matched; every sample kept",
        unit="samples",
        read_only=True,
        **bounds(1, 1000),
    ),
    ParamSpec(
        "beam_rate_hz",
        30.0,
        "Rate of ~/beam (visualization_msgs/MarkerArray: the deflected link, its tip and the "
        "reference tip, for RViz and Foxglove; 0: off)",
        unit="Hz",
        read_only=True,
        **bounds(0.0, 1000.0),
    ),
    ParamSpec(
        "beam_points",
        41,
        "Points of the link's LINE_STRIP in ~/beam",
        read_only=True,
        **bounds(20, 10000),
    ),
    ParamSpec(
        "frame_id",
        "world",
        "Frame of ~/beam (the hub at its origin, rotation about z)",
        read_only=True,
        nonempty=True,
    ),
    ParamSpec(
        "beam_reference_topic",
        "/fo_smc/signals",
        "Where ~/beam reads the reference angle (a controller's ~/signals batch with a theta_d "
        "column, std_msgs/Float64MultiArray; '' for no reference marker), subscribed only while "
        "~/beam has a subscriber",
        read_only=True,
    ),
]

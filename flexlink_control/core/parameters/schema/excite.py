"""The excite node's parameters (identification)."""

from __future__ import annotations

from flexlink_control.core.parameters.schema.common import ANGLE, POSITIVE, by_name
from flexlink_control.core.parameters.schema.fo_smc import FO_SMC_PARAMS
from flexlink_control.core.params import ParamSpec, bounds

#: The excite node (identification): its loop, joints and torque limit as fo_smc's, the
#: excitation law's parameters (flexlink_control.core.laws.excitation) and fo_smc's node parameters
#: (safety, executor, real time).
EXCITE_PARAMS = [
    ParamSpec(
        "rate_hz",
        1000.0,
        "Loop rate; measurements should arrive at this rate",
        unit="Hz",
        read_only=True,
        **bounds(1.0, 1e5),
    ),
    *by_name(FO_SMC_PARAMS, "control.u_max", "joints.hub", "joints.tip", "joints.command"),
    ParamSpec(
        "excite.kp",
        1.0,
        "Proportional gain of the collocated PD that holds the hub about the set angle",
        unit="N m/rad",
        read_only=True,
        **POSITIVE,
    ),
    ParamSpec(
        "excite.kd", 0.2, "Derivative gain of the PD", unit="N m s/rad", read_only=True, **POSITIVE
    ),
    ParamSpec(
        "excite.derivative_cutoff_hz",
        50.0,
        "Cut-off of the first-order filter on the hub rate of the PD",
        unit="Hz",
        read_only=True,
        **POSITIVE,
    ),
    ParamSpec(
        "excite.set_angle", 0.0, "Hub set angle of the PD", unit="rad", read_only=True, **ANGLE
    ),
    ParamSpec(
        "excite.relative",
        True,
        "The set angle is about the first measured hub angle (true) or absolute (false)",
        read_only=True,
    ),
    ParamSpec(
        "excite.waveform",
        "chirp",
        "Test torque: 'chirp' (logarithmic sweep) or 'multisine' (Schroeder phases); "
        "'friction': the friction experiment instead (breakaway ramps, cruises at "
        "excite.friction_speeds; flexlink identify --friction)",
        read_only=True,
        choices=("chirp", "multisine", "friction"),
    ),
    ParamSpec(
        "excite.f_low",
        0.2,
        "Lowest frequency of the test torque",
        unit="Hz",
        read_only=True,
        **POSITIVE,
    ),
    ParamSpec(
        "excite.f_high",
        100.0,
        "Highest frequency of the test torque (below rate_hz / 2)",
        unit="Hz",
        read_only=True,
        **POSITIVE,
    ),
    ParamSpec(
        "excite.amplitude",
        0.3,
        "Peak of the test torque (below control.u_max: the PD needs the rest)",
        unit="N m",
        read_only=True,
        **POSITIVE,
    ),
    ParamSpec(
        "excite.duration",
        20.0,
        "Length of the test torque",
        unit="s",
        read_only=True,
        **bounds(0.0, 3600.0, lo_open=True),
    ),
    ParamSpec(
        "excite.hold_before",
        1.0,
        "PD only, before the test torque",
        unit="s",
        read_only=True,
        **bounds(0.0, 3600.0),
    ),
    ParamSpec(
        "excite.hold_after",
        2.0,
        "PD only, after the test torque; then the node commands the safe torque and exits",
        unit="s",
        read_only=True,
        **bounds(0.0, 3600.0),
    ),
    ParamSpec("excite.lines", 200, "Lines of the multisine", read_only=True, **bounds(1, 100000)),
    ParamSpec(
        "excite.friction_speeds",
        [0.08, 0.16, 0.24],
        "Friction experiment: the hub speeds of its cruises, each way (slow enough for the "
        "arm's room: the travel is speed x (friction_cruise_time + friction_accel_time))",
        unit="rad/s",
        read_only=True,
        **bounds(0.0, 100.0, lo_open=True),
    ),
    ParamSpec(
        "excite.friction_cruise_time",
        3.0,
        "Friction experiment: each cruise's time at its speed (travel: speed x (this + "
        "friction_accel_time))",
        unit="s",
        read_only=True,
        **bounds(0.0, 100.0, lo_open=True),
    ),
    ParamSpec(
        "excite.friction_accel_time",
        1.0,
        "Friction experiment: the time a cruise takes to reach its speed and to leave it",
        unit="s",
        read_only=True,
        **bounds(0.0, 100.0, lo_open=True),
    ),
    ParamSpec(
        "excite.friction_kp",
        3.0,
        "Friction experiment: the PD's proportional gain along the cruises",
        unit="N m/rad",
        read_only=True,
        **POSITIVE,
    ),
    ParamSpec(
        "excite.friction_kd",
        1.0,
        "Friction experiment: the PD's rate gain along the cruises",
        unit="N m s/rad",
        read_only=True,
        **POSITIVE,
    ),
    ParamSpec(
        "excite.friction_cutoff_hz",
        5.0,
        "Friction experiment: the cut-off of the PD's hub rate filter (an encoder's steps "
        "make the rate noisy)",
        unit="Hz",
        read_only=True,
        **POSITIVE,
    ),
    ParamSpec(
        "excite.friction_settle",
        1.5,
        "Friction experiment: the PD holds this long before each step (the link settles)",
        unit="s",
        read_only=True,
        **bounds(0.0, 100.0),
    ),
    ParamSpec(
        "excite.friction_repeats",
        2,
        "Friction experiment: breakaway ramps each way",
        read_only=True,
        **bounds(1, 100),
    ),
    ParamSpec(
        "excite.breakaway_rate",
        0.003,
        "Friction experiment: the torque ramp of a breakaway search (the PD off); slower is "
        "closer (the hub must move one encoder step before it is seen)",
        unit="N m/s",
        read_only=True,
        **POSITIVE,
    ),
    ParamSpec(
        "excite.breakaway_motion",
        0.0002,
        "Friction experiment: the hub's motion the ramp's way that ends a breakaway search "
        "(below the encoder's step: its first step)",
        unit="rad",
        read_only=True,
        **POSITIVE,
    ),
    ParamSpec(
        "excite.breakaway_quiet",
        1.0,
        "Friction experiment: a breakaway ramp starts once the hub's reading has not changed "
        "for this long (a ringing link pushes the hub), or after ten times this",
        unit="s",
        read_only=True,
        **POSITIVE,
    ),
    ParamSpec(
        "excite.breakaway_max",
        0.1,
        "Friction experiment: a breakaway search gives up at this torque (below control.u_max)",
        unit="N m",
        read_only=True,
        **POSITIVE,
    ),
]

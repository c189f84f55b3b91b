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
        "Test torque: 'chirp' (logarithmic sweep) or 'multisine' (Schroeder phases)",
        read_only=True,
        choices=("chirp", "multisine"),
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
]

"""fo_smc's reference parameters (``reference.*``): the scenarios' references, the planned moves
and the re-planned move.
"""

from __future__ import annotations

from flexlink_control.core.model import paper
from flexlink_control.core.parameters.schema.common import ANGLE
from flexlink_control.core.params import ParamSpec, bounds

__all__ = ["REFERENCE_PARAMS"]

REFERENCE_PARAMS = [
    ParamSpec(
        "reference.mode",
        "regulation",
        "Reference: regulation | tracking | step | ramp | topic | planned (the move of "
        "reference.plan_file, made by 'flexlink plan')",
        choices=("regulation", "tracking", "step", "ramp", "topic", "planned"),
    ),
    ParamSpec("reference.target", paper.TARGET, "Target angle (paper: pi/4)", unit="rad", **ANGLE),
    ParamSpec("reference.initial", 0.0, "Initial angle for step and ramp", unit="rad", **ANGLE),
    ParamSpec("reference.step_time", 0.0, "Time of the step", unit="s", **bounds(0.0, 1e6)),
    ParamSpec("reference.rate", 0.5, "Ramp rate", unit="rad/s", **bounds(-100.0, 100.0)),
    ParamSpec(
        "reference.feedforward",
        "rigid",
        "Reference state x_d: rigid (the paper's: the link straight on theta_d) | quasi_static "
        "(with the modes' deflection under the torque J theta_d'', the truth modes' taken off "
        "the measurement; for tracking, docs/design.md)",
        choices=("rigid", "quasi_static"),
    ),
    ParamSpec(
        "reference.plan_file",
        "",
        "With reference.mode planned: the plan file of 'flexlink plan' (its state is x_d, its "
        "torque the feedforward; time from the first measurement); '' in fo_smc: hold the first "
        "measured angle and plan a move to every goal on ~/goal",
    ),
    ParamSpec(
        "reference.replan",
        False,
        "With reference.mode planned and a plan file: re-plan the move for the arm it meets "
        "(the plan open loop for reference.replan_identify, the arm fitted in the planner "
        "process, the rest planned for it and switched in reference.replan_handover later; "
        "docs/design.md)",
        read_only=True,
    ),
    ParamSpec(
        "reference.replan_identify",
        0.2,
        "The re-planned move's identification window: the plan's torques open loop",
        unit="s",
        read_only=True,
        **bounds(0.0, 10.0, lo_open=True),
    ),
    ParamSpec(
        "reference.replan_handover",
        0.3,
        "From the end of the identification to the switch: the fit's time budget (on the wall "
        "clock a slower fit takes a later slot, every 0.1 s for 0.9 s more, and beyond them is "
        "dropped: the plan as made goes on; offline and in lockstep the first, waited for)",
        unit="s",
        read_only=True,
        **bounds(0.0, 10.0),
    ),
    ParamSpec(
        "reference.plan_margin",
        0.2,
        "Torque margin of the moves fo_smc plans for goals: within u_max (1 - margin), so that "
        "the feedback keeps authority (docs/design.md)",
        **bounds(0.0, 0.95),
    ),
]

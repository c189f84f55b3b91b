"""FO-SMC against the baselines on the same arm: scenarios, fair tuning, the comparison.

Every law (:data:`~flexlink_control.core.laws.baselines.LAWS`) is built from the same controller
parameters file (model, rate, torque limit, reference) plus its own parameters
(``config/baselines.yaml``), and runs in the same closed loop as ``flexlink simulate``
(:func:`~flexlink_control.sim.simulate.run_closed_loop`) on the same plant; the fo_smc row is
exactly
``flexlink simulate``'s run.

**Fair tuning** (:func:`tune_baseline`): each baseline's free parameters minimise the same
objective — the largest time to stay within 1 mrad of the target on the regulation of the 5-mode
truth at nominal frequencies and at +-10 % (``J_TUNE_SCALES``), torque within u_max (the law
saturates), a failure to settle counting as the run's length plus the final error — by
Nelder-Mead (``scipy.optimize.minimize``) from a documented start, within the same wall-time
budget as ``flexlink tune`` (170 s). The result, the command, the seed and the cost are stored
in ``config/baselines.yaml`` (``scripts/tune_baselines.py``).
"""

from flexlink_control.core.assembly.registry import build_law
from flexlink_control.core.laws.baselines import DEFAULT_BASELINES, LAWS, TUNED_PARAMS
from flexlink_control.tools.compare.run import (
    compare,
    load_baselines,
    plan_of,
    plan_params,
    run_law,
    same_arm,
)
from flexlink_control.tools.compare.scenarios import DURATIONS, SCENARIOS
from flexlink_control.tools.compare.tuning import objective, tune_baseline

__all__ = [
    "SCENARIOS",
    "DEFAULT_BASELINES",
    "build_law",
    "run_law",
    "compare",
    "tune_baseline",
    "TUNED_PARAMS",
    "same_arm",
    "LAWS",
    "DURATIONS",
    "load_baselines",
    "plan_of",
    "plan_params",
    "objective",
]

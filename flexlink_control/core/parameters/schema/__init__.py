"""The parameter schemas of the nodes: the single source of truth for names, types, defaults,
units, allowed values and read-only flags.

``FO_SMC_PARAMS`` and ``PLANT_PARAMS`` describe the design and the plant (the offline tools read
them from the same YAML files as the nodes); ``FO_SMC_NODE_PARAMS`` and ``PLANT_NODE_PARAMS`` are
what only the nodes use (executor, safety, real time, statistics). The parameter tables of
docs/parameters.md are generated from these lists (scripts/param_docs.py).
"""

from flexlink_control.core.parameters.schema.baseline import BASELINE_PARAMS
from flexlink_control.core.parameters.schema.common import MODEL_PARAMS, RT_PARAMS, TIP_SIGNALS
from flexlink_control.core.parameters.schema.excite import EXCITE_PARAMS
from flexlink_control.core.parameters.schema.fo_smc import (
    DEFAULT_L,
    DEFAULT_N,
    FO_SMC_NODE_PARAMS,
    FO_SMC_PARAMS,
)
from flexlink_control.core.parameters.schema.plant import PLANT_NODE_PARAMS, PLANT_PARAMS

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
    "TIP_SIGNALS",
]

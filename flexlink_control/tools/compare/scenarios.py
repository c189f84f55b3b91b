"""The scenarios of ``flexlink compare``: the reference and the plant of each, the run lengths."""

from __future__ import annotations

import math
from typing import Callable

#: Run lengths [s] of the comparison (longer than ``flexlink simulate``'s defaults, so that a slow
#: law's settling time is measured; ``flexlink simulate --duration 8`` gives the fo_smc row).
DURATIONS = {"regulation": 8.0, "tracking": 10.0}

#: The scenarios of ``flexlink compare``: (reference mode, plant overrides as a function of the
#: flat plant and controller parameters).
SCENARIOS: dict[str, tuple[str, Callable[[dict, dict], dict]]] = {
    "regulation": ("regulation", lambda p, c: {}),
    "tracking": ("tracking", lambda p, c: {}),
    "omega_0.9": ("regulation", lambda p, c: _omega_scaled(p, 0.9)),
    "omega_1.1": ("regulation", lambda p, c: _omega_scaled(p, 1.1)),
    "zeta_0.02": ("regulation", lambda p, c: {"model.zeta": 0.02}),
    "payload": ("regulation", lambda p, c: _payload(p, 0.05)),
    "noise_1e-4": ("regulation", lambda p, c: {"noise_std": [1e-4, 1e-4]}),
    "noise_1e-3": ("regulation", lambda p, c: {"noise_std": [1e-3, 1e-3]}),
    "disturbance_0.01": ("regulation", lambda p, c: {"disturbance": 0.01}),
    "delay_1": ("regulation", lambda p, c: {"delay": 1.0}),
    "friction": (
        "regulation",
        lambda p, c: {"friction.coulomb": 0.02, "friction.viscous": 0.002},
    ),
    # from rest near the target, where a loop with the hub nearly braked hunts
    "friction_rest": (
        "regulation",
        lambda p, c: {
            "friction.coulomb": 0.02,
            "friction.stiction": 0.03,
            "initial_state": [c.get("reference.target", math.pi / 4) - FRICTION_REST_BELOW],
        },
    ),
}

#: The friction_rest scenario's start: at rest this far below the target [rad] (the planned move
#: and the regulation of the physical link hunted from there, docs/design.md).
FRICTION_REST_BELOW = 0.02

#: Frequency scales of the truth the tuning objective takes the worst of.
J_TUNE_SCALES = (0.9, 1.0, 1.1)


def _omega_scaled(p: dict, s: float) -> dict:
    if p["model.source"] == "physics":
        return {"model.EI": p["model.EI"] * s * s}  # omega ~ sqrt(EI)
    return {"model.omega": [w * s for w in p["model.omega"]]}


def _payload(p: dict, m: float) -> dict:
    """A tip mass the design does not know. Table 1 gives no mode shapes for another payload,
    so this plant is the paper's link from its physics with the payload (docs/comparison.md).
    """
    return {"model.source": "physics", "model.m_p": m}

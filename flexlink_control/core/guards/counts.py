"""The guards' limits and counts: :class:`SafetyConfig` (the ``safety.*`` parameters) and
:class:`Counters` (what :class:`~flexlink_control.core.guards.safety.SafeLoop` counted, for
/diagnostics).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

__all__ = ["Counters", "REJECT_REASONS", "SafetyConfig"]

REJECT_REASONS = (
    "non_finite",
    "missing_joint",
    "stamp_repeated",
    "stamp_out_of_order",
    "implausible_jump",
    "foreign_source",
)


@dataclass(frozen=True)
class SafetyConfig:
    """The guards' limits and timeouts (safety.* parameters)."""

    watchdog_timeout: float = 0.01  # s
    reinit_after: float = 0.1  # s: a longer gap restarts the observer from the rest state
    safe_torque: float = 0.0  # N m
    max_jump: float = 0.5  # rad per sample
    tip_limits: tuple[float, float] = (-math.pi, math.pi)
    hub_limits: tuple[float, float] = (-1000.0, 1000.0)  # as the schema: effectively none


@dataclass
class Counters:
    """What the guarded loop counted (/diagnostics: :meth:`items`)."""

    steps: int = 0
    rejected: dict = field(default_factory=lambda: {r: 0 for r in REJECT_REASONS})
    watchdog_trips: int = 0
    non_finite_torque: int = 0
    limit_stops: int = 0
    monitor_trips: int = 0
    faults: int = 0
    effort_mismatches: int = 0  # the reported torque differed from the command the law assumed
    max_effort_mismatch: float = 0.0  # N m
    reinitialisations: int = 0
    resumed_without_reinit: int = 0
    withheld: int = 0  # answers to measurements that waited in the queue, not sent (no burst)
    stalls: int = 0  # episodes of such waiting

    #: the /diagnostics key of a field whose name alone would not say what it counts
    KEYS = {"withheld": "withheld_stale_answers"}

    def items(self) -> list[tuple[str, str]]:
        """Every count as a (key, text) pair for /diagnostics, in field order; the rejections
        one per reason (``rejected_<reason>``), after the rest.
        """
        out, rejected = [], []
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, dict):
                rejected += [(f"{f.name}_{k}", str(n)) for k, n in v.items()]
            else:
                text = f"{v:.4g}" if isinstance(v, float) else str(v)
                out.append((self.KEYS.get(f.name, f.name), text))
        return out + rejected

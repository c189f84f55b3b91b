"""From a validated configuration to verified objects: the builder (``builder``: the design, the
FO-SMC law, the monitor, the reference), the registry of laws (``registry``: FO-SMC, the
baselines, the re-planned move by name) and the re-planned move (``adaptive``). The top of the
core: it may import every package below.

The builder's functions are importable from here as well (``from flexlink_control.core.assembly
import build_controller``).
"""

from flexlink_control.core.assembly.builder import (
    Design,
    build_controller,
    build_design,
    build_monitor,
    build_observer,
    build_reference,
    build_surface,
    design_problem,
    friction_compensation,
    measurement_offsets,
    reference_gains,
    reference_state_map,
)

__all__ = [
    "Design",
    "build_controller",
    "build_design",
    "build_monitor",
    "build_observer",
    "build_reference",
    "build_surface",
    "design_problem",
    "friction_compensation",
    "measurement_offsets",
    "reference_gains",
    "reference_state_map",
]

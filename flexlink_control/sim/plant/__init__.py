"""The simulated arm in parts: linear propagation, hub friction, command arrival, the sensor.

:class:`Plant` composes them (:mod:`.arm`); each part has its own period kernel, which the
object loop (``Plant.step``) and the fused loops of :mod:`flexlink_control.sim.simulate` share.
"""

from flexlink_control.sim.plant.arm import PAPER_X0, PERIOD_PATHS, GroundTruth, Plant
from flexlink_control.sim.plant.commands import CommandChannel, CommandQueue, whole_periods
from flexlink_control.sim.plant.friction import Friction, HubFriction
from flexlink_control.sim.plant.linear import LinearPropagation
from flexlink_control.sim.plant.sensor import Sensor

__all__ = [
    "Plant",
    "GroundTruth",
    "PAPER_X0",
    "PERIOD_PATHS",
    "CommandChannel",
    "CommandQueue",
    "whole_periods",
    "Friction",
    "HubFriction",
    "LinearPropagation",
    "Sensor",
]

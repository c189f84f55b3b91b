"""Command arrival: when a command starts to act on the plant.

:class:`CommandQueue` is the plant's own input delay (``delay`` samples, fractional allowed:
the command of sample k acts from ``t_k + delay h``, resolved to the sub-step).
:class:`CommandChannel` is the link from the controller to a driver at the sample level, with
late and lost commands (the timing faults a real-time loop meets).
"""

from __future__ import annotations

import math

import numpy as np

from flexlink_control.core.errors import ConfigError

__all__ = ["CommandQueue", "CommandChannel", "whole_periods"]


class CommandQueue:
    """The plant's input delay: commands wait ``delay`` samples before they act.

    Parameters
    ----------
    delay : float
        Samples from a command to its action (>= 0; a fraction is resolved to sub-steps).
    substeps : int
        Sub-steps per period.
    """

    def __init__(self, delay: float, substeps: int) -> None:
        if not (math.isfinite(delay) and delay >= 0.0):
            raise ConfigError(f"delay must be >= 0 samples; got {delay!r}")
        if isinstance(substeps, bool) or not isinstance(substeps, int) or substeps < 1:
            raise ConfigError(f"substeps must be an integer >= 1; got {substeps!r}")
        self.delay = float(delay)
        self.substeps = substeps
        #: whole periods of the delay, and the sub-step of the period a command arrives at
        self.whole = int(math.floor(self.delay))
        self.sub = int(round((self.delay - self.whole) * substeps))
        if self.sub == substeps:
            self.whole, self.sub = self.whole + 1, 0
        self.reset()

    @property
    def delayed(self) -> bool:
        """Whether a command acts later than the start of its own period."""
        return bool(self.whole or self.sub)

    def reset(self) -> None:
        """No command waiting; zero acting."""
        self._waiting: list[float] = [0.0] * self.whole
        #: the command acting at the start of the current period
        self.active = 0.0

    def push(self, u: float) -> list[tuple[int, float]]:
        """The period's commands for the new command ``u``: ``[(0, acting)]``, or with the
        command that arrives in the period, ``[(0, acting), (sub-step, arriving)]``.

        Parameters
        ----------
        u : float
            The command of this sample (saturated).
        """
        waiting = self._waiting
        waiting.append(u)
        u_new = waiting.pop(0)
        u_old = self.active
        self.active = u_new
        if u_new != u_old:
            return [(0, u_old), (self.sub, u_new)]
        return [(0, u_old)]

    def arrivals(self, changes: list[tuple[float, float]]) -> list[tuple[int, float]]:
        """The period's commands for commands that arrived at given fractions of the period
        (real-time plant_sim): ``[(0, acting), (sub-step, command), ...]``; the last one acts
        into the next period.

        Parameters
        ----------
        changes : list of (float, float)
            (fraction of the period, command) of each command that arrived in the period, in order.
        """
        steps = [(0, self.active)]
        S = self.substeps
        for frac, u in changes:
            steps.append((min(S, max(0, int(round(frac * S)))), u))
        self.active = steps[-1][1]
        return steps


def whole_periods(delay: float) -> int:
    """A plant's ``delay`` as the whole number of periods a :class:`CommandChannel` needs.

    Parameters
    ----------
    delay : float
        The plant's delay [samples].
    """
    if delay != int(delay):
        raise ConfigError(
            "faults.* need the plant's delay in whole periods (1 for a realtime plant_sim or a "
            f"ros2_control driver); got delay = {delay:g}"
        )
    return int(delay)


class CommandChannel:
    """The link from the controller to the driver, at the sample level.

    The command computed at tick k acts from tick ``k + delay`` (``delay`` whole periods: 1 is
    plant_sim's realtime ``command_timing: next_tick`` and a ros2_control driver's
    read/update/write), unless it is late (with ``late_probability``: 1..``late_periods``
    periods more; the ones after it queue behind it, an in-order channel) or lost
    (``lost_probability``: never). At every tick the driver applies the newest command that has
    arrived, else it holds the previous one.

    Parameters
    ----------
    delay : int
        Whole periods from computation to action of an on-time command.
    faults : TimingFaults
        Late and lost probabilities, and their seed.
    """

    def __init__(self, delay: int, faults) -> None:
        if isinstance(delay, bool) or not isinstance(delay, int) or delay < 0:
            raise ConfigError(f"a command channel's delay is whole periods >= 0; got {delay!r}")
        self.delay = delay
        self.faults = faults
        self.reset()

    def reset(self) -> None:
        """Nothing in flight, zero acting, the counts and the random draws from the start."""
        self._rng = np.random.default_rng(self.faults.seed)
        self._pending: list[tuple[int, float]] = []  # (arrival tick, command), in order
        self._last_arrival = -1
        self.acting = 0.0
        self.late = 0
        self.lost = 0

    def send(self, k: int, u: float) -> None:
        """The command computed at tick ``k``.

        Parameters
        ----------
        k : int
            The tick of the measurement the command answers.
        u : float
            The command.
        """
        f = self.faults
        r = self._rng.random()
        if r < f.lost_probability:
            self.lost += 1
            return
        arrival = k + self.delay
        if r < f.lost_probability + f.late_probability:
            self.late += 1
            arrival += int(self._rng.integers(1, f.late_periods + 1))
        arrival = max(arrival, self._last_arrival)  # in order: none overtakes a late one
        self._last_arrival = arrival
        self._pending.append((arrival, u))

    def at_tick(self, j: int) -> float:
        """The torque acting over period [j, j + 1): the newest command arrived by tick j.

        Parameters
        ----------
        j : int
            The tick.
        """
        pend = self._pending
        i = 0
        while i < len(pend) and pend[i][0] <= j:
            i += 1
        if i:
            self.acting = pend[i - 1][1]
            del pend[:i]
        return self.acting

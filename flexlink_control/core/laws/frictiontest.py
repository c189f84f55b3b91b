"""The friction experiment: the hub's breakaway and its torque at steady speeds.

The excitation's data cannot tell the hub's dry friction apart (a torque that changes all the
time, a hub that hardly ever sticks: the excitation's fit found the Coulomb level 62 % low on
one arm and 55 % high on another, and no stiction at all). This law runs the experiment made
for it, as a friction lab does (Quanser's SRV02 friction experiment: torque against a steady
speed):

1. ``hold``: the collocated PD holds the hub where it starts for ``friction_settle`` s;
2. ``breakaway``, ``friction_repeats`` times each way: the torque off until the hub's reading
   has not changed for ``breakaway_quiet`` s (a link still ringing after a slip pushes a hub
   that only just sticks: the link's root moment is of the order of mN m per 0.1 mrad of
   ringing), then the torque ramps from 0 at ``breakaway_rate`` N m/s until the hub has moved
   ``breakaway_motion`` rad the ramp's way (its first encoder step) or the torque reaches
   ``breakaway_max`` (no breakaway: recorded as such); then the torque is off for
   ``friction_settle`` s (friction stops the hub at once: a PD catching it would leave the
   link ringing);
3. ``cruise``: at each of ``friction_speeds`` the PD drives the hub along a ramp each way, at
   the speed for ``friction_cruise_time`` s (reached and left in ``friction_accel_time`` s with
   a raised-cosine profile, so that the link's modes are hardly excited; the travel is
   ``v (cruise_time + accel_time)``), and holds for ``friction_settle`` s after each; the PD
   (``friction_kp``, ``friction_kd``, its rate filtered at ``friction_cutoff_hz``: an encoder's
   steps make the rate noisy) with the ramp's rate as its rate reference,
   ``u = kp (theta_r - theta_c) + kd (w_r - w_c)``: at a steady speed the torque is the
   friction's;
4. ``hold`` for ``hold_after`` s, then ``finished``.

The torque and the angles are recorded as for the excitation (``flexlink record``); the fit
(:func:`flexlink_control.tools.identify.friction.fit_friction`, ``flexlink identify
--friction``) finds the cruises and the breakaways in the recording itself. Same control-law
interface as :class:`~flexlink_control.core.laws.excitation.Excitation`; nothing here imports
ROS.
"""

from __future__ import annotations

import math

from flexlink_control.core.laws.controller import StepResult

__all__ = ["FrictionTest"]


class FrictionTest:
    """The friction experiment, one step per sample (see the module docstring).

    Parameters
    ----------
    cfg : ExcitationConfig
        ``excite.*`` with ``waveform: friction`` (``friction_*``, ``breakaway_*``,
        ``hold_after``).
    dt : float
        The period [s].
    """

    def __init__(self, cfg, dt: float) -> None:
        self.cfg = cfg
        self.dt = float(dt)
        self.u_max = float(cfg.u_max)
        self._a = math.exp(-2.0 * math.pi * cfg.friction_cutoff_hz * dt)
        self._prev = 0.0
        self.k = 0
        self.set_angle: float | None = None
        self._w = 0.0
        self.initialised = False
        # the plan: (phase, direction, speed) per step, the cruises' references made on the go
        self._plan = [("hold", 0, 0.0)]
        for _ in range(cfg.friction_repeats):
            self._plan += [("breakaway", +1, 0.0), ("breakaway", -1, 0.0)]
        for v in cfg.friction_speeds:
            self._plan += [("cruise", +1, v), ("cruise", -1, v)]
        self._plan.append(("end", 0, 0.0))
        self._i = 0
        self._t = 0.0  # s into the current step
        self._from = 0.0  # the hub angle the step started at
        self._settling = False
        self._ramp0: float | None = None  # when the current breakaway ramp began [s]
        self._still_since = 0.0  # the hub reading unchanged since [s into the step]
        self._last_reading: float | None = None
        #: the breakaway torques seen, (direction, torque [N m]); None: none within breakaway_max
        self.breakaways: list[tuple[int, float | None]] = []

    @property
    def finished(self) -> bool:
        """Whether the experiment has ended."""
        return self._i >= len(self._plan)

    @property
    def phase(self) -> str:
        """The part of the experiment now: hold, breakaway, cruise, settle or finished."""
        if self.finished:
            return "finished"
        if self._settling:
            return "settle"
        return self._plan[self._i][0]

    @property
    def nominal_duration(self) -> float:
        """The experiment's length with every breakaway at ``breakaway_max`` [s] (at most)."""
        c = self.cfg
        t = c.friction_settle * (1 + 2 * c.friction_repeats + 2 * len(c.friction_speeds))
        t += 2 * c.friction_repeats * (c.breakaway_max / c.breakaway_rate + 10 * c.breakaway_quiet)
        t += len(c.friction_speeds) * 2 * (c.friction_cruise_time + 2 * c.friction_accel_time)
        return t + c.hold_after

    def reset(self, y=None) -> None:
        """Restart the rate filter from measurement y; the experiment continues.

        Parameters
        ----------
        y : (float, float), optional
            The measurement (None: not initialised).
        """
        self._w = 0.0
        if y is None:
            self.initialised = False
            return
        yc = float(y[0])
        if self.set_angle is None:
            self.set_angle = self._from = yc
        self._prev = yc
        self.initialised = True

    def _cruise_ref(self, t: float, v: float, s: int) -> tuple[float, float, float]:
        """The ramp's (angle offset, rate) at t s into a cruise, and its length [s]."""
        c = self.cfg
        ta = c.friction_accel_time
        tc = c.friction_cruise_time  # at full speed (the two half-accelerations add v ta)
        total = tc + 2.0 * ta
        if t < ta:  # raised-cosine speed: 0 to v
            w = 0.5 * v * (1.0 - math.cos(math.pi * t / ta))
            x = 0.5 * v * (t - ta / math.pi * math.sin(math.pi * t / ta))
        elif t < ta + tc:
            w = v
            x = 0.5 * v * ta + v * (t - ta)
        elif t < total:
            r = t - ta - tc
            w = 0.5 * v * (1.0 + math.cos(math.pi * r / ta))
            x = 0.5 * v * ta + v * tc + 0.5 * v * (r + ta / math.pi * math.sin(math.pi * r / ta))
        else:
            w, x = 0.0, v * (ta + tc)
        return s * x, s * w, total

    def _quiet(self, theta_c: float) -> bool:
        """Before a breakaway ramp: whether the hub's reading has not changed for
        ``breakaway_quiet`` s (or ten times that has passed). A link still ringing after the
        last slip pushes a hub that sticks only just (its root moment: mN m per 0.1 mrad of
        ringing), and the ramp would find that, not the breakaway.
        """
        if self._ramp0 is not None:
            return True
        c, t = self.cfg, self._t
        if theta_c != self._last_reading:
            self._last_reading, self._still_since = theta_c, t
        return t - self._still_since >= c.breakaway_quiet or t >= 10.0 * c.breakaway_quiet

    def _next(self, theta_c: float, settle: bool) -> None:
        """End the current step: settle first (the PD holding; after a breakaway the torque
        off, so that friction stops the hub within a fraction of a milliradian instead of the
        PD catching it, which leaves the link ringing), then the plan's next.
        """
        if settle and not self._settling:
            self._settling, self._t = True, 0.0
            self.set_angle = theta_c if self._plan[self._i][0] == "breakaway" else self.set_angle
            return
        self._settling = False
        self._i += 1
        self._t = 0.0
        self._ramp0 = self._last_reading = None
        self._from = self.set_angle

    def step(
        self,
        theta_c: float,
        theta_t: float,
        theta_d: float = 0.0,
        dtheta_d: float = 0.0,
        ddtheta_d: float = 0.0,
        *higher: float,
    ) -> StepResult:
        """One sample; the reference arguments are ignored.

        Parameters
        ----------
        theta_c, theta_t : float
            The measured hub and tip angles [rad].
        theta_d, dtheta_d, ddtheta_d : float
            The reference and its first two derivatives (not used).
        higher : float
            Further derivatives of the reference (not used).
        """
        if not self.initialised:
            self.reset((theta_c, theta_t))
        a = self._a
        self._w = a * self._w + (1.0 - a) * (theta_c - self._prev) / self.dt
        self._prev = theta_c
        u = ramp = 0.0
        if not self.finished:
            u, ramp = self._torque(theta_c)
            self._t += self.dt
        um = self.u_max
        ua = um if u > um else (-um if u < -um else u)
        self.k += 1
        return StepResult(u=u, u_applied=ua, sigma=ramp, g0=u - ramp, g1=self.set_angle)

    def _torque(self, theta_c: float) -> tuple[float, float]:
        """(torque, its breakaway ramp) for this sample of the current step."""
        c = self.cfg
        kind, s, v = self._plan[self._i]
        t = self._t
        w_ref = 0.0
        if self._settling:  # after a breakaway the torque off (a PD would leave the link ringing)
            if t >= c.friction_settle:
                self._next(theta_c, settle=False)
            if kind == "breakaway":
                return 0.0, 0.0
        elif kind in ("hold", "end"):
            if t >= (c.friction_settle if kind == "hold" else c.hold_after):
                self._next(theta_c, settle=False)
        elif kind == "breakaway":
            return self._breakaway(theta_c, s)
        else:  # cruise
            x, w_ref, total = self._cruise_ref(t, v, s)
            self.set_angle = self._from + x
            if t >= total:
                self._next(theta_c, settle=True)
        e = self.set_angle - theta_c
        return c.friction_kp * e + c.friction_kd * (w_ref - self._w), 0.0

    def _breakaway(self, theta_c: float, s: int) -> tuple[float, float]:
        """A breakaway search's sample: the torque off until the hub is quiet, then the ramp
        until the hub moved the ramp's way (or the ramp reached ``breakaway_max``).
        """
        c, t = self.cfg, self._t
        if not self._quiet(theta_c):
            return 0.0, 0.0
        if self._ramp0 is None:  # the ramp from where the hub is now
            self._ramp0 = t
            self._from = self.set_angle = theta_c
        ramp = s * c.breakaway_rate * (t - self._ramp0)
        if s * (theta_c - self._from) >= c.breakaway_motion:  # (the ramp's way)
            self.breakaways.append((s, abs(ramp)))
        elif abs(ramp) >= c.breakaway_max:
            self.breakaways.append((s, None))
        else:
            return ramp, ramp
        self._next(theta_c, settle=True)
        return 0.0, 0.0

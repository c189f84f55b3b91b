"""FO-SMC for a planned move on an arm that is not the design model's: the plan's torques open
loop for its first samples, the arm fitted to them (a frequency scale, the modes' damping, a tip
mass: :func:`~flexlink_control.core.assembly.armfit.replan`), the rest of the move planned for
that arm from the moment it is switched in, and FO-SMC of the design for that arm tracking it.

The fit takes a few tenths of a second, which a 1 kHz loop cannot spend in one period. So it is a
job (``submit``: offline it runs in the loop's thread, in fo_smc in the planner process) started
when the identification window ends, and the remainder is planned from the state predicted for
the switch, ``handover`` seconds later: until then the plan as made goes on, open loop, and the
fitted law is stepped through the samples it has not seen, a few a period. A job not done at the
switch is waited for (``wait``: offline, lockstep) or dropped: the plan as made goes on, tracked
by FO-SMC of the design as given, which has been stepped through every sample from the first
(no catch-up, no kick).
"""

from __future__ import annotations

import math
import time

import numpy as np

from flexlink_control.core.assembly.armfit import (
    OBSERVER_EXPONENTS,
    Replanned,
    _with_payload,
    planned_law,
    replan,
    scaled_config,
)
from flexlink_control.core.assembly.builder import build_controller, build_design
from flexlink_control.core.assembly.fitguards import Guards, PendingGuards, fitted_guards
from flexlink_control.core.errors import ConfigError
from flexlink_control.core.laws.controller import StepResult
from flexlink_control.core.model.statespace import state_space
from flexlink_control.core.parameters.config import ControllerConfig
from flexlink_control.core.planning.adaptive import COARSE_SCALES
from flexlink_control.core.planning.plan import Plan
from flexlink_control.core.planning.reference import PlannedReference

__all__ = ["AdaptiveMove", "MoveView", "OBSERVER_EXPONENTS", "build_law", "scaled_config"]

#: The samples the fitted law is stepped through per period while it catches up (its cost: this
#: many FO-SMC steps, a few microseconds each).
CATCH_UP = 8

_OPEN, _FITTED, _OWN = "open loop", "fitted", "as planned"

#: The slots of the switch after the handover's: every 0.1 s, ten in all (a late fit's open loop
#: goes on at most 0.9 s longer; with five, 13 of 15 moves went on as planned on a slow machine).
SLOT_PERIOD, SLOTS = 0.1, 10

#: Offline and in lockstep (``wait``), the loop waits for the fit this long at most per sample of
#: the handover [s]: a lockstep plant waits for each answer, and re-sends its measurement after
#: 0.5 s without one (an answer to the re-sent one would then be taken for the next sample's).
WAIT_SLICE = 0.05

#: The arm of the rehearsal fit (:meth:`AdaptiveMove.rehearsal`): frequencies x 1.05 and a 0.03 kg
#: tip mass (a fit of an arm off the model searches its design and its remainder as a move needs).
REHEARSAL_SCALE, REHEARSAL_MASS = 1.05, 0.03


class AdaptiveMove:
    """A planned move re-planned for the arm it meets (module docstring).

    Steps as :class:`~flexlink_control.core.laws.controller.FOSMC` does (``reset``, ``step``); the
    reference handed to :meth:`step` is not used: the law runs its plan from its first step, at
    the sample index :attr:`reference` was last asked for (a node's time base) or, offline, one
    per step.

    Parameters
    ----------
    cfg : ControllerConfig
        The controller config of the design model (its surface and observer gains are used for
        the fitted arm too).
    plan : Plan
        The move, made for the design model's arm (``flexlink plan``).
    identify : float
        Seconds of the plan run open loop before the fit (0 < identify).
    handover : float
        Seconds from the fit's start to the switch (>= 0): the job's time budget.
    grid : sequence of float
        The frequency scales compared
        (:data:`~flexlink_control.core.planning.adaptive.COARSE_SCALES`).
    design : Design, optional
        The verified design of ``cfg`` (built when None).
    """

    accepts_effort = True

    def __init__(
        self,
        cfg: ControllerConfig,
        plan: Plan,
        *,
        identify: float = 0.2,
        handover: float = 0.0,
        grid=COARSE_SCALES,
        design=None,
    ) -> None:
        n = int(round(identify / plan.dt))
        if not n > 0:
            raise ConfigError(f"the identification must last a period or more; got {identify!r} s")
        if not (math.isfinite(handover) and handover >= 0.0):
            raise ConfigError(f"the handover must be a time >= 0; got {handover!r} s")
        if abs(plan.dt - cfg.dt) > 1e-12:
            raise ConfigError(f"the plan is at {1 / plan.dt:g} Hz, the law at {cfg.rate_hz:g} Hz")
        self.cfg, self.plan, self.n_identify, self.grid = cfg, plan, n, tuple(grid)
        self.n_switch = n + int(round(handover / plan.dt))
        #: the samples the rest may be switched in at: the handover's, then every
        #: :data:`SLOT_PERIOD` for :data:`SLOTS` in all (on the wall clock the job takes the first
        #: it can make; offline and in lockstep the first, waited for)
        step = max(int(round(SLOT_PERIOD / plan.dt)), 1)
        self.slots = tuple(self.n_switch + i * step for i in range(SLOTS))
        self.dt = plan.dt
        self.u_max = cfg.control.u_max
        #: the design as given (its law tracks the plan as made when the fit is not switched in)
        self.own_design = own = design if design is not None else build_design(cfg)
        self._own = planned_law(cfg, own, max(cfg.control.delay_periods, 0))
        self._own_ref = PlannedReference(plan, own)
        self.delay_periods = self._own.delay_periods
        #: ``submit(fn, *args, **kwargs) -> Future`` runs the fit elsewhere (a process pool's);
        #: None: in the loop's thread, at once
        self.submit = None
        #: at the switch, wait for a fit not done (offline, lockstep); False: the plan goes on
        self.wait = True
        #: the loop's guards, made again by the fit for the arm it finds (:meth:`guard_with`)
        self.guards: Guards | None = None
        self.reference = MoveView(self)
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self, y=None) -> None:
        """Forget the move: its next step is its first (index 0); ``y`` after a step (a node's
        restart from a measurement, its time base kept): the law under way starts again from
        ``y``, and a fit not yet switched in is dropped (its samples have a gap).

        Parameters
        ----------
        y : (float, float), optional
            The measurement to start from.
        """
        if y is not None and self.initialised:
            law = self._own if self._phase != _FITTED else self._law
            law.reset(y)
            self._gp = None  # (the guards' samples have a gap)
            if self._phase == _OPEN:
                self._to_own("the measurements stopped during the identification")
            return
        self._k = 0
        self._index = None
        self._yc: list[float] = []
        self._yt: list[float] = []
        self._u: list[float] = []
        self._last = 0.0
        self._reported = False
        self._phase = _OPEN
        self._job = None
        self._pending: Replanned | None = None
        self._law = self._ref = None
        self._own.reset()
        self._news: str | None = None
        self._gp: PendingGuards | None = None  # the guards for the arm fitted, then handed out
        self._guards_out = None
        #: what the fit found (None before it): the arm, the law and the remainder
        self.result: Replanned | None = None
        #: why the move went on as planned, or None
        self.fallback: str | None = None
        #: the sample the remainder took over at (None: not switched)
        self.switched_at: int | None = None
        #: the sample the fit's result reached the loop at (None: not yet)
        self.arrived_at: int | None = None
        #: the sample the guards for the arm fitted were handed to the loop at (None: not)
        self.guards_at: int | None = None

    @property
    def initialised(self) -> bool:
        """Whether the move has started (its first step taken)."""
        return bool(self._yc) or self._phase != _OPEN

    def set_delay_periods(self, d: int) -> None:
        """The driver's timing contract for the laws (:meth:`FOSMC.set_delay_periods
        <flexlink_control.core.laws.controller.FOSMC.set_delay_periods>`).

        Parameters
        ----------
        d : int
            Periods from a command's computation to its action.
        """
        self._own.set_delay_periods(d)
        self.delay_periods = self._own.delay_periods

    def retract(self, acted: float) -> None:
        """The last command was not sent; ``acted`` acts instead (the law under way corrects its
        observer; open loop, the next step's record takes it).

        Parameters
        ----------
        acted : float
            The torque that acts instead [N m].
        """
        self._last = float(acted)
        if self._phase == _FITTED:
            self._law.retract(acted)
        elif self._phase == _OWN:
            self._own.retract(acted)

    def guard_with(self, monitor, safe_torque: float) -> None:
        """The loop's consistency monitor and its brake's safe torque: made again for the arm
        fitted (:mod:`~flexlink_control.core.assembly.fitguards`), then :meth:`take_guards`.

        Parameters
        ----------
        monitor : ConsistencyMonitor
            The loop's monitor (its settings and its filter's tuning are kept).
        safe_torque : float
            The controlled stop's last torque [N m].
        """
        self.guards = Guards(monitor.config, monitor.q, float(safe_torque))

    def take_guards(self):
        """Once, at or after the switch: (monitor, brake) on the fitted arm's model, fed every
        sample so far; else None.
        """
        g, self._guards_out = self._guards_out, None
        return g

    # ------------------------------------------------------------------ what it found
    def __getattr__(self, name):
        """The fit's findings (scale, arm, payload, zeta, fit_costs, estimate, design, branch,
        observer_exponent, warning) as attributes of the law; None before the fit.
        """
        if name in _FOUND:
            r = self.__dict__.get("result")
            return None if r is None else getattr(r, name)
        raise AttributeError(name)

    def take_news(self) -> str | None:
        """Once, the words of the switch (the arm fitted, or why the plan goes on), else None."""
        n, self._news = self._news, None
        return n

    @property
    def phase(self) -> str:
        """'open loop' (the plan's torques, the fit under way), 'fitted' or 'as planned'."""
        return self._phase

    # ------------------------------------------------------------------ the loop
    def step(
        self, theta_c: float, theta_t: float, *ref, effort: float | None = None
    ) -> StepResult:
        """One step: the plan's torque until the switch, then the fitted arm's law (or the
        design's on the plan as made).

        Parameters
        ----------
        theta_c, theta_t : float
            The measured hub and tip angles [rad].
        *ref
            The caller's reference (not used).
        effort : float, optional
            The torque that acted over the period that ended at this measurement (default: the
            last one this law gave).
        """
        k = self._k if self._index is None else self._index
        self._index = None
        acted = self._last if effort is None else float(effort)
        self._reported = self._reported or effort is not None
        if self._phase == _OPEN:
            r = self._open_step(k, float(theta_c), float(theta_t), acted)
        elif self._phase == _FITTED:
            r = self._law.step(
                theta_c, theta_t, *self._ref.full(k * self.dt), effort=acted if k else None
            )
        else:
            r = self._own.step(
                theta_c, theta_t, *self._own_ref.full(k * self.dt), effort=acted if k else None
            )
            if self._job is not None and self._job.done():  # a fit that came late: its time
                self._late_fit(k)
        if self._gp is not None:
            self._guards_step(k, float(theta_c), float(theta_t), acted)
        self._k = k + 1
        self._last = r.u_applied
        return r

    def _open_step(self, k: int, yc: float, yt: float, acted: float) -> StepResult:
        """A step of the move's first part: the samples recorded, the design's own law stepped
        beside (its command not sent), the fit started, caught up, switched in.
        """
        if k != len(self._yc):  # a gap, or a start off the plan's: the samples do not fit
            r = self._own.step(yc, yt, *self._own_ref.full(k * self.dt), effort=acted)
            self._to_own(f"sample {k} came where {len(self._yc)} was due")
            return r
        if k:
            self._u.append(acted)
        self._yc.append(yc)
        self._yt.append(yt)
        r = self._own.step(yc, yt, *self._own_ref.full(k * self.dt), effort=acted if k else None)
        if k == 0 and self.n_identify >= self.plan.u.size:
            self._to_own(
                f"the move ({self.plan.horizon:g} s) is not longer than the identification "
                f"({self.n_identify * self.dt:g} s): tracked as planned"
            )
            return r
        if k == self.n_identify:
            self._start_fit()
        self._poll(k)
        if self._phase != _OPEN:
            return r
        p = self._pending
        if p is not None and k == p.switch_at:
            if p.keep:  # the plan as made, its law from the slot its prediction had
                self._to_own(p.fallback, guards=True)
                return r
            self._catch_up(k, k - p.next_sample)
            return self._switch_in(k, yc, yt, acted)
        if p is None and k >= self.slots[-1]:
            self._to_own(
                f"the fit was not done by its last slot ({k * self.dt:.3f} s into the move)"
            )
            return r
        if p is not None and not p.keep:
            self._catch_up(k + 1, CATCH_UP)
        # (a switch after the plan's end: the arm left to itself until then, its state predicted)
        u = self.plan.u[k] if k < self.plan.u.size else 0.0
        u = min(max(float(u), -self.u_max), self.u_max)
        return StepResult(u=u, u_applied=u, sigma=0.0, g0=0.0, g1=0.0)

    def _poll(self, k: int) -> None:
        """A fit under way: done, or waited for a slice (offline, lockstep), or at the switch."""
        if self._pending is not None or self._job is None:
            return
        if self.wait and k < self.n_switch:  # a slice a sample (a lockstep plant re-sends a
            _wait(self._job, WAIT_SLICE)  # measurement after 0.5 s without an answer)
        if self._job.done() or (k == self.n_switch and self.wait):  # (waited for)
            self._arrived(_outcome(self._job), k)

    def _job_kw(self, reported: bool, live: bool = False) -> dict:
        """The job's keywords; ``live``: on the wall clock (it picks the first slot it makes)."""
        return {
            "reported": reported,
            "slots": self.slots if live else self.slots[:1],
            "started": time.monotonic() if live else None,
            "delay_periods": self.delay_periods,
            "grid": self.grid,
        }

    def rehearsal(self):
        """(function, args, kwargs) of a fit on the plan's first part as an arm off the model
        would answer it (frequencies x :data:`REHEARSAL_SCALE`, :data:`REHEARSAL_MASS` at the
        tip of a physical link): the job's time on this machine, its imports paid and its caches
        filled, before a move needs it.
        """
        n, plan = self.n_identify, self.plan
        arm = scaled_config(self.cfg, REHEARSAL_SCALE)
        if self.cfg.model.source == "physics":
            arm = _with_payload(arm, REHEARSAL_MASS)
        ss = state_space(arm.model.modal(plan.modes))
        Ad, Bd = ss.discretize(self.dt)
        x = np.zeros(Ad.shape[0])
        x[0] = plan.start
        y = np.empty((n + 1, 2))
        for k in range(n + 1):
            y[k] = ss.C @ x
            if k < n:
                x = Ad @ x + Bd[:, 0] * plan.u[k]
        args = (self.cfg, plan, y[:, 0], y[:, 1], plan.u[:n])
        return replan, args, self._job_kw(True)

    def _start_fit(self) -> None:
        args = (self.cfg, self.plan, list(self._yc), list(self._yt), list(self._u))
        kw = self._job_kw(self._reported, live=self.submit is not None and not self.wait)
        if self.submit is None:
            self._arrived(replan(*args, **kw), self.n_identify)
        else:
            self._job = self.submit(replan, *args, **kw)

    def _arrived(self, res: Replanned, k: int) -> None:
        """The fit's result at sample ``k``, in the loop: kept until its switch, or the plan as
        made from now (a fallback, or a slot already gone).
        """
        self.result, self._job, self.arrived_at = res, None, k
        if res.fallback is not None and not (res.keep and res.switch_at >= k):
            self._to_own(res.fallback)
        elif res.switch_at < k:
            self._to_own(
                f"the fit came {(k - res.switch_at) * self.dt:.3f} s after the slot it chose "
                f"({res.switch_at * self.dt:.3f} s into the move; fitted in {res.seconds:.2f} s)"
            )
        else:
            self._pending = res
            self._start_guards(res)

    def _catch_up(self, upto: int, most: int) -> None:
        """The fitted law stepped through at most ``most`` samples before ``upto`` (and never
        through the switch's own).
        """
        p = self._pending
        end = min(upto, p.switch_at, p.next_sample + max(most, 0))
        law, ref, dt, u = p.law, p.reference, self.dt, self._u
        for j in range(p.next_sample, end):
            law.step(self._yc[j], self._yt[j], *ref.full(j * dt), effort=u[j - 1] if j else None)
        p.next_sample = max(p.next_sample, end)

    def _switch_in(self, k: int, yc: float, yt: float, acted: float) -> StepResult:
        p = self._pending
        self._law, self._ref, self._phase, self.switched_at = p.law, p.reference, _FITTED, k
        self._pending = None
        e = p.estimate
        late = f"the torques acting {e.delay} periods late, " if e.delay else ""
        self._news = (
            f"re-planned move: {p.arm} (scale +- {e.scale_std:.2g}, tip mass +- "
            f"{e.mass_std:.2g} kg, damping +- {e.zeta_std:.2g}; {late}fit residual "
            f"{e.cost:.3g} rad^2, fitted in "
            f"{p.seconds:.2f} s, in the loop at {self.arrived_at * self.dt:.3f} s); its rest "
            f"switched in at {k * self.dt:.3f} s, the move "
            f"{p.branch.horizon:.3f} s (as made {self.plan.horizon:.3f} s)"
            + (f"; {p.warning}" if p.warning else "")
        )
        return self._law.step(yc, yt, *self._ref.full(k * self.dt), effort=acted if k else None)

    def _late_fit(self, k: int) -> None:
        """A fit dropped at the handover is done: how long it took, said once."""
        job, self._job = self._job, None
        res = _outcome(job)
        if self.result is not None or res.fallback is not None:
            return
        self.result = res
        self._news = (
            f"re-planned move: the fit dropped at its last slot was done {k * self.dt:.3f} s "
            f"into the move ({res.seconds:.2f} s in the fit; the slots end "
            f"{(self.slots[-1] - self.n_identify) * self.dt:.2f} s after the identification: "
            "raise reference.replan_handover)"
        )

    def _to_own(self, why: str, guards: bool = False) -> None:
        """The plan as made goes on, tracked by the design's own law (stepped all along);
        ``guards``: kept for the arm fitted, their guards too.
        """
        self._phase, self._pending, self.fallback = _OWN, None, why
        self._news = f"re-planned move: the plan as made goes on: {why}"
        if not guards:
            self._gp = None

    # ------------------------------------------------------------------ the guards
    def _start_guards(self, res: Replanned) -> None:
        """The job of the guards for the arm fitted (inline when there is no ``submit``)."""
        if self.guards is None or res.arm_config is None:
            return
        n = self.n_identify
        args = (res.arm_config, self.guards, self._yc[: n + 1], self._yt[: n + 1], self._u[:n])
        args += (self._reported, self.delay_periods)
        go = self.submit
        self._gp = PendingGuards(
            fitted_guards(*args) if go is None else go(fitted_guards, *args), n
        )

    def _guards_step(self, k: int, yc: float, yt: float, acted: float) -> None:
        """The guards for the arm fitted caught up (:data:`CATCH_UP` samples a period), handed
        out once up to this sample and switched in (or kept); the samples recorded until then.
        """
        if len(self._yc) == k:  # (the open loop's steps record their samples themselves)
            self._u.append(acted)
            self._yc.append(yc)
            self._yt.append(yt)
        elif len(self._yc) != k + 1:  # a gap: the samples do not fit
            self._gp = None
            return
        try:
            up = self._gp.advance(self._yc, self._yt, self._u, CATCH_UP)
        except Exception as exc:  # noqa: BLE001 - the design model's guards go on, said
            self._gp = None
            self._say(f"the guards for the arm fitted failed: {type(exc).__name__}: {exc}")
            return
        if up and self._phase != _OPEN:
            g, self._gp = self._gp, None
            self._guards_out, self.guards_at = (g.monitor, g.brake), k
            self._say(
                "re-planned move: the consistency monitor and the brake judge on the arm fitted "
                f"from {k * self.dt:.3f} s into the move"
            )

    def _say(self, words: str) -> None:
        """News for the log, after any not yet taken."""
        self._news = words if self._news is None else f"{self._news}; {words}"


def _wait(job, seconds: float) -> None:
    """Wait at most ``seconds`` for ``job`` (a Future) to be done."""
    import concurrent.futures

    try:
        concurrent.futures.wait([job], timeout=seconds)
    except TypeError:  # not a concurrent.futures.Future: its done() is what the loop asks
        pass


def _outcome(job) -> Replanned:
    """A fit's result (waited for), or the plan as made with why the fit failed."""
    try:
        return job.result()
    except Exception as exc:  # noqa: BLE001 - a failed fit: the plan as made goes on, said
        return Replanned(f"the fit failed: {type(exc).__name__}: {exc}")


def build_law(design, cfg: ControllerConfig):
    """The law ``cfg`` asks for: the re-planned move of ``reference.plan_file`` with
    ``reference.replan`` (and mode planned), else FO-SMC of ``design``.

    Parameters
    ----------
    design : Design
        The verified design of ``cfg``.
    cfg : ControllerConfig
        The controller config.
    """
    r = cfg.reference
    if r.mode == "planned" and r.replan:
        from flexlink_control.core.planning import load_plan

        if not r.plan_file:
            raise ConfigError(
                "reference.replan re-plans the move of reference.plan_file; goals on ~/goal are "
                "planned as made"
            )
        return AdaptiveMove(
            cfg,
            load_plan(r.plan_file),
            identify=r.replan_identify,
            handover=r.replan_handover,
            design=design,
        )
    return build_controller(design, cfg)


_FOUND = frozenset(
    (
        "scale",
        "arm",
        "payload",
        "zeta",
        "fit_costs",
        "estimate",
        "design",
        "branch",
        "observer_exponent",
        "warning",
    )
)


class MoveView:
    """The reference of an :class:`AdaptiveMove` for a node (the
    :class:`~flexlink_control.core.laws.protocols.ReferenceSignal` of the move under way): the
    plan as made until the switch, then the remainder; :meth:`full` also tells the move the
    sample index of the time asked (the node's time base).

    Parameters
    ----------
    move : AdaptiveMove
        The move.
    """

    mode = "planned"

    def __init__(self, move: AdaptiveMove) -> None:
        self._m = move

    def _current(self):
        m = self._m
        return m._ref if m._phase == _FITTED else m._own_ref

    @property
    def target(self) -> float:
        """The move's target [rad]."""
        return self._m.plan.target

    def full(self, t: float) -> tuple[float, float, float, float, float]:
        """The law's reference tuple at t (and the move's next step is at its index).

        Parameters
        ----------
        t : float
            Time from the move's start [s].
        """
        k = int(round(t / self._m.dt))
        self._m._index = k if k > 0 else 0
        return self._current().full(t)

    def __call__(self, t: float) -> tuple[float, float, float]:
        """The planned tip angle and rate at t."""
        return self._current()(t)

    def envelope(self) -> tuple[float, float, float]:
        """The plan as made's (the monitor's limits)."""
        return self._m._own_ref.envelope()

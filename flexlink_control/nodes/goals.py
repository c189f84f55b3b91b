"""Goals of fo_smc's planned moves: each planned in a separate process, started in order.

A goal on ``~/goal`` is planned (the minimum-time move of :func:`~flexlink_control.core.planning.
plan_for`) from where the goal before it ends, in one spawned process at normal priority and
niced (it never competes with the loop, and it has no copy of the ROS context). A plan is started
on the node's :class:`~flexlink_control.core.planning.MoveSequence` when it is ready and the move
before it has ended; a plan that failed drops its goal, said.
"""

from __future__ import annotations

import collections
import math
import time

from flexlink_control.nodes.common import why_failed

__all__ = ["GoalPlanner"]


class GoalPlanner:
    """The goals waiting for their plans or for the move before them (the node's loop thread
    asks :meth:`start_ready` at every measurement while any wait).

    Parameters
    ----------
    log : logger
        The node's logger.
    """

    def __init__(self, log) -> None:
        self._log = log
        self._pool = None
        self._ready: collections.deque = collections.deque()  # (start, goal, t_asked, future)
        self._plan_from: float | None = None

    def start_process(self) -> None:
        """The planner process, started at once (its imports, scipy's HiGHS, take a second);
        start it before the node's real-time setup so that it does not inherit SCHED_FIFO.
        """
        if self._pool is None:
            import multiprocessing
            import os
            from concurrent.futures import ProcessPoolExecutor

            self._pool = ProcessPoolExecutor(
                max_workers=1,
                mp_context=multiprocessing.get_context("spawn"),
                initializer=_planner_init,
            )
            # one BLAS thread in the planner: its products are small, and a second thread
            # fighting the loop's processes for a core made a fit 1.5x slower (0.7 -> 0.48 s)
            saved = {k: os.environ.get(k) for k in _ONE_THREAD}
            os.environ.update(_ONE_THREAD)
            try:
                self._pool.submit(math.sqrt, 1.0)  # start it now (spawned in this call)
            finally:
                for k, v in saved.items():
                    if v is None:
                        os.environ.pop(k, None)
                    else:
                        os.environ[k] = v

    @property
    def waiting(self) -> bool:
        """Whether a goal waits for its plan or its turn."""
        return bool(self._ready)

    def submit(self, arm, here: float, goal: float) -> float:
        """Plan the move to ``goal`` from where the last goal ends (``here`` when none waits);
        returns the start it is planned from.

        Parameters
        ----------
        arm : ControllerConfig
            The design's configuration (its truth modes and limits are planned for).
        here : float
            The target the arm holds now [rad].
        goal : float
            The goal [rad].
        """
        self.start_process()
        start = here if self._plan_from is None else self._plan_from
        fut = self._pool.submit(_plan, arm, start, goal)
        self._plan_from = goal
        self._ready.append((start, goal, time.monotonic(), fut))
        return start

    def start_ready(self, seq, t: float) -> bool:
        """Start on ``seq`` each plan that is ready once the move before it has ended at ``t``
        [s]; returns whether one started.

        Parameters
        ----------
        seq : MoveSequence
            The node's moves.
        t : float
            The loop's time on the sequence's base [s].
        """
        started = False
        while self._ready and self._ready[0][3].done() and t >= seq.end_time - 1e-9:
            start, g, asked, fut = self._ready.popleft()
            try:
                plan = fut.result()
                seq.add(t, plan)
            except Exception as exc:  # noqa: BLE001 - a failed plan: the goal is dropped
                self._log.error(f"goal {g:.6g} rad dropped: {exc}")
                self._plan_from = None if not self._ready else self._plan_from
                continue
            started = True
            self._log.info(
                f"move {start:.6g} -> {g:.6g} rad started at t = {t:.3f} s: "
                f"{plan.horizon:.3f} s (planned in {time.monotonic() - asked:.2f} s)"
            )
        return started

    def attach(self, law, sim_time: bool):
        """A re-planned move's fits run in the planner process (``law.submit``), waited for at
        the switch only in lockstep (``law.wait``: the plant waits for the loop); a rehearsal
        fit on the plan's own arm is run at once (its time said against the
        handover: the second of two, the first pays the imports). Returns the law, or None for a
        law that does not re-plan.

        Parameters
        ----------
        law : object
            The node's law.
        sim_time : bool
            Whether the node follows /clock (lockstep).
        """
        from flexlink_control.core.assembly.adaptive import AdaptiveMove

        if not isinstance(law, AdaptiveMove):
            return None
        self.start_process()
        law.submit, law.wait = self._pool.submit, bool(sim_time)
        fn, args, kw = law.rehearsal()
        first = (law.n_switch - law.n_identify) * law.dt
        last = (law.slots[-1] - law.n_identify) * law.dt
        log = self._log

        def said(fut) -> None:
            try:
                took = fut.result().seconds
            except Exception as exc:  # noqa: BLE001 - said, the move then goes on as planned
                log.error(f"re-planned move: the rehearsal fit failed: {why_failed(exc)}")
                return
            slow = took > 0.7 * last
            (log.warning if slow else log.info)(
                "re-planned move: a rehearsal fit (an arm at x 1.05 with a 0.03 kg tip mass) "
                f"took {took:.2f} s in the planner process; the rest is switched in "
                f"{first:.2f} s after the identification, or at a later slot up to {last:.2f} s"
                + ("; raise reference.replan_handover" if slow else "")
            )

        self._pool.submit(fn, *args, **kw)  # the first pays the imports and fills the caches
        self._pool.submit(fn, *args, **kw).add_done_callback(said)
        return law

    def clear(self) -> None:
        """Forget the goals (a new time base: the node holds where the arm is)."""
        self._ready.clear()
        self._plan_from = None

    def shutdown(self) -> None:
        """End the planner process (a plan under way is dropped)."""
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)


def rate_words(cfg) -> str:
    """How the planned moves' rate is bounded, for the log ('' without a rate limit).

    Parameters
    ----------
    cfg : ControllerConfig
        The design's configuration.
    """
    r = cfg.control.rate_limit
    return "" if math.isinf(r) else f" and {r:g} {cfg.model.actuator.unit} per period"


#: The planner process's environment: one thread for the BLAS and OpenMP of numpy and scipy.
_ONE_THREAD = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def _planner_init() -> None:
    """The planner process runs at normal priority, niced: it must never compete with the loop;
    a Ctrl-C in the terminal (sent to the whole process group) is the node's to handle: the
    node shuts the planner down (no KeyboardInterrupt traceback from here).
    """
    import os
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)

    try:
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    except (AttributeError, OSError):
        pass
    try:
        os.nice(10)
    except OSError:
        pass
    import flexlink_control.core.planning  # noqa: F401 - the import cost is paid here, once


def _plan(cfg, start, target):
    from flexlink_control.core.planning import plan_for

    return plan_for(cfg, start, target)

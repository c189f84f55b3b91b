"""fo_smc: the FO-SMC controller, a managed (lifecycle) node.

Subscribes ``/joint_states`` (sensor_msgs/JointState), runs one observer and SMC update per
valid measurement and publishes the command (a torque, or volts with actuator.type dc_motor) on
``command_topic`` (default ``/effort_controller/commands``; std_msgs/Float64MultiArray, the
ros2_control forward command controller convention). Publishes ``~/signals``
(std_msgs/Float64MultiArray, ``signals_batch`` samples a message while a subscriber is matched:
rows of the measurement's stamp and sigma, g_hat_0, g_hat_1, u, u_applied, theta_d, dtheta_d,
ddtheta_d; layout in :mod:`flexlink_control.core.telemetry`) and ``/diagnostics``
(diagnostic_msgs/DiagnosticArray, 1 Hz and on every change). With ``reference.mode: topic`` it
takes the reference from ``~/reference`` (std_msgs/Float64MultiArray [theta_d, dtheta_d,
ddtheta_d]). With ``reference.mode: planned`` it tracks the plan of ``reference.plan_file``
from its first measurement; without a plan file it holds the first measured tip angle and plans
a minimum-time move to every goal on ``~/goal`` (std_msgs/Float64, the target tip angle [rad])
in a planner process of its own (normal priority; the loop never waits for it), each move
starting when its plan is ready and the move before it has ended.

Lifecycle: configure builds and verifies the design (an invalid one fails
the transition with its reason); activate starts commanding; deactivate
commands zero torque.  ``autostart`` (default true) configures and activates
at start-up, so a plain ``ros2 run flexlink_control fo_smc`` just works; with
autostart, a design that fails verification ends the process with one
``[FATAL]`` line and exit status 1.
"""

from __future__ import annotations

import math
import sys
import threading
import time
from dataclasses import dataclass

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import SetParametersResult
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Float64MultiArray, MultiArrayDimension

from flexlink_control.core.assembly import (
    build_controller,
    build_design,
    build_monitor,
    build_reference,
)
from flexlink_control.core.config import (
    ControllerConfig,
    RtConfig,
    monitor_config,
    safety_config,
)
from flexlink_control.core.errors import FlexlinkError
from flexlink_control.core.holding import HoldGuard
from flexlink_control.core.loopwatch import LoopWatch
from flexlink_control.core.params import coerce
from flexlink_control.core.planning import MoveSequence
from flexlink_control.core.safety import SafeLoop
from flexlink_control.core.schema import FO_SMC_PARAMS
from flexlink_control.core.sourcelock import SourceLock, short_id
from flexlink_control.core.telemetry import SignalBatcher
from flexlink_control.nodes.common import (
    GRANT_HINT,
    LOOP_QOS,
    MEASUREMENT_QOS,
    TELEMETRY_QOS,
    apply_realtime,
    declare_schema,
    fatal,
    make_executor,
    publish,
    run_main,
    spin_node,
)
from flexlink_control.nodes.goals import GoalPlanner, rate_words
from flexlink_control.nodes.graphwatch import GraphWatch
from flexlink_control.nodes.waitloop import LoopThread, Taker, thread_realtime

__all__ = ["FoSmcNode", "main", "SIGNAL_NAMES", "NODE_PARAMS"]

#: A newest measurement this many periods later than the loop's baseline is a stall's backlog
#: still arriving: the loop waits up to a period for the next of it before it answers.
STALL_PERIODS = 3

SIGNAL_NAMES = [
    "sigma",
    "g_hat_0",
    "g_hat_1",
    "u",
    "u_applied",
    "theta_d",
    "dtheta_d",
    "ddtheta_d",
]

from flexlink_control.core.schema import FO_SMC_NODE_PARAMS as NODE_PARAMS  # noqa: E402


class FoSmcNode(LifecycleNode):
    """The node shell around one control law in a :class:`SafeLoop`; subclasses (``excite``)
    change the law (:meth:`_build`), the schema and the names below.

    Parameters
    ----------
    kwargs : dict
        Passed to rclpy's LifecycleNode (a context, parameter overrides).
    """

    NODE_NAME = "fo_smc"
    SCHEMA = FO_SMC_PARAMS + NODE_PARAMS
    LOOP_NAME = "FO-SMC control loop"
    SIGNALS = SIGNAL_NAMES

    def __init__(self, **kwargs) -> None:
        # undeclared names reach the schema check (refused there, with a suggestion)
        super().__init__(self.NODE_NAME, allow_undeclared_parameters=True, **kwargs)
        self._specs = {s.name: s for s in self.SCHEMA}
        self.params = declare_schema(self, self.SCHEMA)
        self.done = False  # the law finished its job: the node stops (excite)
        self.exit_code = 0  # the process's, once done (excite: 1 when its run was aborted)
        self.loop: SafeLoop | None = None
        self.design = None
        self.active = False
        self.config_error: str | None = None
        self._subs = []
        self._loop_timers = []
        self._cmd = Float64MultiArray()
        self._batch = SignalBatcher(
            self.SIGNALS, self.params["signals_batch"], Float64MultiArray, MultiArrayDimension
        )
        self._names_cache = None
        self._idx = (0, 1)
        self._t0_ns = None
        self._ref = (self.params.get("reference.target", 0.0), 0.0, 0.0)
        self.cmd_pub = None
        self.sig_pub = None
        self.published = {"commands": 0, "signals": 0}
        self._reinits_seen = 0
        self._taker: Taker | None = None
        self._thread: LoopThread | None = None
        self._lock = threading.RLock()  # the loop thread and the executor's callbacks
        self._sig_listeners = False
        self._sig_check = 0
        self.stop_requested: str | None = None  # a signal asked for the controlled stop
        self._finished = False  # the last command (the safe torque) is out
        self.loop_error: BaseException | None = None
        self._stop_deadline = math.inf
        self.source_lock: SourceLock | None = None  # made at configure
        self._arm: ControllerConfig | None = None  # the arm's config (_build sets it)
        self._graphwatch = GraphWatch(
            self, lambda: self.source_lock, self._check_commanders, self.get_logger()
        )
        self._other_time = -1e9
        self._sim_time = bool(self.get_parameter("use_sim_time").value)
        #: the loop's clock [s]: monotonic on the wall clock (one read per batch, in the loop
        #: thread), the ROS clock when following /clock
        self._now = self._ros_now if self._sim_time else time.monotonic
        self._goal_mode = False
        self._deflection = False  # joints.tip_signal deflection (set at configure)
        self._planned_ref = False  # reference.mode planned: the signals carry the planned tip
        self._goals = GoalPlanner(self.get_logger())
        p = self.params
        if p.get("reference.mode") == "planned" and not p.get("reference.plan_file"):
            # the planner process starts now, before the real-time setup: it must not inherit
            # SCHED_FIFO, and its imports (scipy's HiGHS) take a second
            self._goals.start_process()
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_timer(self.params["diagnostics_period"], self._publish_diagnostics)
        self._stop_said = None  # the stop's (reason, note, braking over) last said
        self._last_batch = -math.inf  # monotonic time of the last batch of measurements
        self._status = None  # (monotonic time, steps, withheld, saturated) of the last status line
        self._saturated = 0  # steps at u_max
        self.create_timer(5.0, self._status_line)
        self.add_on_set_parameters_callback(self._on_set_parameters)

    # ------------------------------------------------------------------ helpers
    def _build(self, params: dict) -> "Built":
        """The design, the law and the reference of ``params``, nothing of the node changed (a
        change that fails leaves the node as it was; :meth:`_adopt` takes a success).
        """
        cfg = ControllerConfig.from_params(params)  # node-only parameters are set aside there
        design = build_design(cfg)
        ctrl = build_controller(design, cfg)
        if cfg.control.delay_periods < 0:
            # auto: a lockstep plant applies the answer within its period; a driver on the wall
            # clock from its next tick (control.delay_periods)
            ctrl.set_delay_periods(0 if self._sim_time else 1)
        goal_mode = cfg.reference.mode == "planned" and not cfg.reference.plan_file
        ref = None
        if cfg.reference.mode != "topic" and not goal_mode:
            ref = build_reference(cfg, design)
        return Built.of(cfg, design, ctrl, ref, goal_mode=goal_mode)

    def _adopt(self, b: "Built") -> None:
        """What the node keeps of a build that succeeded (the design and the reference are
        handed to the loop by the caller).
        """
        self._arm = b.arm
        self._goal_mode = b.goal_mode
        self._deflection = b.deflection
        self._planned_ref = b.planned_ref

    def _msg_now(self, msg) -> float:
        """The loop's time at a measurement: its stamp when following /clock (the ROS clock
        is updated by the executor's thread and may lag the measurements taken by the loop's
        thread: a lagging clock read as the time of a measurement later tripped the watchdog
        when it caught up), the monotonic clock otherwise.
        """
        if self._sim_time:
            st = msg.header.stamp
            return st.sec + st.nanosec * 1e-9
        return self._now()

    def _ros_now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    # ------------------------------------------------------------------ lifecycle
    def on_configure(self, state) -> TransitionCallbackReturn:
        """Lifecycle: validate the parameters, build the design and the guarded law.

        Parameters
        ----------
        state : State
            The lifecycle state being left.
        """
        p = self.params
        try:
            b = self._build(p)
            self._adopt(b)
            self.design, ctrl, self.reference = b.design, b.law, b.reference
            self._cmd_index, ncmd = b.command_index, b.commands
            cfg = safety_config(p, ctrl.dt)
            if abs(cfg.safe_torque) > ctrl.u_max:
                raise FlexlinkError(
                    f"safety.safe_torque {cfg.safe_torque} exceeds control.u_max {ctrl.u_max}"
                )
        except (FlexlinkError, ValueError) as exc:
            self.config_error = str(exc)
            self.get_logger().error(f"configure failed: {exc}")
            return TransitionCallbackReturn.FAILURE
        try:
            return self._configure_loop(p, ctrl, cfg, ncmd)
        except (FlexlinkError, ValueError) as exc:  # the reason is said, never "None"
            self.config_error = str(exc)
            self.get_logger().error(f"configure failed: {exc}")
            self._stop_thread()
            return TransitionCallbackReturn.FAILURE

    def _configure_loop(self, p: dict, ctrl, cfg, ncmd: int) -> TransitionCallbackReturn:
        """The rest of configure, with the law built: the guarded loop, its topics, its thread."""
        self.config_error = None
        mcfg = monitor_config(p)
        monitor = build_monitor(self._arm, mcfg) if (mcfg and self._arm is not None) else None
        move = self.reference.envelope() if self.reference is not None else None
        self.loop = SafeLoop(ctrl, cfg, monitor, move)
        self.source_lock = SourceLock(
            silence=p["safety.source_timeout"],
            source_node=p["measurement.source_node"],
            listen=p["measurement.listen_time"],
        )
        self._cmd_data = [0.0] * ncmd
        self.hub, self.tip = p["joints.hub"], p["joints.tip"]
        self._pub_signals = p["publish_signals"]
        self._answer_newest = p["measurement.answer_newest_only"]
        self._u_sat = 0.999 * ctrl.u_max
        self._sig_listeners, self._sig_check = False, 0
        self._hold = None
        if not self._sim_time and p["safety.hold_window"] > 0:
            self._hold = HoldGuard(
                max(1, int(round(p["safety.hold_window"] / ctrl.dt))),
                ctrl.dt,
                limit=p["safety.hold_limit"],
                warn=min(0.1, p["safety.hold_limit"]),
            )
        self._hold_warned = -math.inf
        self._watch = LoopWatch(ctrl.dt, ctrl.u_max)
        self._use_effort = p["measurement.use_effort"]
        try:
            self.cmd_pub = self.create_publisher(Float64MultiArray, p["command_topic"], LOOP_QOS)
        except Exception as exc:  # noqa: BLE001 - rclpy's name exceptions have no common base
            raise FlexlinkError(
                f"parameter command_topic = {p['command_topic']!r} is not a valid topic name "
                f"({type(exc).__name__})"
            ) from None
        self.sig_pub = self.create_publisher(Float64MultiArray, "~/signals", TELEMETRY_QOS)
        # the measurements are taken by the loop's own wait set, in its own thread (waitloop)
        self._taker = Taker(self, JointState, "/joint_states", MEASUREMENT_QOS)
        self._subs = []
        if p.get("reference.mode") == "topic":
            self._subs.append(
                self.create_subscription(Float64MultiArray, "~/reference", self._on_reference, 10)
            )
        if self._goal_mode:
            self._goals.start_process()
            self._subs.append(self.create_subscription(Float64, "~/goal", self._on_goal, 10))
            self.get_logger().info(
                "planned moves on goals: holding the first measured tip angle; a goal on "
                f"{self.resolve_topic_name('~/goal')} (std_msgs/Float64 [rad]) is planned "
                f"(minimum time within u_max (1 - {self._arm.reference.plan_margin:g})"
                f"{rate_words(self._arm)}) and started when ready"
            )
        wd = cfg.watchdog_timeout
        self._watchdog_period = max(min(wd / 2.0, 0.005), 0.001)
        self._last_watchdog_call = None
        self._trip_log: tuple[float, str] | None = None  # a watchdog trip not yet logged
        self._loop_timers = [self.create_timer(0.1, self._poll_graph_if_changed)]
        self._graphwatch.poll()
        self._thread = LoopThread(
            self._taker,
            self._on_batch,
            self._on_idle,
            self._watchdog_period,
            setup=self._thread_setup,
            on_error=self._on_loop_error,
            name=f"{self.NODE_NAME} loop",
        )
        self._thread.start()
        self._log_configured(ctrl, wd)
        if monitor is not None:
            det = monitor.detection_time()
            self.get_logger().info(
                f"consistency monitor: a source that freezes while the law commands u_max "
                f"trips it within {det * 1e3:.0f} ms (estimated input disturbance beyond "
                f"{monitor.limit:.3g} N m), or as soon as the measured motion leaves the "
                f"commands' prediction by {mcfg.residual_limit * 1e3:g} mrad; runaway at "
                f"{mcfg.speed_factor:g} x the move's speed or {mcfg.error_margin:g} rad beyond "
                "it; a stop brakes to rest within u_max"
            )
        return TransitionCallbackReturn.SUCCESS

    def _poll_graph_if_changed(self) -> None:
        """The 0.1 s graph timer (:meth:`GraphWatch.poll_if_changed`)."""
        self._graphwatch.poll_if_changed(
            self._taker.get_publisher_count() if self._taker is not None else 0
        )

    def _thread_setup(self) -> None:
        """In the loop thread, first: SCHED_FIFO and CPUs for this thread only."""
        if self._sim_time:
            return
        rt = RtConfig.from_params(self.params)
        try:
            done = thread_realtime(rt.priority, list(rt.cpus) or None)
        except OSError as exc:
            self.get_logger().warning(
                f"real time: no SCHED_FIFO priority {rt.priority} (or CPUs {list(rt.cpus)}) for "
                f"the loop thread ({exc.strerror or exc}); running with normal scheduling; "
                f"{GRANT_HINT}"
            )
            return
        if done:
            self.get_logger().info("real-time setup: " + ", ".join(done))

    def _on_loop_error(self, exc: BaseException) -> None:
        """The loop thread ended on an error while the context is valid: said, and the node
        stops (the executor's loop sees ``done``).
        """
        import rclpy

        if not rclpy.ok(context=self.context):
            return
        self.get_logger().error(f"the control loop ended: {type(exc).__name__}: {exc}")
        self.loop_error = exc
        self.done = True

    def _check_commanders(self) -> None:
        """Another node publishing on the command topic while this one drives: two controllers
        on one arm, each fighting the other's commands. A controlled stop, said on /diagnostics
        with the other node's name (when in doubt, do not drive).
        """
        if not self.active or self.loop is None or self.cmd_pub is None:
            return
        if self.loop.stopped is not None:
            return
        topic = self.cmd_pub.topic_name
        me = self.get_fully_qualified_name()
        others = sorted(
            {
                f"{i.node_namespace.rstrip('/')}/{i.node_name}"
                for i in self.get_publishers_info_by_topic(topic)
            }
            - {me}
        )
        if not others:
            return
        reason = (
            f"command conflict: {', '.join(others)} also commands the joints on {topic} (two "
            "controllers on one arm)"
        )
        self.get_logger().error(reason)
        with self._lock:
            self._command(self.loop.fault(reason))
            self._stop_logged()
        self._publish_diagnostics()

    def _log_configured(self, ctrl, wd: float) -> None:
        p = self.params
        d = self.design
        self.get_logger().info(
            f"design verified: observer order {d.observer.order}, design model "
            f"{d.design_model.nmodes} modes, "
            f"closed-loop spectral radius {d.rho_design:.5f} (design) / "
            + (
                f"{d.rho_truth:.5f} ({d.truth_modes}-mode truth)"
                if d.rho_truth
                else "not checked (truth)"
            )
            + f", {d.rho_delay:.5f} with the command one period late"
            + f"; u_max {ctrl.u_max} N m; watchdog {wd * 1e3:g} ms; reference "
            f"{p['reference.mode']}"
        )
        if d.conditionally_stable:
            self.get_logger().warning(d.gain_scan_summary())

    def on_activate(self, state) -> TransitionCallbackReturn:
        """Lifecycle: start commanding.

        Parameters
        ----------
        state : State
            The lifecycle state being left.
        """
        if self.loop is not None:
            self.loop.rearm()
            self.source_lock.reset()
            self._t0_ns = None
            self._watch.reset()
            if self._hold is not None:
                self._hold.reset()
            if self._goal_mode:  # a new time base: hold where the arm is, forget the goals
                self.reference = None
                self._goals.clear()
        self.active = True
        if self.loop is not None:
            src = self.params["measurement.source_node"]
            self.get_logger().info(
                f"waiting for measurements on {self._taker.topic_name} from "
                + (f"{src} (measurement.source_node)" if src else "its one publisher")
            )
        self._publish_diagnostics()
        return TransitionCallbackReturn.SUCCESS

    def on_deactivate(self, state) -> TransitionCallbackReturn:
        """Lifecycle: command the safe torque and stop commanding.

        Parameters
        ----------
        state : State
            The lifecycle state being left.
        """
        with self._lock:
            self._command(self.loop.config.safe_torque if self.loop else 0.0)
            self._flush_signals()
            self.active = False
        self._publish_diagnostics()
        return TransitionCallbackReturn.SUCCESS

    def on_cleanup(self, state) -> TransitionCallbackReturn:
        """Lifecycle: drop the design and the law.

        Parameters
        ----------
        state : State
            The lifecycle state being left.
        """
        self._stop_thread()
        for s in self._subs:
            self.destroy_subscription(s)
        for t in self._loop_timers:
            self.destroy_timer(t)
        for pub in (self.cmd_pub, self.sig_pub):
            if pub is not None:
                self.destroy_publisher(pub)
        self._subs, self._loop_timers = [], []
        self.cmd_pub, self.sig_pub, self.loop = None, None, None
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state) -> TransitionCallbackReturn:
        """Lifecycle: the safe torque, then the end.

        Parameters
        ----------
        state : State
            The lifecycle state being left.
        """
        if self.active:
            self._command(self.loop.config.safe_torque if self.loop else 0.0)
            self.active = False
        return TransitionCallbackReturn.SUCCESS

    # ------------------------------------------------------------------ parameters
    def _on_set_parameters(self, params) -> SetParametersResult:
        changed = {}
        for prm in params:
            if prm.name not in self.params:
                continue
            v = prm.value
            if v is not None and not isinstance(v, (str, bool, int, float)):
                v = list(v)
            try:
                changed[prm.name] = coerce(self._specs[prm.name], v)
            except FlexlinkError as exc:
                return SetParametersResult(successful=False, reason=f"rejected: {exc}")
        if not changed:
            return SetParametersResult(successful=True)
        fixed = sorted(k for k in changed if k.startswith("reference."))
        if fixed and self.loop is not None:
            # the reference's subscriptions, plan and the monitor's envelope are made at
            # configure: a change now would be accepted and not followed
            return SetParametersResult(
                successful=False,
                reason=f"rejected: {', '.join(fixed)} cannot change while configured: send a "
                "goal on ~/goal (a planned move), publish on ~/reference (reference.mode: "
                "topic), or set it and configure again (deactivate, cleanup, configure)",
            )
        new = dict(self.params)
        new.update(changed)
        try:
            b = self._build(new)
        except (FlexlinkError, ValueError) as exc:
            return SetParametersResult(successful=False, reason=f"rejected: {exc}")
        self.params = new
        self._adopt(b)
        if self.loop is not None:
            with self._lock:
                self.loop.replace_controller(b.law)  # continues from the last measurement
                self.design, self.reference = b.design, b.reference
            self.get_logger().info(
                f"parameters changed ({', '.join(sorted(changed))}): design re-verified, observer "
                "re-initialised"
            )
        return SetParametersResult(successful=True)

    # ------------------------------------------------------------------ loop
    def _command(self, u: float) -> None:
        if self.cmd_pub is None:
            return
        data = self._cmd_data
        data[self._cmd_index] = u
        self._cmd.data = data
        if publish(self.cmd_pub, self._cmd, self.context):
            self.published["commands"] += 1

    def _on_reference(self, msg: Float64MultiArray) -> None:
        v = list(msg.data) + [0.0, 0.0, 0.0]
        if all(math.isfinite(x) for x in v[:3]):
            self._ref = (v[0], v[1], v[2])

    def _carries_joints(self, msg: JointState) -> bool:
        names = msg.name
        return names == self._names_cache or self.hub in names or self.tip in names

    def _on_batch(self, batch: list, mono: float) -> None:
        """The loop thread: every measurement taken in one wait, oldest first.

        No burst after a stall: on the wall clock the measurements that waited are all taken
        at once; all of them step the observer, and only the newest is answered (the others'
        answers are withheld, ``SafeLoop.withhold``).
        """
        if not self.active:
            return
        self._last_batch = mono
        with self._lock:
            self._check_listeners()
            if self._answer_newest and not self._sim_time:
                batch = self._gather(batch)
            if len(batch) == 1 or self._sim_time or not self._answer_newest:
                for m, i in batch:
                    self._on_measurement_source(m, i, answer=True)
            else:
                # the answer goes to the newest from the locked source (another node's joint
                # states, a gripper's, may be the newest message)
                last = len(batch) - 1
                lock = self.source_lock
                if lock.locked:
                    mine = [n for n, (_, i) in enumerate(batch) if _gid(i) == lock.source]
                    last = mine[-1] if mine else last
                for n, (m, i) in enumerate(batch):
                    self._on_measurement_source(m, i, answer=n == last)
            loop = self.loop  # the stop said before a signal's stop ends the process
            if loop.stopped is not None or self._stop_said is not None:
                self._say_stop()
            if self.stop_requested is not None:
                self._continue_stop(mono)

    def _say_stop(self) -> None:
        """A stop, or a change of it (the measurements froze while braking, the braking over),
        said at once: one line and /diagnostics, in the loop thread, within the batch that
        decided it.
        """
        loop = self.loop
        b = loop.brake
        key = (loop.stopped, loop.stop_note, bool(b is not None and b.active and b.at_rest))
        said, self._stop_said = self._stop_said, key
        if key == said or loop.stopped is None:
            if loop.stopped is None:
                self._stop_said = None
            return
        log = self.get_logger()
        message = loop.status(self._now())[1]
        if said is None or said[:2] != key[:2]:
            log.error(message)
        elif key[2]:
            how = log.warning if b.gave_up else log.info
            how(message)
        self._publish_diagnostics()

    def _stop_logged(self) -> None:
        """The stop just decided was said where it was decided (the hold, a command conflict, a
        second source, a signal): :meth:`_say_stop` says only what changes after it.
        """
        loop = self.loop
        b = loop.brake
        self._stop_said = (loop.stopped, loop.stop_note, bool(b and b.active and b.at_rest))

    def _on_measurement_source(self, msg: JointState, info, *, answer: bool) -> None:
        src = _gid(info)
        self._graphwatch.saw(src)  # a publisher the last poll did not see: once per publisher
        lock = self.source_lock
        before = lock.source if lock.locked else None
        if not lock.locked:
            lock.matched = self._taker.get_publisher_count()
        # the node's clock, not the message's stamp: two sources' stamps need not share a base
        # (a stale simulator's run ahead of the arm's and would take over a "silent" lock)
        verdict = lock.classify(src, self._carries_joints(msg), self._now(), time.monotonic())
        if verdict in (lock.IGNORE, lock.LISTEN):
            return  # (a lockstep plant resends an unanswered measurement after 0.5 s)
        if verdict == lock.WAIT:  # before the first lock: the graph lags the data
            self._graphwatch.wait_for(src, lock.message)
            return  # unanswered, as while listening: nothing driven, no lockstep tick spent
        if verdict == lock.OTHER_NODE:
            self._other_node(lock.message)
            return
        if verdict == lock.AMBIGUOUS:
            if "not yet identified" in lock.message:
                self._graphwatch.poll_soon()  # the refusal names both nodes as soon as it can
            self._foreign(lock.message)
            self._command(self.loop.config.safe_torque)  # nothing is driven on a guess
            return
        if verdict == lock.FOREIGN:
            first = self.loop.stopped is None
            self._foreign(lock.message)
            u = self.loop.fault(f"measurement conflict: {lock.message}")
            if first:
                self._stop_logged()  # (_foreign said it)
                self._command(u)
                self._publish_diagnostics()
            return
        if before != lock.source:
            self._locked(before)
        self._on_measurement(msg, answer=answer)

    def _locked(self, before: bytes | None) -> None:
        """A new lock (the first, or moved from the silent ``before``): said, and the loop's
        hold given a window's time before it is judged.
        """
        lock = self.source_lock
        if self._hold is not None:
            # what queued while the lock waited (the graph lags the data) reaches the loop over
            # several takes before it has commanded anything (tens of samples a millisecond)
            self._hold.reset(grace_from=self._last_batch)
        who = f"{lock.node_of(lock.source)} (publisher {short_id(lock.source)})"
        if before is None:
            self.get_logger().info(f"measurements: locked to {who}")
        else:
            self.get_logger().warning(
                f"measurements: publisher {short_id(before)} silent for more than "
                f"{lock.silence * 1e3:g} ms, lock moved to {who}"
            )

    # ------------------------------------------------------------------ planned moves
    def _on_goal(self, msg: Float64) -> None:
        """A goal: plan the move to it in the planner process, from where the last goal ends."""
        if not self.active or self.loop is None:
            return
        g = float(msg.data)
        lo, hi = self.loop.config.tip_limits
        log = self.get_logger()
        if not (math.isfinite(g) and lo <= g <= hi):
            log.error(f"goal {g!r} rad refused: outside safety.tip_limits [{lo:g}, {hi:g}]")
            return
        if self.reference is None:
            log.warning(f"goal {g:.6g} rad refused: no measurement yet (the start is unknown)")
            return
        start = self._goals.submit(self._arm, self.reference.target, g)
        log.info(f"goal {g:.6g} rad: planning the move from {start:.6g} rad")

    def _other_node(self, message: str) -> None:
        now = self._now()
        first = now - self._other_time > 1.0
        self._other_time = now
        self.loop.count.rejected["foreign_source"] += 1
        if first:
            self.get_logger().warning(f"measurements: {message}")

    def _gather(self, batch: list) -> list:
        """After a stall the backlog reaches the loop's queue over a while (the middleware's
        threads were stalled too): while the newest message taken is late (more than a period
        beyond the transport's latency) or several were waiting, take what arrived meanwhile,
        so that only the newest is answered.
        """
        hold = self._hold
        if hold is None:
            return batch
        for _ in range(50):
            st = batch[-1][0].header.stamp
            age = time.time_ns() - (st.sec * 1_000_000_000 + st.nanosec)
            if len(batch) == 1 and not hold.late(age):
                return batch
            more = self._taker.take_now()
            if not more and hold.late(age - STALL_PERIODS * hold.dt_ns):
                # a stall's backlog: the middleware hands it over one message at a time;
                # the next one of it comes within a period, or the newest has been taken
                more = self._taker.wait(hold.dt_ns)
            if not more:
                return batch
            batch = batch + more
        return batch

    def _foreign(self, conflict: str) -> None:
        now = self._now()
        first = not self.loop.now_conflicted(now)
        self.loop.refuse_foreign(now, conflict)
        if first:
            self.get_logger().error(f"measurement conflict: {conflict}")
            self._publish_diagnostics()

    def _on_measurement(self, msg: JointState, answer: bool = True) -> None:
        """One measurement through the guarded law; ``answer`` False: newer ones wait behind it,
        so the observer steps but the command is withheld.
        """
        loop = self.loop
        got = self._positions(msg)
        if got is None:
            self._command(loop.reject("missing_joint"))
            return
        yc, yt, i = got
        st = msg.header.stamp
        ns = st.sec * 1_000_000_000 + st.nanosec
        if self._t0_ns is None:
            self._t0_ns = ns
        ref = self._reference_at(ns, yt)
        if ref is None:
            self._command(loop.reject("non_finite"))
            return
        effort = None
        if self._use_effort:
            eff = msg.effort
            if len(eff) > i:
                effort = eff[i]
        was_tripped = loop.watchdog_tripped
        now = ns * 1e-9 if self._sim_time else self._now()
        u, stepped = loop.on_measurement(now, ns, yc, yt, ref, effort)
        if stepped and not answer:
            u = loop.withhold()  # newer measurements wait behind this one: answer only those
        else:
            if stepped:
                loop.sent()
            self._command(u)
        if stepped:
            self._stepped(st, ns, u, ref, answer)
            if loop.stopped is None:
                said = self._watch.step(yt - ref[0], u)
                if said is not None:
                    self.get_logger().warning(said)
                    self._publish_diagnostics()
        if was_tripped and not loop.watchdog_tripped:
            self._say_back()

    def _positions(self, msg: JointState) -> tuple[float, float, int] | None:
        """(theta_c, theta_t, the hub joint's index) of a measurement; None if a joint is
        missing. A deflection sensor's tip joint carries alpha = theta_t - theta_c.
        """
        names = msg.name
        if names != self._names_cache:
            try:
                self._idx = (names.index(self.hub), names.index(self.tip))
                self._names_cache = list(names)
            except ValueError:
                return None
        pos = msg.position
        i, j = self._idx
        if len(pos) <= max(i, j):
            return None
        yc, yt = pos[i], pos[j]
        if self._deflection:
            yt = yc + yt
        return yc, yt, i

    def _reference_at(self, ns: int, yt: float):
        """The reference tuple at stamp ``ns``; with goals, the move sequence starts from the
        first tip angle (None if that one is not finite).
        """
        if self._goal_mode:
            if self.reference is None:
                if not math.isfinite(yt):
                    return None
                self.reference = MoveSequence(self.design, yt)
            if self._goals.waiting and self._goals.start_ready(
                self.reference, (ns - self._t0_ns) * 1e-9
            ):
                self._watch.reset()  # a new reference to settle on
        if self.reference is None:
            return self._ref
        return self.reference.full((ns - self._t0_ns) * 1e-9)

    def _check_listeners(self) -> None:
        """Telemetry only while someone subscribes (asked every 100 batches)."""
        self._sig_check -= 1
        if self._sig_check <= 0:
            self._sig_check = 100
            self._sig_listeners = bool(
                self._pub_signals
                and self.sig_pub is not None
                and self.sig_pub.get_subscription_count() > 0
            )

    def _stepped(self, st, ns: int, u: float, ref, answer: bool) -> None:
        """After a step of the law: saturation count, telemetry, the loop's hold."""
        if abs(u) >= self._u_sat:
            self._saturated += 1
        if self._sig_listeners:
            self._publish_signals(st, ns, u, ref)
        if self._hold is not None and self.loop.stopped is None:
            self._record_hold(ns, answer)
        self._after_step()

    def _record_hold(self, ns: int, answer: bool) -> None:
        hold = self._hold
        # the batch's monotonic time: no clock read of its own per sample
        hold.record(time.time_ns() - ns if answer else None, not answer, self._last_batch)
        if hold.bad and hold.seen % 100 == 0:
            self._judge_hold()

    def _judge_hold(self) -> None:
        """The loop's hold over its window: a WARNING (once per 5 s) beyond the warning share,
        the controlled stop beyond the limit.
        """
        hold = self._hold
        verdict = hold.verdict()
        if verdict is None:
            return
        share = (
            f"{hold.bad} of the last {hold.window} answers late (beyond one period) or withheld"
        )
        if verdict == "stop":
            reason = (
                f"the loop is not held: {share}, more than the {hold.limit:.0%} allowed "
                "(the design is verified with the command one period late); "
                "run 'flexlink doctor' for the rate this machine holds"
            )
            self.get_logger().error(reason + "; braking to rest")
            self._command(self.loop.fault(reason))
            self._stop_logged()
            self._publish_diagnostics()
            return
        mono = time.monotonic()
        if mono - self._hold_warned > 5.0:
            self._hold_warned = mono
            self.get_logger().warning(
                f"the loop is barely held: {share}; 'flexlink doctor' measures what this "
                "machine holds"
            )

    def _publish_signals(self, stamp, ns: int, u: float, ref) -> None:
        r = self.loop.last_result
        if self._planned_ref:
            # the law's tuple carries Gamma x_d: publish the planned tip angle and rate
            ref = self.reference((ns - self._t0_ns) * 1e-9)
        if self._batch.add(
            stamp.sec, stamp.nanosec, (r.sigma, r.g0, r.g1, r.u, u, ref[0], ref[1], ref[2])
        ):
            self._flush_signals()

    def _flush_signals(self) -> None:
        """Publish the signals collected so far (a full batch, or the rest at a stop)."""
        m = self._batch.message()
        if m is not None and self.sig_pub is not None:
            n = m.layout.dim[0].size
            if publish(self.sig_pub, m, self.context):
                self.published["signals"] += n

    def _say_back(self) -> None:
        loop = self.loop
        how = (
            "observer re-initialised"
            if loop.count.reinitialisations > self._reinits_seen
            else "short gap, observer continues"
        )
        self._reinits_seen = loop.count.reinitialisations
        if self._hold is not None:
            # a driver's stamps may not have advanced with the gap, and its backlog is its own:
            # it reaches the loop over several takes (250 of 250 "late or withheld" 55 ms after
            # a gap once here, and the arm was stopped): a window's time not judged, as at a lock
            self._hold.reset(after_gap=True, grace_from=self._last_batch)
        self.get_logger().info(f"measurements are back: {how}, commanding again")
        self._publish_diagnostics()

    def _after_step(self) -> None:
        """Called after every step of the law (the excite node ends its sequence here)."""

    def _on_idle(self, mono: float) -> None:
        """The loop thread, between measurements (at least every watchdog period): the
        watchdog, the controlled stop of a signal, the loop's hold.
        """
        if not self.active or self.loop is None:
            return
        with self._lock:
            self._watchdog(mono)
            if self._batch.n and mono - self._last_batch > 0.02:
                self._flush_signals()  # the measurements paused (a run's end): the rest out
            if self.loop.stopped is not None or self._stop_said is not None:
                self._say_stop()
            if self.stop_requested is not None:
                self._continue_stop(mono)

    def _watchdog(self, mono: float) -> None:
        last, self._last_watchdog_call = self._last_watchdog_call, mono
        if last is not None and mono - last > 3.0 * self._watchdog_period:
            # this process itself was stalled (preempted, stopped): the measurements it missed
            # wait in its queue; judge the source once they have been taken
            return
        now = self._now()
        before = self.loop.watchdog_tripped
        if self.loop.check_watchdog(now):
            self._command(self.loop.config.safe_torque)
            if not before:
                # the log line waits up to 0.2 s for the graph: a source that ended normally
                # (plant_sim at the end of its run, a driver shut down) leaves the graph at
                # once, and that is not an error; one still there but silent is
                said = self.loop.status(now)[1]
                if self.loop.stopped is not None:  # the status is the stop's: say the gap
                    wd = self.loop.config.watchdog_timeout * 1e3
                    said = f"watchdog: no valid measurement for more than {wd:.0f} ms ({said})"
                self._trip_log = (mono, said)
                self._publish_diagnostics()
            self._judge_trip(mono)
        elif self._trip_log is not None:  # back before the judgement: it was a gap
            self.get_logger().warning(self._trip_log[1] + " (a gap: measurements are back)")
            self._trip_log = None

    # ------------------------------------------------------------------ the stop on a signal
    def request_stop(self, why: str) -> None:
        """SIGINT or SIGTERM (the main thread): brake the arm to rest within u_max, command the
        safe torque, make sure the driver has it, then end (``done``). A second signal, or a
        loop that is not running, ends at once with the safe torque.

        Parameters
        ----------
        why : str
            The signal's name, for the log.
        """
        log = self.get_logger()
        with self._lock:
            if self.stop_requested is not None:
                log.warning(f"{why} again: stopping at once with the safe torque")
                self._finish_stop()
                return
            self.stop_requested = why
            loop = self.loop
            running = (
                self.active
                and loop is not None
                and loop.last_valid_time is not None
                and not loop.watchdog_tripped
                and self._thread is not None
                and self._thread.alive
            )
            if not running:
                self._finish_stop()
                return
            self._stop_deadline = time.monotonic() + STOP_TIMEOUT
            u = loop.stop_request(f"{why}: braking to rest before the process ends")
            self._stop_logged()  # (the INFO line below)
            self._command(u)
            log.info(
                f"{why}: braking the arm to rest within u_max (at most {STOP_TIMEOUT:g} s; "
                f"{why} again stops at once), then {loop.config.safe_torque} N m"
            )

    def _continue_stop(self, mono: float) -> None:
        """The loop thread: end the stop once at rest, past its deadline, or without
        measurements.
        """
        loop = self.loop
        if self.done:
            return
        if loop.braking and not loop.watchdog_tripped and mono < self._stop_deadline:
            return
        self._finish_stop()

    def _finish_stop(self) -> None:
        """The safe torque as the last command, acknowledged by the driver (a driver holds the
        last command it got), then the end.
        """
        if self._finished:
            return
        self._finished = True
        safe = self.loop.config.safe_torque if self.loop else 0.0
        try:
            self._flush_signals()  # every sample kept
        except Exception:  # noqa: BLE001 - the context may be gone
            pass
        acked = None
        if self.cmd_pub is not None and self.active:
            self._command(safe)
            try:
                from rclpy.duration import Duration

                # a driver that stopped sending measurements may be gone: wait less for it
                gone = (
                    self.loop is None
                    or self.loop.watchdog_tripped
                    or time.monotonic() - self._last_batch > 0.2  # (sim time: no watchdog)
                )
                wait = 0.5 if gone else ACK_TIMEOUT
                if self.cmd_pub.get_subscription_count() == 0:
                    acked = False  # nobody to hold it
                else:
                    acked = self.cmd_pub.wait_for_all_acked(Duration(seconds=wait))
            except Exception:  # noqa: BLE001 - the context may be gone
                acked = False
            self.active = False
        if acked is not None:
            rest = ""
            b = self.loop.brake if self.loop else None
            if b is not None and b.active:
                rest = (
                    "at rest, "
                    if b.at_rest and not b.gave_up
                    else "not at rest (braking timed out), "
                )
            self.get_logger().info(
                f"{self.stop_requested}: {rest}last command {safe} N m "
                + (
                    "acknowledged by the driver"
                    if acked
                    else "NOT acknowledged (no driver matched, or it is gone)"
                )
            )
        self.done = True

    def _stop_thread(self) -> None:
        if self._thread is not None:
            self._thread.stop()
            self._thread = None
        if self._taker is not None:
            self._taker.destroy()
            self._taker = None

    def _judge_trip(self, mono: float) -> None:
        if self._trip_log is None:
            return
        t0, message = self._trip_log
        src = self.source_lock.source if self.source_lock is not None else None
        if self._graphwatch.by_gid and src is not None:
            self._graphwatch.poll()
            if src not in self._graphwatch.gids:
                self.get_logger().info(
                    f"measurements ended: {self.source_lock.node_of(src)} left the graph; "
                    f"commanding {self.loop.config.safe_torque} N m"
                )
                self._trip_log = None
                return
        if mono - t0 >= 0.2:
            self.get_logger().error(message)
            self._trip_log = None

    def _status_line(self) -> None:
        """Every 5 s while running: what the loop did since the last line (INFO)."""
        if not self.active or self.loop is None or self.loop.last_valid_time is None:
            self._status = None
            return
        c, mono = self.loop.count, time.monotonic()
        now = (mono, c.steps, c.withheld, self._saturated)
        last, self._status = self._status, now
        if last is None:
            return
        span = mono - last[0]
        steps = c.steps - last[1]
        if span <= 0 or steps <= 0:
            return
        rate = 1.0 / self.loop.controller.dt
        hold = self._hold
        late = f", {100 * hold.fraction:.1f} % late or withheld" if hold is not None else ""
        state = self.loop.status(self._now())[1]
        sat = self._saturated - last[3]
        self.get_logger().info(
            f"status: {steps / span:.0f} steps/s of {rate:g} Hz{late} "
            f"({c.withheld - last[2]} withheld); at u_max {100 * sat / steps:.0f} % of the "
            f"steps; {state}"
        )

    def _publish_diagnostics(self) -> None:
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        st = DiagnosticStatus()
        st.name = f"{self.get_name()}: {self.LOOP_NAME}"
        st.hardware_id = "flexlink"
        if self.loop is None:
            level, message = (
                (2, f"not configured: {self.config_error}")
                if self.config_error
                else (1, "not configured")
            )
            values = []
        else:
            level, message = self.loop.status(self._now())
            if not self.active:
                level, message = 1, "inactive: commanding the safe torque"
            c = self.loop.count
            values = [KeyValue(key=k, value=v) for k, v in c.items()]
            values.append(KeyValue(key="last_command", value=f"{self.loop.last_command:.6g}"))
            m = self.loop.monitor
            if m is not None:
                values += [
                    KeyValue(key="monitor_disturbance", value=f"{m.d_hat:.4g}"),
                    KeyValue(key="monitor_residual", value=f"{m.residual:.4g}"),
                    KeyValue(key="monitor_peak_ratio", value=f"{m.peak_ratio:.3g}"),
                ]
            watch = self._watch.active
            values += [KeyValue(key=f"watch_{k}", value=v) for k, v in watch.items()]
            if watch and level == 0:  # no fault: what goes on is the status's message
                level, message = 1, next(iter(watch.values()))
        st.level = bytes([level])
        st.message = message
        st.values = values
        arr.status = [st]
        publish(self.diag_pub, arr, self.context)


@dataclass(frozen=True)
class Built:
    """What :meth:`FoSmcNode._build` makes of the parameters."""

    design: object  # the verified design (None: a law without one, excite)
    law: object  # the control law the SafeLoop runs
    reference: object  # the reference (None: on ~/reference or from goals)
    command_index: int  # the hub's place in the command array
    commands: int  # the command array's length
    arm: object = None  # the configuration (the consistency monitor's arm, the planner's)
    goal_mode: bool = False  # planned moves on ~/goal
    deflection: bool = False  # joints.tip_signal deflection
    planned_ref: bool = False  # reference.mode planned: the signals carry the planned tip

    @classmethod
    def of(cls, cfg, design, law, reference, *, goal_mode: bool = False) -> "Built":
        """The build of an arm's configuration ``cfg`` (a ControllerConfig).

        Parameters
        ----------
        cfg : ControllerConfig
            The arm's configuration (its joints, reference mode and tip signal are read).
        design, law, reference : object
            As the fields.
        goal_mode : bool
            Planned moves on ~/goal.
        """
        return cls(
            design,
            law,
            reference,
            cfg.joints.command_index,
            len(cfg.joints.command),
            arm=cfg,
            goal_mode=goal_mode,
            deflection=cfg.joints.tip_signal == "deflection",
            planned_ref=cfg.reference.mode == "planned",
        )


#: The longest controlled stop on a signal [s] before the safe torque regardless: the brake's
#: own limit (a payload arm's ringing takes about 3 s to brake) and a second.
STOP_TIMEOUT = 6.0
#: How long the last command waits for the driver's acknowledgement (reliable QoS) [s].
ACK_TIMEOUT = 3.0


def _gid(info) -> bytes | None:
    """The publisher GID of a message info (None where the middleware gives none)."""
    gid = info.get("publisher_gid")
    return bytes(gid["data"]) if gid else None


def main(args=None, node_class=None) -> int:
    """Run fo_smc (or ``node_class``) until shutdown; returns the exit code.

    Parameters
    ----------
    args : list of str, optional
        The ROS arguments; None for the process's.
    node_class : type, optional
        A subclass of FoSmcNode to run (the baseline and excite nodes).
    """
    cls = node_class or FoSmcNode
    name = cls.NODE_NAME

    def run() -> int:
        try:
            node = cls()
            ex = make_executor(node.params["executor"])
        except (FlexlinkError, ValueError) as exc:
            return fatal(name, f"refusing to start: {exc}")
        import signal

        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, lambda s, _f: node.request_stop(signal.Signals(s).name))
        try:
            # before the subscriptions exist: locking the memory takes half a second here, and
            # a plant publishing meanwhile would find a backlog at the first step
            apply_realtime(node, thread_only=True)  # SCHED_FIFO: the loop thread sets its own
            if node.params["autostart"]:
                if node.trigger_configure() != TransitionCallbackReturn.SUCCESS:
                    return fatal(name, f"refusing to start: {node.config_error}")
                node.trigger_activate()
            spin_node(node, ex)
        finally:
            try:  # the last command (the safe torque) first, so that the counts below include it
                with node._lock:
                    if node.stop_requested is None:
                        node.stop_requested = "stopping"
                    node._finish_stop()
            except Exception:  # noqa: BLE001 - the context may be gone after a signal
                pass
            node._stop_thread()
            c = node.loop.count if node.loop else None
            msg = (
                f"stopping after {c.steps} control steps, {sum(c.rejected.values())} measurements "
                f"rejected, {c.watchdog_trips} watchdog trips, {c.withheld} stale answers "
                f"withheld in {c.stalls} stalls"
                if c
                else "stopping"
            )
            print(f"[INFO] [{name}]: {msg}", file=sys.stderr, flush=True)
            print(
                f"[INFO] [{name}]: published "
                + " ".join(f"{k}={v}" for k, v in node.published.items()),
                file=sys.stderr,
                flush=True,
            )
            node._goals.shutdown()
            try:
                node.destroy_node()
            except Exception:  # noqa: BLE001 - the context may be gone after a signal
                pass
        return node.exit_code

    return run_main(run, args, signals=False)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

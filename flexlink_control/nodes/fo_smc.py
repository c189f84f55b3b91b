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

This module wires the node (its lifecycle, its topics, the law it builds); its parts are rooms
of their own, mixins of :class:`FoSmcNode` that the excite and baseline nodes share: the loop
thread's measurement path (:mod:`~flexlink_control.nodes.measurements`), the stop on a signal
(:mod:`~flexlink_control.nodes.signalstop`), the stop's lines, the status line and
``/diagnostics`` (:mod:`~flexlink_control.nodes.status`), parameters set while running
(:mod:`~flexlink_control.nodes.parameters`).
"""

from __future__ import annotations

import math
import sys
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Float64MultiArray, MultiArrayDimension

from flexlink_control.core.assembly import build_design, build_monitor, build_reference
from flexlink_control.core.assembly.adaptive import build_law
from flexlink_control.core.errors import FlexlinkError
from flexlink_control.core.guards.holding import CommandLog, HoldGuard
from flexlink_control.core.guards.loopwatch import LoopWatch
from flexlink_control.core.guards.safety import SafeLoop
from flexlink_control.core.guards.sourcelock import SourceLock
from flexlink_control.core.parameters.config import (
    ControllerConfig,
    RtConfig,
    monitor_config,
    safety_config,
)
from flexlink_control.core.parameters.schema import FO_SMC_PARAMS
from flexlink_control.core.telemetry import SignalBatcher
from flexlink_control.nodes.common import (
    GRANT_HINT,
    LOOP_QOS,
    MEASUREMENT_QOS,
    TELEMETRY_QOS,
    Built,
    apply_realtime,
    declare_schema,
    fatal,
    make_executor,
    publish,
    run_main,
    spin_node,
    why_failed,
)
from flexlink_control.nodes.goals import GoalPlanner, rate_words
from flexlink_control.nodes.graphwatch import GraphWatch
from flexlink_control.nodes.measurements import MeasurementPath
from flexlink_control.nodes.parameters import ParameterChanges
from flexlink_control.nodes.signalstop import ACK_TIMEOUT, STOP_TIMEOUT, SignalStop  # noqa: F401 (re-exported)
from flexlink_control.nodes.status import StatusReport
from flexlink_control.nodes.waitloop import LoopThread, Taker, thread_realtime

__all__ = ["FoSmcNode", "main", "SIGNAL_NAMES", "NODE_PARAMS"]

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

from flexlink_control.core.parameters.schema import FO_SMC_NODE_PARAMS as NODE_PARAMS  # noqa: E402


class FoSmcNode(MeasurementPath, SignalStop, StatusReport, ParameterChanges, LifecycleNode):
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
        self._t0_ns = self._trip_ns = None  # the first stamp; the watchdog's trip (wall clock)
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
        self._replan = None  # a re-planned move (reference.replan): its news said once
        p = self.params
        if p.get("reference.mode") == "planned" and (
            p.get("reference.replan") or not p.get("reference.plan_file")
        ):  # (goals, or a re-planned move's fits)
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
        ctrl = build_law(design, cfg)  # FO-SMC, or a re-planned move (reference.replan)
        if cfg.control.delay_periods < 0:
            # auto: a lockstep plant applies the answer within its period; a driver on the wall
            # clock from its next tick (control.delay_periods)
            ctrl.set_delay_periods(0 if self._sim_time else 1)
        goal_mode = cfg.reference.mode == "planned" and not cfg.reference.plan_file
        ref = None
        if cfg.reference.mode != "topic" and not goal_mode:
            # a law that carries its reference (a re-planned move's: the move under way)
            ref = getattr(ctrl, "reference", None) or build_reference(cfg, design)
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
        except Exception as exc:  # noqa: BLE001 - said with its reason, never "None"
            self.config_error = why_failed(exc)
            self.get_logger().error(f"configure failed: {self.config_error}")
            return TransitionCallbackReturn.FAILURE
        try:
            return self._configure_loop(p, ctrl, cfg, ncmd)
        except Exception as exc:  # noqa: BLE001 - said with its reason, never "None"
            self.config_error = why_failed(exc)
            self.get_logger().error(f"configure failed: {self.config_error}")
            self._stop_thread()
            return TransitionCallbackReturn.FAILURE

    def _configure_loop(self, p: dict, ctrl, cfg, ncmd: int) -> TransitionCallbackReturn:
        """The rest of configure, with the law built: the guarded loop, its topics, its thread."""
        self.config_error = None
        mcfg = monitor_config(p)
        monitor = build_monitor(self._arm, mcfg) if (mcfg and self._arm is not None) else None
        move = self.reference.envelope() if self.reference is not None else None
        self.loop = SafeLoop(ctrl, cfg, monitor, move, defer_feed=True)
        self._replan = self._goals.attach(ctrl, self._sim_time)  # its fits: the planner's
        self.source_lock = SourceLock(
            silence=p["safety.source_timeout"],
            source_node=p["measurement.source_node"],
            listen=p["measurement.listen_time"],
        )
        self._cmd.data = [0.0] * ncmd
        self._cmd_data = self._cmd.data  # the message's own array: a command is one item set
        self.hub, self.tip = p["joints.hub"], p["joints.tip"]
        self._pub_signals = p["publish_signals"]
        self._answer_newest = p["measurement.answer_newest_only"]
        self._u_sat = 0.999 * ctrl.u_max
        self._sig_listeners, self._sig_check = False, 0
        self._hold = None
        if not self._sim_time and p["safety.hold_window"] > 0:
            n, lim = max(1, int(round(p["safety.hold_window"] / ctrl.dt))), p["safety.hold_limit"]
            late = getattr(self.design, "late_periods", 1)  # (excite: no design, one period)
            self._hold = HoldGuard(n, ctrl.dt, limit=lim, warn=min(0.1, lim), late_periods=late)
        self._hold_warned = -math.inf
        self._cmd_log: CommandLog | None = None  # a stop's commands and their send times
        self._last_u, self._dt_ns = 0.0, int(round(ctrl.dt * 1e9))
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
        self._graphwatch.poll_if_changed(self._taker.get_publisher_count() if self._taker else 0)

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
            + f", {'/'.join(f'{r:.5f}' for r in d.rho_delays)} with the command "
            + f"{'/'.join(str(i + 1) for i in range(len(d.rho_delays)))} periods late"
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
            self._cmd_log = None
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
    # ------------------------------------------------------------------ loop
    def _command(self, u: float) -> None:
        if self.cmd_pub is None:
            return
        if self._cmd_log is not None or (self.loop.stopped is not None and not self._sim_time):
            self._log_sent(u)  # a stop's brake runs on the torques the send times say acted
        self._last_u = u
        self._cmd_data[self._cmd_index] = u
        if publish(self.cmd_pub, self._cmd, self.context):
            self.published["commands"] += 1

    def _on_reference(self, msg: Float64MultiArray) -> None:
        v = list(msg.data) + [0.0, 0.0, 0.0]
        if all(math.isfinite(x) for x in v[:3]):
            self._ref = (v[0], v[1], v[2])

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
            spin_node(node, ex, 0.25, wake_on_signal=True)  # (spins: the timers, a signal)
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

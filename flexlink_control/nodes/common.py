"""Helpers shared by the nodes: parameter declaration from a schema, QoS, spinning."""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from typing import Callable

import rclpy
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.executors import ExternalShutdownException
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from flexlink_control.core.errors import ConfigError, FlexlinkError
from flexlink_control.core.parameters.config import RtConfig
from flexlink_control.core.params import (
    ParamSpec,
    params_file_sections,
    section_matches,
    unknown_parameter,
)

__all__ = [
    "Built",
    "declare_schema",
    "check_overrides",
    "refuse_unknown_parameters",
    "LOOP_QOS",
    "MEASUREMENT_QOS",
    "TELEMETRY_QOS",
    "spin_node",
    "run_main",
    "make_executor",
    "why_failed",
]

#: QoS of the loop topics (measurements and commands): reliable, volatile,
#: keep last 100.  Reliable because best effort lost over half of the answers
#: on this machine (ros-notes); a history of 100 samples (0.1 s at 1 kHz)
#: lets a recorder that falls behind for a moment catch up without loss and
#: costs nothing while every reader keeps up.  Compatible with
#: ros2_control's joint_state_broadcaster and forward command controllers
#: (reliable, volatile).
LOOP_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=100,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

#: QoS of fo_smc's measurement subscription: as LOOP_QOS with a history of 1000 samples. The
#: observer needs every sample in order: a controller stalled for a moment (a loaded machine, a
#: second publisher on /joint_states doubling the traffic) catches up on its backlog instead of
#: dropping the oldest samples, which would put the observer out of step with the plant.
MEASUREMENT_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1000,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

#: QoS of the telemetry topics (ground truth, controller signals): nothing is
#: read from them in the loop, so a deep history (1 s at 1 kHz) protects
#: recordings.
TELEMETRY_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1000,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)


#: Parameters that rclpy itself declares on every node (not in a node's schema).
ROS_OWN_PARAMETERS = frozenset({"use_sim_time", "start_type_description_service"})

#: The command line the process was started with (``run_main`` records it): the nodes read
#: their ``--params-file`` arguments from it to refuse a file that has no section for them.
_CLI_ARGS: list[str] | None = None


def _is_ros_own(name: str) -> bool:
    return name in ROS_OWN_PARAMETERS or name.startswith("qos_overrides.")


def ros_params_files(args: list[str]) -> list[str]:
    """The ``--params-file`` arguments inside the ``--ros-args`` parts of a command line."""
    out, inside, it = [], False, iter(args)
    for a in it:
        if a == "--ros-args":
            inside = True
        elif a == "--":
            inside = False
        elif inside and a == "--params-file":
            f = next(it, None)
            if f is not None:
                out.append(f)
    return out


def check_overrides(node, schema: list[ParamSpec], args: list[str] | None = None) -> None:
    """Refuse what rclpy would silently ignore: a parameters file with no section for this node,
    and a parameter (from a file or ``-p``) that the node's schema does not know.

    rclpy drops overrides that a node never declares, so a typo such as
    ``safety.tip_limts`` would leave the limit at its default. Raises
    :class:`~flexlink_control.core.errors.ConfigError` naming the file's sections, or the unknown
    name and the closest known one (the offline tools' wording).

    Parameters
    ----------
    node : Node
        The node.
    schema : list of ParamSpec
        The node's parameters.
    args : list of str, optional
        The process's command line (default sys.argv).
    """
    fqn = node.get_fully_qualified_name()
    for f in ros_params_files(args if args is not None else (_CLI_ARGS or sys.argv)):
        sections = params_file_sections(f)
        if sections and not any(section_matches(k, fqn) for k in sections):
            raise ConfigError(
                f"parameters file {f} has no section for node {fqn!r} (sections: "
                f"{', '.join(sections)}): it is meant for another node"
            )
    known = {s.name for s in schema}
    # rclpy keeps every override given for this node here (files and -p), declared or not
    for name in sorted(getattr(node, "_parameter_overrides", {})):
        if name not in known and not _is_ros_own(name):
            raise unknown_parameter(name, known)


def refuse_unknown_parameters(node, schema: list[ParamSpec]) -> None:
    """At run time, a set-parameters request for a name outside the schema fails with the
    same message as at start-up (the node is made with ``allow_undeclared_parameters`` so that
    the request reaches this check instead of rclpy's bare "undeclared parameter").

    Parameters
    ----------
    node : Node
        The node.
    schema : list of ParamSpec
        The node's parameters.
    """
    from rcl_interfaces.msg import SetParametersResult

    known = {s.name for s in schema}

    def check(params) -> SetParametersResult:
        for prm in params:
            if prm.name not in known and not _is_ros_own(prm.name):
                exc = unknown_parameter(prm.name, known)
                return SetParametersResult(successful=False, reason=f"rejected: {exc}")
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(check)


def declare_schema(node, schema: list[ParamSpec]) -> dict:
    """Declare every parameter of ``schema``; returns the flat {name: value} dict.

    Declared with dynamic typing so that ``duration:=20`` (an integer) for a
    double is accepted; the value is then checked and converted by the
    schema (:func:`flexlink_control.core.params.coerce`), which raises a
    :class:`~flexlink_control.core.errors.ConfigError` naming the parameter.
    Unknown names and a parameters file for another node are refused first
    (:func:`check_overrides`), and at run time too (:func:`refuse_unknown_parameters`).

    Parameters
    ----------
    node : Node
        The node.
    schema : list of ParamSpec
        The node's parameters.
    """
    from flexlink_control.core.params import coerce

    check_overrides(node, schema)
    refuse_unknown_parameters(node, schema)

    out = {}
    for s in schema:
        desc = ParameterDescriptor(
            description=f"{s.description}" + (f" [{s.unit}]" if s.unit else ""),
            read_only=s.read_only,
            dynamic_typing=True,
        )
        p = node.declare_parameter(s.name, s.default, desc)
        v = p.value
        if v is not None and not isinstance(v, (str, bool, int, float)):
            v = list(v)
        out[s.name] = coerce(s, s.default if v is None else v)
    return out


def spin_node(node, executor, period: float = 0.05, *, wake_on_signal: bool = False) -> None:
    """``spin_once`` loop: exits on SIGINT/SIGTERM (``EventsExecutor.spin()`` does not).

    Parameters
    ----------
    node : Node
        The node.
    executor : Executor
        The executor it spins on.
    period : float
        The longest wait of one spin [s].
    wake_on_signal : bool
        A signal ends the spin's wait at once (:class:`SignalWake`), so that the node's own
        Python signal handler runs then, not at the end of the wait: ``period`` may then be
        long (every spin costs the executor's rebuild of its wait set). The EventsExecutor
        serves no guard condition: with it the waits last at most 0.05 s.
    """
    executor.add_node(node)
    wake = None
    if wake_on_signal:
        from rclpy.executors import Executor

        if isinstance(executor, Executor):
            wake = SignalWake(node)
        else:  # the EventsExecutor (a compiled class) serves no guard condition
            period = min(period, 0.05)
    try:
        while rclpy.ok(context=node.context) and not getattr(node, "done", False):
            executor.spin_once(timeout_sec=period)
    finally:
        if wake is not None:
            wake.close()


class SignalWake:
    """Python runs a signal's handler only when the main thread runs Python again, and an
    executor's wait is in C: without help a Ctrl-C is handled only when the wait ends (a spin's
    timeout, the next timer). The interpreter's C-level handler writes the signal to a wakeup
    file descriptor at once (``signal.set_wakeup_fd``); a thread reading it triggers a guard
    condition of ``node``, which ends the executor's wait, and the handler runs.

    Parameters
    ----------
    node : Node
        The node (its guard condition is waited for by the executor that spins it).
    """

    def __init__(self, node) -> None:
        import os
        import signal
        import threading

        self._r, self._w = os.pipe()
        os.set_blocking(self._w, False)
        self._old = signal.set_wakeup_fd(self._w, warn_on_full_buffer=False)
        self._node = node
        self._gc = node.create_guard_condition(_woken)
        self._thread = threading.Thread(target=self._relay, name="signal wake", daemon=True)
        self._thread.start()

    def _relay(self) -> None:
        import os

        while True:
            try:
                if not os.read(self._r, 64):
                    return
                self._gc.trigger()
            except Exception:  # noqa: BLE001 - closed, or the context gone after a signal
                return

    def close(self) -> None:
        """The wakeup descriptor as it was; the thread ends."""
        import os
        import signal

        signal.set_wakeup_fd(self._old)
        os.close(self._w)  # the reader's os.read returns b"": its thread ends
        self._thread.join(1.0)
        os.close(self._r)
        try:
            self._node.destroy_guard_condition(self._gc)
        except Exception:  # noqa: BLE001 - the context may be gone after a signal
            pass


def _woken() -> None:
    """The signal wake's guard condition: nothing to do (the wait has ended)."""


def run_main(make_and_run: Callable[[], int], args=None, *, signals: bool = True) -> int:
    """rclpy.init, run, and shut down cleanly on Ctrl-C, SIGTERM and fatal errors.

    Parameters
    ----------
    make_and_run : callable
        Makes the node and runs it; returns the exit code.
    args : list of str, optional
        The ROS arguments; None for the process's.
    signals : bool
        rclpy's own SIGINT/SIGTERM handlers (they shut the context down at once); False: the
        node installs its own (fo_smc brakes to rest first, with the middleware still up).
    """
    global _CLI_ARGS
    _CLI_ARGS = list(args) if args is not None else list(sys.argv)
    if signals:
        rclpy.init(args=args)
    else:
        from rclpy.signals import SignalHandlerOptions

        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    code = 0
    try:
        code = make_and_run() or 0
    except (KeyboardInterrupt, ExternalShutdownException):
        code = 0
    except Exception:  # noqa: BLE001
        # A publish or wait racing a SIGINT/SIGTERM raises rclpy's RCLError on the
        # invalidated context: that is a clean stop, anything else is not.
        if rclpy.ok():
            raise
        code = 0
    finally:
        if rclpy.ok():
            rclpy.shutdown()
    return code


def publish(pub, msg, context) -> bool:
    """Publish; False if the publish failed because a signal is shutting the context down.

    rclpy's signal handler invalidates the middleware before the context reports that it is no
    longer ok, so a publish can fail with RCLError while ``rclpy.ok()`` is still True (seen in
    CI: "cannot publish data" at SIGTERM). The failure path waits up to 0.5 s for the context to
    stop; a failure without a shutdown is raised.
    """
    try:
        pub.publish(msg)
        return True
    except Exception:  # noqa: BLE001 - rclpy's RCLError has no public base class
        deadline = time.monotonic() + 0.5
        while rclpy.ok(context=context) and time.monotonic() < deadline:
            time.sleep(0.01)
        if rclpy.ok(context=context):
            raise
        return False


def fatal(node_name: str, message: str) -> int:
    print(f"[FATAL] [{node_name}]: {message}", file=sys.stderr, flush=True)
    return 1


def make_executor(kind: str, context=None):
    """'events' (rclpy.experimental.EventsExecutor) or 'single' (SingleThreadedExecutor).

    Parameters
    ----------
    kind : str
        events or single.
    context : Context, optional
        The rclpy context (default: the global one).
    """
    from flexlink_control.core.errors import FlexlinkError

    if kind == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor(context=context)
    if kind == "single":
        from rclpy.executors import SingleThreadedExecutor

        return SingleThreadedExecutor(context=context)
    raise FlexlinkError(f"executor must be 'events' or 'single'; got {kind!r}")


def apply_realtime(node, wall_clock: bool | None = None, *, thread_only: bool = False) -> None:
    """The ``rt.*`` parameters of a node applied to its process, with one INFO line (and one
    WARNING line naming how to grant what the process may not do).

    Real-time scheduling and memory locking only for a loop on the wall clock: a node that
    follows /clock (``use_sim_time``, a lockstep simulation) runs as fast as its peer answers,
    and two such processes at SCHED_FIFO would take both cores from everything else, the
    middleware's own discovery threads included.

    SCHED_FIFO and the CPUs are the calling thread's only (the middleware's threads, started
    with the node, stay at normal priority); ``thread_only``: neither here, the node's loop
    thread sets them for itself (:func:`flexlink_control.nodes.waitloop.thread_realtime`).
    """
    rt = RtConfig.from_params(node.params)
    if wall_clock is None:
        wall_clock = not node.get_parameter("use_sim_time").value
    done = realtime_setup(
        node.get_logger(),
        priority=rt.priority if (wall_clock and not thread_only) else 0,
        cpus=(list(rt.cpus) or None) if not thread_only else None,
        gc_mode=rt.gc,
        lock_memory=rt.lock_memory and wall_clock,
    )
    if not wall_clock and (rt.priority or rt.lock_memory):
        done.append("no SCHED_FIFO and no memory locking: the loop follows simulated time")
    if done:
        node.get_logger().info("real-time setup: " + ", ".join(done))


#: How to grant the real-time privileges, in the words of ros2_control's real-time guide.
GRANT_HINT = (
    "grant them with limits for your group in /etc/security/limits.conf ('@realtime - rtprio "
    "98' and '@realtime - memlock unlimited', add yourself to the group, log in again) or the "
    "capabilities (setcap cap_sys_nice,cap_ipc_lock+ep on the interpreter); rt.priority: 0 and "
    "rt.lock_memory: false silence this"
)


def _mlockall() -> None:
    import ctypes
    import ctypes.util

    libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
    MCL_CURRENT, MCL_FUTURE = 1, 2
    if libc.mlockall(MCL_CURRENT | MCL_FUTURE) != 0:
        import os

        err = ctypes.get_errno()
        raise OSError(err, os.strerror(err))


def realtime_setup(
    logger,
    *,
    priority: int = 0,
    cpus: list[int] | None = None,
    gc_mode: str = "freeze",
    lock_memory: bool = False,
) -> list[str]:
    """Process-level real-time measures for a loop node; returns what was applied.

    * ``gc_mode``: 'freeze' moves every object alive after start-up out of the
      cyclic collector's reach and disables automatic collection (the loop
      allocates only short-lived, acyclic objects; measured effect in
      docs/performance.md); 'default' leaves the collector alone.
    * ``priority`` > 0: SCHED_FIFO at that priority.
    * ``lock_memory``: mlockall(MCL_CURRENT | MCL_FUTURE).
    * ``cpus``: pin the process to these CPUs.

    What the process lacks the privilege for is reported in one warning line that says how to
    grant it; the node runs on with normal scheduling.
    """
    import gc
    import os

    done, refused = [], []
    if gc_mode == "freeze":
        gc.collect()
        gc.freeze()
        gc.disable()
        done.append("gc frozen and disabled")
    elif gc_mode != "default":
        raise ValueError(f"gc must be 'freeze' or 'default'; got {gc_mode!r}")
    if priority > 0:
        try:
            # this thread only: the middleware's threads at SCHED_FIFO starved every other
            # process on a 2-core machine (a 1 kHz relay beside the loop kept 13 % of its
            # messages); ros2_control raises only its control thread
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
            done.append(f"SCHED_FIFO {priority} (the loop thread only)")
        except (PermissionError, OSError) as exc:
            refused.append(f"SCHED_FIFO priority {priority} ({exc.strerror or exc})")
    if lock_memory:
        try:
            _mlockall()
            done.append("memory locked")
        except OSError as exc:
            refused.append(f"memory locking ({exc.strerror or exc})")
    if refused:
        logger.warning(
            "real time: no "
            + " and no ".join(refused)
            + "; running with normal scheduling; "
            + GRANT_HINT
        )
    if cpus:
        try:
            os.sched_setaffinity(0, {int(c) for c in cpus})
            done.append(f"loop thread on CPUs {sorted(cpus)}")
        except OSError as exc:
            logger.warning(f"cannot pin to CPUs {cpus}: {exc}")
    return done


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


def why_failed(exc: BaseException) -> str:
    """A failure's one line: a bad input's own words, anything else (a bug) with its type.

    Parameters
    ----------
    exc : BaseException
        What was raised.
    """
    if isinstance(exc, (FlexlinkError, ValueError)) and str(exc):
        return str(exc)
    return f"{type(exc).__name__}: {exc} (a bug: please report it with the log above)"

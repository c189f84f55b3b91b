"""plant_sim: the embedded plant simulator node.

Publishes ``/joint_states`` (sensor_msgs/JointState; names ``joints.hub``,
``joints.tip``; position = [theta_c, theta_t] rad; effort = [the hub torque averaged over the
period that ended at this measurement, 0] N m, as a driver reports its measured effort) at
``rate_hz``, takes the hub command from ``command_topic`` (default
``/effort_controller/commands``; std_msgs/Float64MultiArray, one element: a torque, or volts
with actuator.type dc_motor) and publishes its ground truth on ``~/ground_truth`` while a
subscriber is matched (std_msgs/Float64MultiArray, ``telemetry_batch`` samples a message in the
layout of :mod:`flexlink_control.core.telemetry`: the stamp, then theta, tip_deflection,
theta_c, theta_t, p_1..p_n in rad or m).

``~/beam`` (:mod:`flexlink_sim.beam_markers`, every ``beam_rate_hz``, stamped like the
measurement it shows): the deflected link, its tip and the reference tip.

Timing modes:

* ``realtime``: wall clock; the latest command is held, as a hardware
  amplifier does; a tick whose measurement has not been answered yet counts
  as a late command.
* ``lockstep``: publishes ``/clock``; step k+1 is integrated only after the
  command answering measurement k has arrived.  Deterministic, and as fast
  as the loop can go.

At exit it logs (and with ``stats_file`` writes as JSON) the loop
statistics: measurement rate, late commands, command latency.
"""

from __future__ import annotations

import json
import math
import sys
import time

import numpy as np
import rclpy
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from flexlink_control.core.errors import FlexlinkError
from flexlink_control.core.parameters.config import TimingFaults
from flexlink_control.core.parameters.schema import PLANT_PARAMS
from flexlink_control.core.telemetry import SignalBatcher
from flexlink_control.nodes.common import (
    LOOP_QOS,
    TELEMETRY_QOS,
    apply_realtime,
    declare_schema,
    fatal,
    make_executor,
    publish,
    run_main,
)
from flexlink_control.nodes.waitloop import Taker
from flexlink_control.sim.loader import build_plant
from flexlink_control.sim.plant import CommandChannel, whole_periods
from flexlink_sim.beam_markers import BeamMarkers

__all__ = ["PlantSimNode", "main"]

from flexlink_control.core.parameters.schema import PLANT_NODE_PARAMS as NODE_PARAMS  # noqa: E402

#: A run without an end keeps its timing statistics over the last this many ticks (10 min at
#: 1 kHz, 9.6 MB).
TIMING_TICKS = 600_000


class PlantSimNode(Node):
    """plant_sim: the simulated arm behind /joint_states and the effort command topic.

    Parameters
    ----------
    kwargs : dict
        Passed to rclpy's Node (a context, parameter overrides).
    """

    def __init__(self, **kwargs) -> None:
        # undeclared names reach the schema check (refused there, with a suggestion)
        super().__init__("plant_sim", allow_undeclared_parameters=True, **kwargs)
        self.params = declare_schema(self, PLANT_PARAMS + NODE_PARAMS)
        self.plant = build_plant(self.params)  # node-only parameters are set aside there
        self.timing = self.params["timing"]
        if self.timing not in ("realtime", "lockstep"):
            raise FlexlinkError(f"timing must be 'realtime' or 'lockstep'; got {self.timing!r}")
        self.dt = self.plant.dt
        self._channel = self._fault_channel()
        self.dt_ns = int(round(self.dt * 1e9))
        self.duration = self.params["duration"]
        self.max_steps = int(round(self.duration / self.dt)) if self.duration > 0 else None
        self.js_pub = self.create_publisher(JointState, "/joint_states", LOOP_QOS)
        self.gt_pub = self.create_publisher(Float64MultiArray, "~/ground_truth", TELEMETRY_QOS)
        self.clock_pub = (
            self.create_publisher(Clock, "/clock", 10) if self.timing == "lockstep" else None
        )
        topic = self.params["command_topic"]
        try:
            # the commands are taken by the loop's own wait set (waitloop), not the executor
            self.cmd_sub = Taker(self, Float64MultiArray, topic, LOOP_QOS)
        except Exception as exc:  # noqa: BLE001 - rclpy's name exceptions have no common base
            raise FlexlinkError(
                f"parameter command_topic = {topic!r} is not a valid topic name "
                f"({type(exc).__name__})"
            ) from None
        self._js = JointState()
        self._js.name = [self.params["joints.hub"], self.params["joints.tip"]]
        n = self.plant.modal.nmodes
        self._gt = SignalBatcher(
            ["theta", "tip_deflection", "theta_c", "theta_t"] + [f"p_{i + 1}" for i in range(n)],
            self.params["telemetry_batch"],
            Float64MultiArray,
            MultiArrayDimension,
        )
        self._clock_msg = Clock()
        self.u_cmd = 0.0
        self.k = 0  # index of the last measurement published
        self.answered = True
        self.commands = 0
        self._tick_commands = 0  # commands received since the last tick
        self.burst_ticks = 0  # ticks at which 3 or more commands had arrived (a burst)
        self.max_commands_per_tick = 0
        self.late = 0
        self.rejected_commands = 0
        self.clamped_commands = 0
        self.command_timeout = self.params["command_timeout"]
        self.command_timing = self.params["command_timing"]
        self._u_tick = 0.0  # next_tick: the command latched at the last tick, acting until next
        self._last_cmd_wall: float | None = None
        self.timeouts = 0  # episodes: the command went stale and zero torque was applied
        self.timed_out_ticks = 0
        self._timed_out = False
        # timing statistics over the whole run, or over the last TIMING_TICKS of a run without
        # an end (said in the stats: "timing_ticks")
        cap = self.max_steps + 2 if self.max_steps else TIMING_TICKS
        self._lat = np.full(cap, np.nan)
        self._pub_wall = 0.0
        self._t0_ns: int | None = None  # realtime: the ROS time of tick 0
        self._arrivals: list[tuple[float, float]] = []  # (fraction of the period, command)
        self._pub_times = np.full(cap, np.nan)
        self._keep_traj = bool(self.params["trajectory_file"])
        #: theta, tip, torque, hub (the truth's, noise-free)
        self._traj = np.full((cap if self._keep_traj else 0, 4), np.nan)
        self.done = False
        self.before_loop = None  # called in the loop's thread as the run starts (main)
        self._listeners = {"gt": True, "beam": True}
        self._listen_check = 0
        self._setup_beam()

    def _fault_channel(self):
        """faults.* in lockstep: the command channel of the offline loop (late and lost commands
        through a CommandChannel with the plant's delay in whole periods), so a lockstep run with
        faults reproduces ``Setup.run`` with the same parameters.
        """
        f = TimingFaults.from_params(self.params)
        if not f.active:
            return None
        if self.timing == "realtime":
            raise FlexlinkError(
                "faults.* are simulated in lockstep and offline; a realtime run has real ones "
                "(set them to 0, or timing: lockstep)"
            )
        if f.stall_period and f.stall_duration:
            raise FlexlinkError(
                "faults.stall_* model the controller (offline only); stop fo_smc itself for a "
                "real stall (bench/bench_stress.py)"
            )
        return CommandChannel(whole_periods(self.plant.delay), f)

    # ------------------------------------------------------------------
    def _setup_beam(self) -> None:
        rate = self.params["beam_rate_hz"]
        self.beam_every = max(1, int(round(1.0 / (rate * self.dt)))) if rate > 0 else 0
        self.beam = (
            BeamMarkers(
                self,
                self.plant.modal,
                points=self.params["beam_points"],
                frame=self.params["frame_id"],
                reference_topic=self.params["beam_reference_topic"],
            )
            if self.beam_every
            else None
        )
        if self.beam is not None:  # its reference subscribed while ~/beam has a subscriber
            self.create_timer(0.2, self.beam.watch)

    # ------------------------------------------------------------------
    def _on_command(self, msg: Float64MultiArray) -> None:
        now = time.perf_counter()
        d = msg.data
        if len(d) < 1 or not math.isfinite(d[0]):
            self.rejected_commands += 1
            return
        u = float(d[0])
        if abs(u) > self.plant.u_max:
            self.clamped_commands += 1
        self.u_cmd = u
        self.commands += 1
        self._tick_commands += 1
        self._last_cmd_wall = now
        if self.timing == "realtime" and self.command_timing == "arrival":
            # acts from its arrival on (exact ZOH split of the period)
            self._arrivals.append(((now - self._pub_wall) / self.dt, u))
        if self._timed_out:
            self._timed_out = False
            self.get_logger().info("commands are back: applying them again")
        if not self.answered:
            self.answered = True
            self._lat[self.k % self._lat.size] = now - self._pub_wall

    def _stamp(self):
        """Lockstep: k h. Realtime: the tick's scheduled instant on the ROS clock (the run's
        start plus k h), which is the time the simulated physics has reached; the instant of
        the publish call would add its jitter (about 0.1 ms) to every stamp, and a controller
        that follows a moving reference by the stamps would see that jitter as a reference
        error.
        """
        t_ns = self.k * self.dt_ns
        if self.timing == "lockstep":
            return t_ns // 1_000_000_000, t_ns % 1_000_000_000
        if self._t0_ns is None:
            self._t0_ns = self.get_clock().now().nanoseconds - t_ns
        now = self._t0_ns + t_ns
        return now // 1_000_000_000, now % 1_000_000_000

    def publish_measurement(self) -> None:
        """Measurement first (it starts the controller's work), then ground truth and /clock."""
        sec, nsec = self._stamp()
        yc, yt = self.plant.published(*self.plant.measure())  # tip_signal: theta_t or alpha
        js = self._js
        js.header.stamp.sec = sec
        js.header.stamp.nanosec = nsec
        js.position = [yc, yt]
        js.effort = [self.plant.torque, 0.0]
        self.answered = False
        self._pub_wall = time.perf_counter()
        i = self.k % self._pub_times.size
        self._pub_times[i] = self._pub_wall
        self._lat[i] = np.nan  # until its command comes (a ring's slot held an older tick's)
        publish(self.js_pub, js, self.context)
        self._listen_check -= 1
        if self._listen_check <= 0:  # telemetry only while someone subscribes (asked at 10 Hz)
            self._listen_check = 100
            self._listeners["gt"] = self.gt_pub.get_subscription_count() > 0
            if self.beam_every:
                self._listeners["beam"] = self.beam.pub.get_subscription_count() > 0
        beam = self.beam_every and self.k % self.beam_every == 0 and self._listeners["beam"]
        if not (self._keep_traj or self._listeners["gt"] or beam):
            if self.clock_pub is not None:
                self._publish_clock(sec, nsec)
            return  # nobody needs the truth this tick
        tr = self.plant.truth()
        if self._keep_traj:
            if self.k >= self._traj.shape[0]:  # a run without an end: the trajectory grows
                self._traj = np.vstack([self._traj, np.full_like(self._traj, np.nan)])
            self._traj[self.k, 0] = tr.theta
            self._traj[self.k, 1] = tr.theta_t
            self._traj[self.k, 3] = tr.theta_c
        if self._listeners["gt"]:
            row = [tr.theta, tr.tip_deflection, tr.theta_c, tr.theta_t] + tr.p.tolist()
            if self._gt.add(sec, nsec, row):
                self.flush_ground_truth()
        if self.clock_pub is not None:
            self._publish_clock(sec, nsec)
        if beam:
            self.beam.publish(js.header.stamp, tr)

    def flush_ground_truth(self) -> None:
        """Publish the ground truth collected so far (a full batch, or the rest at the end)."""
        m = self._gt.message()
        if m is not None:
            publish(self.gt_pub, m, self.context)

    def _publish_clock(self, sec: int, nsec: int) -> None:
        self._clock_msg.clock.sec = sec
        self._clock_msg.clock.nanosec = nsec
        publish(self.clock_pub, self._clock_msg, self.context)

    def _torque(self) -> float:
        """The held command, or zero once it is older than ``command_timeout`` (a safe driver)."""
        if self.command_timeout <= 0.0 or self._last_cmd_wall is None:
            return self.u_cmd
        if time.perf_counter() - self._last_cmd_wall <= self.command_timeout:
            return self.u_cmd
        if not self._timed_out:
            self._timed_out = True
            self.timeouts += 1
            self.get_logger().warning(
                f"no command for more than {self.command_timeout:g} s: applying zero torque until "
                "commands return"
            )
        self.timed_out_ticks += 1
        return 0.0

    def advance(self) -> None:
        """Integrate the period that ends now.

        Realtime, ``command_timing: next_tick``: the command latched at the period's start (the
        latest received by then) acts over the whole period, and the latest received by now is
        latched for the next one, as a ros2_control driver writes the latest command at each
        tick. ``arrival``: each command acts from the moment it arrived (one that came after the
        period ended acts in the next one from its start). A timed-out command is zero.
        Lockstep: the command answering this period's measurement, held (or after the plant's
        ``delay``).
        """
        u = self._torque()  # also detects (and logs) the command timeout
        if self._tick_commands >= 3:
            self.burst_ticks += 1
        self.max_commands_per_tick = max(self.max_commands_per_tick, self._tick_commands)
        self._tick_commands = 0
        if self.timing == "realtime" and self.command_timing == "next_tick":
            self.plant.hold(self._u_tick)
            self._u_tick = u
        elif self.timing == "realtime":
            if self._timed_out:
                self.plant.advance([(0.0, 0.0)])
            else:
                self.plant.advance([(min(f, 1.0), v) for f, v in self._arrivals])
            self._arrivals.clear()
        elif self._channel is not None:  # lockstep with faults: through the channel
            self._channel.send(self.k, u)
            self.plant.hold(self._channel.at_tick(self.k))
        else:
            self.plant.step(u)
        if self._keep_traj and self.k < self._traj.shape[0]:
            self._traj[self.k, 2] = self.plant.torque
        self.k += 1

    # ------------------------------------------------------------------
    def wait_for_peers(self, executor, required: bool) -> None:
        """Wait for the controller (and recorders) to connect, then let discovery settle.

        Parameters
        ----------
        executor : Executor
            The executor spun while waiting.
        required : bool
            Fail (lockstep) rather than start without a controller.
        """
        wait = self.params["wait_for_controller"]
        if wait <= 0.0:
            return
        deadline = time.monotonic() + wait
        need = max(1, self.params["min_subscribers"])
        while rclpy.ok(context=self.context) and (
            self.js_pub.get_subscription_count() < need or self.cmd_sub.get_publisher_count() < 1
        ):
            executor.spin_once(timeout_sec=0.05)
            if self.beam is not None:
                self.beam.watch()  # (a viewer of ~/beam waiting with the controller)
            if time.monotonic() > deadline:
                if required:
                    raise FlexlinkError(
                        "lockstep: no controller connected to /joint_states and "
                        f"{self.params['command_topic']}"
                    )
                self.get_logger().warning(f"no controller after {wait} s; starting anyway")
                return
        if self.beam is not None:
            self.beam.watch()
        t_end = time.monotonic() + 0.3  # let discovery settle on both sides
        while rclpy.ok(context=self.context) and time.monotonic() < t_end:
            executor.spin_once(timeout_sec=0.05)

    def _start_loop(self, executor) -> None:
        """The run starts: the executor (parameter services, the graph) moves to a thread of
        its own at normal priority, and ``before_loop`` (the real-time setup of this, the loop's
        thread) runs; the loop itself waits on the commands' own wait set.
        """
        import threading

        def spin() -> None:
            import os

            try:
                os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
            except (AttributeError, OSError):
                pass
            try:
                while rclpy.ok(context=self.context) and not self._loop_over:
                    executor.spin_once(timeout_sec=0.05)
            except Exception:  # noqa: BLE001 - the context shut down by a signal
                pass

        self._loop_over = False
        self._spinner = threading.Thread(target=spin, name="plant_sim executor", daemon=True)
        self._spinner.start()
        if self.before_loop is not None:
            self.before_loop()

    def stop_loop(self) -> None:
        """End the executor's thread (the run is over)."""
        self._loop_over = True
        sp = getattr(self, "_spinner", None)
        if sp is not None:
            sp.join(1.0)

    def _say_running(self) -> None:
        end = "until stopped" if self.max_steps is None else f"for {self.max_steps * self.dt:g} s"
        self.get_logger().info(
            f"running {self.timing} at {1.0 / self.dt:g} Hz {end}: "
            f"{self.js_pub.get_subscription_count()} subscriber(s) on /joint_states"
        )

    def run_realtime(self, executor) -> None:
        """Publish at the period on the wall clock until the run's end or shutdown.

        Parameters
        ----------
        executor : Executor
            The executor spun between periods.
        """
        dt = self.dt
        self.wait_for_peers(executor, required=False)
        self._start_loop(executor)
        self._say_running()
        self.publish_measurement()
        t_next = time.perf_counter() + dt
        wait, on_command, ok = self.cmd_sub.wait, self._on_command, self.context.ok
        while ok():
            rem = t_next - time.perf_counter()
            if rem > 0.0:
                for m, _ in wait(int(rem * 1e9)):
                    on_command(m)
                continue
            if not self.answered:
                for m, _ in wait(0):  # a command already queued is on time
                    on_command(m)
                if not self.answered:
                    self.late += 1
            self.advance()
            if self.max_steps is not None and self.k > self.max_steps:
                self.k -= 1
                break
            self.publish_measurement()
            t_next += dt
            if time.perf_counter() - t_next > 0.1:  # fell far behind: resynchronise
                t_next = time.perf_counter() + dt
                # the stamps stay the physics' time (tick 0 plus k h): the simulated arm did not
                # move while this process was stalled

    def run_lockstep(self, executor) -> None:
        """Advance a period per command answering the last measurement until the end.

        Parameters
        ----------
        executor : Executor
            The executor spun while waiting for the commands.
        """
        self.wait_for_peers(executor, required=True)
        self._start_loop(executor)
        self._say_running()
        timeout = self.params["lockstep_timeout"]
        self.publish_measurement()
        while rclpy.ok(context=self.context):
            t_wait = t_sent = time.monotonic()
            while not self.answered and rclpy.ok(context=self.context):
                for m, _ in self.cmd_sub.wait(50_000_000):
                    self._on_command(m)
                if not self.answered and time.monotonic() - t_sent > 0.5:
                    # same stamp: a controller that stepped on it answers without stepping; one
                    # that did not answer yet (it listens for other sources first) takes it now
                    if not publish(self.js_pub, self._js, self.context):
                        return  # a signal is shutting the node down
                    t_sent = time.monotonic()
                if time.monotonic() - t_wait > timeout:
                    raise FlexlinkError(
                        f"lockstep: no command answered measurement {self.k} within {timeout} s"
                    )
            self.advance()
            if self.max_steps is not None and self.k > self.max_steps:
                self.k -= 1
                break
            self.publish_measurement()

    def latency_arrays(self) -> dict:
        """Per-sample publish times and command latencies [s] of the samples so far."""
        return {
            "publish_time": self._ordered(self._pub_times),
            "latency": self._ordered(self._lat),
        }

    def _ordered(self, ring: np.ndarray) -> np.ndarray:
        """The samples of a timing ring so far, oldest first."""
        n = self.k + 1
        if n <= ring.size:
            return ring[:n]
        return np.roll(ring, -(n % ring.size))

    def stats(self) -> dict:
        """The run's counts and timing, for stats_file."""
        pt = self._ordered(self._pub_times)
        timing_ticks = int(pt.size)
        pt = pt[np.isfinite(pt)]
        per = np.diff(pt)
        lat = self._ordered(self._lat)
        lat = lat[np.isfinite(lat)]

        def pct(a, q):
            return float(np.percentile(a, q)) if a.size else None

        return {
            "timing": self.timing,
            "measurements": int(self.k + 1),
            "timing_ticks": timing_ticks,  # the rate, period and latency are over these (the last)
            "commands": int(self.commands),
            "late_commands": int(self.late),
            "late_fraction": float(self.late / max(self.k, 1)),
            "burst_ticks": int(self.burst_ticks),
            "max_commands_per_tick": int(self.max_commands_per_tick),
            "rejected_commands": int(self.rejected_commands),
            "clamped_commands": int(self.clamped_commands),
            "command_timeouts": int(self.timeouts),
            "timed_out_ticks": int(self.timed_out_ticks),
            "wall_seconds": float(pt[-1] - pt[0]) if pt.size > 1 else 0.0,
            "simulated_seconds": float(self.k * self.dt),
            "measurement_rate_hz": float((pt.size - 1) / (pt[-1] - pt[0]))
            if pt.size > 1
            else None,
            "period_median_us": float(np.median(per) * 1e6) if per.size else None,
            "period_jitter_std_us": float(np.std(per) * 1e6) if per.size else None,
            "period_max_us": float(np.max(per) * 1e6) if per.size else None,
            "latency_p50_us": (pct(lat, 50) or 0) * 1e6 if lat.size else None,
            "latency_p99_us": (pct(lat, 99) or 0) * 1e6 if lat.size else None,
            "latency_max_us": float(np.max(lat)) * 1e6 if lat.size else None,
            "command_timing": self.command_timing if self.timing == "realtime" else None,
            # realtime: the command delay in periods from the measurement to its answer's arrival
            # (with next_tick it acts from the next tick, one period after the measurement)
            "command_delay_periods": {
                f"p{q}": float(np.percentile(lat, q) / self.dt) for q in (10, 50, 90, 99)
            }
            if lat.size
            else None,
            "beams_published": self.beam.published if self.beam is not None else 0,
            "final_state": self.plant.x.tolist(),
        }


def main(args=None) -> int:
    """Run plant_sim until the run's end or shutdown; returns the exit code.

    Parameters
    ----------
    args : list of str, optional
        The ROS arguments; None for the process's.
    """

    def run() -> int:
        try:
            node = PlantSimNode()
            ex = make_executor(node.params["executor"])
        except (FlexlinkError, ValueError) as exc:
            return fatal("plant_sim", f"refusing to start: {exc}")
        ex.add_node(node)
        code = 0
        # as the run starts (peers connected): SCHED_FIFO for this, the loop's thread only
        node.before_loop = lambda: apply_realtime(node, wall_clock=node.timing == "realtime")
        try:
            if node.timing == "realtime":
                node.run_realtime(ex)
            else:
                node.run_lockstep(ex)
        except FlexlinkError as exc:
            code = fatal("plant_sim", str(exc))
        finally:
            node.stop_loop()
            try:
                node.flush_ground_truth()  # every sample kept
            except Exception:  # noqa: BLE001 - the context may be gone after a signal
                pass
            st = node.stats()
            line = (
                f"{st['measurements']} measurements, {st['commands']} commands, "
                f"{st['late_commands']} late, "
                f"rate {st['measurement_rate_hz'] or 0:.1f} Hz, latency p50 "
                f"{st['latency_p50_us'] or 0:.0f} us p99 {st['latency_p99_us'] or 0:.0f} us"
            )
            if st["timing_ticks"] < st["measurements"]:
                line += f" (rate and latency over the last {st['timing_ticks']} ticks)"
            if rclpy.ok(context=node.context):
                node.get_logger().info(line)
            else:  # stopped by a signal: /rosout is gone with the context
                print(f"[INFO] [plant_sim]: {line}", file=sys.stderr, flush=True)
            if node.params["trajectory_file"]:
                n = min(node.k + 1, node._traj.shape[0])
                tj = node._traj[:n]
                np.savez(
                    node.params["trajectory_file"],
                    t=np.arange(n) * node.dt,
                    theta=tj[:, 0],
                    tip_true=tj[:, 1],
                    torque=tj[:, 2],
                    hub_true=tj[:, 3],
                )
            if node.params["latency_file"]:
                np.savez(node.params["latency_file"], **node.latency_arrays())
            if node.params["stats_file"]:
                with open(node.params["stats_file"], "w") as f:
                    json.dump(st, f, indent=2)
            node.destroy_node()
        return code

    return run_main(run, args)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

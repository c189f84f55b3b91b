"""A scripted driver for fo_smc's node tests: it publishes measurements as a
joint_state_broadcaster does and records the commands and /diagnostics."""

from __future__ import annotations

import math
import time

from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from rosutil import CONFIG, Probe, Proc, node_cmd

CTRL = "flexlink_control.nodes.fo_smc"
PLANT = "flexlink_sim.node"


def restarted_plant(env, log, stats, *, subscribers: int = 1) -> Proc:
    """A new plant_sim (a restarted driver) that starts once fo_smc's command publisher and
    ``subscribers`` subscribers of /joint_states are matched, runs 6 s and writes its statistics
    to ``stats``: judged by its own final state, not by a fixed wait (a command subscription
    matched late took more than 3 s once in CI). The step settles in 1.1 s once commands reach it.
    """
    over = {"stats_file": stats, "duration": 6.0, "wait_for_controller": 60.0}
    if subscribers != 1:
        over["min_subscribers"] = subscribers
    return Proc(node_cmd(PLANT, CONFIG / "plant_sim.yaml", overrides=over), env, log)


class Driver(Probe):
    """Publishes measurements like a joint_state_broadcaster; records commands and diagnostics."""

    def __init__(self, dom, names=("hub", "tip")):
        super().__init__(
            dom,
            {
                "cmd": (Float64MultiArray, "/effort_controller/commands"),
                "diag": (DiagnosticArray, "/diagnostics"),
            },
        )
        from flexlink_control.nodes.common import LOOP_QOS

        self.pub = self.node.create_publisher(JointState, "/joint_states", LOOP_QOS)
        self.names = list(names)
        self.k = 0

    def wait_connected(self, timeout=60):
        assert self.spin_until(
            lambda: (
                self.pub.get_subscription_count() > 0
                and self.node.count_publishers("/effort_controller/commands") > 0
            ),
            timeout,
        )
        self.spin_until(lambda: False, 0.3)

    def send(self, pos, names=None, stamp_k=None):
        m = JointState()
        k = self.k if stamp_k is None else stamp_k
        m.header.stamp.sec, m.header.stamp.nanosec = divmod(k * 1_000_000, 1_000_000_000)
        m.name = list(names or self.names)
        m.position = [float(x) for x in pos]
        self.pub.publish(m)
        if stamp_k is None:
            self.k += 1

    def stream(self, n, pos=(0.4, 0.4), period=1e-3):
        t_next = time.perf_counter()
        for _ in range(n):
            self.send(pos)
            t_next += period
            while time.perf_counter() < t_next:
                self.ex.spin_once(timeout_sec=max(0.0, t_next - time.perf_counter()))

    def last_diag(self):
        return self.msgs["diag"][-1].status[0] if self.msgs["diag"] else None

    def diag_values(self):
        st = self.last_diag()
        return {kv.key: kv.value for kv in st.values}

    def call(self, srv_type, name, req, timeout=10):
        cli = self.node.create_client(srv_type, name)
        assert cli.wait_for_service(timeout_sec=timeout), name
        # wait_for_service sees the server's request reader; the server's response writer may not
        # have matched our response reader yet, and a response sent then is lost (rmw_fastrtps#390;
        # seen once here under load). Let discovery settle, and re-send once if no answer comes.
        self.spin_until(lambda: False, 0.5)
        for _ in range(2):
            fut = cli.call_async(req)
            if self.spin_until(fut.done, timeout / 2):
                return fut.result()
        raise AssertionError(f"{name}: no response in {timeout} s (two requests)")

    def set_param(self, name, value):
        v = ParameterValue()
        if isinstance(value, float):
            v.type, v.double_value = ParameterType.PARAMETER_DOUBLE, value
        elif isinstance(value, list):
            v.type, v.double_array_value = ParameterType.PARAMETER_DOUBLE_ARRAY, value
        req = SetParameters.Request(parameters=[ParameterMsg(name=name, value=v)])
        return self.call(SetParameters, "/fo_smc/set_parameters", req).results[0]


def expected_commands(n, y):
    """The offline law from a fresh start on n identical measurements (regulation to pi/4)."""
    from flexlink_control.sim.loader import Setup

    ctrl = Setup.from_files(CONFIG / "fo_smc.yaml").controller
    return [ctrl.step(y[0], y[1], math.pi / 4).u_applied for _ in range(n)]


#: A scripted driver streams measurements that do not answer the commands: it is not an arm,
#: and the consistency monitor would (rightly) stop the loop after its 0.1 s of arming. Its
#: tests count commands from its first measurement on: no listening before the first lock (it
#: is the only publisher of /joint_states there).
SCRIPTED = {
    "monitor.enabled": "false",
    "measurement.listen_time": 0.0,
    "measurement.source_node": "''",  # the scripted driver is /probe, not plant_sim
    # every command is compared with the offline law: none withheld when this Python driver's
    # messages bunch up (test_stall_answers_only_the_newest tests the rule)
    "measurement.answer_newest_only": "false",
    # its stamps advance 1 ms a message whatever the wall clock does (this Python driver runs
    # slower than 1 kHz at times): the hold check compares the stamps with the wall clock
    "safety.hold_window": 0.0,
}

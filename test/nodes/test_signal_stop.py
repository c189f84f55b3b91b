"""The stop on a signal's end rule (``SignalStop._continue_stop``), without ROS: a gap in the
measurements while braking is waited through, measurements gone for GAP_WAIT, the brake at rest
or the deadline end it. Through the nodes: bench/bench_ctrl_c.py (a relay stalled 0.1 s while
braking: 6 of 6 at rest, 0 of 4 when the watchdog's first trip ended the stop)."""

from __future__ import annotations

from types import SimpleNamespace

from flexlink_control.nodes.signalstop import GAP_WAIT, SignalStop


def _stop(braking: bool, tripped: bool, last_batch: float) -> tuple[SignalStop, list]:
    s = object.__new__(SignalStop)  # the mixin's rule alone: the node's attributes set here
    ended = []
    s.loop = SimpleNamespace(braking=braking, watchdog_tripped=tripped)
    s.done = False
    s._stop_deadline = 10.0
    s._last_batch = last_batch
    s._finish_stop = lambda: ended.append(True)
    return s, ended


def test_a_gap_while_braking_is_waited_through():
    s, ended = _stop(braking=True, tripped=True, last_batch=1.0)
    s._continue_stop(1.0 + 0.5 * GAP_WAIT)  # the watchdog tripped: a stalled driver
    assert not ended
    s._continue_stop(1.0 + 1.01 * GAP_WAIT)  # gone for GAP_WAIT: the driver may be gone
    assert ended


def test_the_stop_ends_at_rest_or_at_its_deadline():
    s, ended = _stop(braking=True, tripped=False, last_batch=1.0)
    s._continue_stop(1.001)
    assert not ended
    s._continue_stop(10.0)  # the deadline
    assert ended
    s, ended = _stop(braking=False, tripped=False, last_batch=1.0)  # at rest
    s._continue_stop(1.001)
    assert ended


def _spin_until_signal(wake: bool) -> float:
    """Seconds from a SIGINT (sent 0.2 s into a spin whose waits last 3 s, no timers) to the
    spin's end, the handler setting ``done`` as fo_smc's does."""
    import os
    import signal
    import threading
    import time

    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from flexlink_control.nodes.common import spin_node

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("signal_wake_probe", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    sent = []

    def handler(_s, _f):
        node.done = True

    old = signal.signal(signal.SIGINT, handler)

    def kill():
        time.sleep(0.2)
        sent.append(time.monotonic())
        os.kill(os.getpid(), signal.SIGINT)

    try:
        node.done = False
        threading.Thread(target=kill, daemon=True).start()
        spin_node(node, ex, 3.0, wake_on_signal=wake)
        return time.monotonic() - sent[0]
    finally:
        signal.signal(signal.SIGINT, old)
        ex.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=ctx)


def test_a_signal_ends_the_spins_wait_at_once():
    # without the wake the handler runs only when the 3 s wait ends (fo_smc's brake on Ctrl-C
    # started up to a spin's period late); with it, at once
    assert _spin_until_signal(wake=True) < 0.5
    assert _spin_until_signal(wake=False) > 2.0

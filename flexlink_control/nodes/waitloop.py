"""The loop's own wait set: one subscription taken off the executor, for the per-sample path.

rclpy's executors rebuild their wait set from every entity of the node (timers, services,
parameter and lifecycle services, guard conditions) and wrap each message in a task and a
handler: on a slow machine that machinery cost fo_smc about half of its time per sample
(docs/performance.md, "The loop's cost per sample"). :class:`Taker` keeps one rclpy wait set
(made once) holding the loop's subscription and a guard condition that wakes it, and takes every
waiting message with ``take_message`` (the executors' own call); the executor still serves the
node's services, timers and other subscriptions, in another thread or between the loop's waits.

``take_message`` returns the message info with ``publisher_gid`` (the source lock's identity)
whatever executor serves the rest of the node.
"""

from __future__ import annotations

import os
import threading
import time
from typing import Any, Callable

from rclpy.guard_condition import GuardCondition
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

__all__ = ["Taker", "TakerSet", "LoopThread", "thread_realtime"]


class Taker:
    """One subscription of ``node`` served by its own wait set instead of the executor.

    Parameters
    ----------
    node : Node
        The node; the subscription is created on it (it appears in the ROS graph as the node's)
        and then removed from the node's list, so that no executor takes its messages.
    msg_type : type
        The message type.
    topic : str
        The topic.
    qos : QoSProfile
        The subscription's QoS.
    limit : int
        Take at most this many messages per wait (a bound on the batch).
    """

    def __init__(self, node, msg_type, topic: str, qos, *, limit: int = 1000) -> None:
        self.node = node
        self.msg_type = msg_type
        self.sub = node.create_subscription(msg_type, topic, _never_called, qos)
        _off_executor(node, self.sub)  # taken here
        self.limit = limit
        self._guard = GuardCondition(None, None, node.context)
        with node.context.handle:
            self._ws = _rclpy.WaitSet(1, 1, 0, 0, 0, 0, node.context.handle)
        self.closed = False

    @property
    def topic_name(self) -> str:
        """The subscription's topic."""
        return self.sub.topic_name

    def get_publisher_count(self) -> int:
        """Publishers matched with the subscription (cheap: no graph query)."""
        return self.sub.get_publisher_count()

    def wake(self) -> None:
        """Make a :meth:`wait` in progress return at once (from another thread)."""
        self._guard.trigger()

    def wait(self, timeout_ns: int) -> list[tuple[Any, dict]]:
        """Wait up to ``timeout_ns`` for messages; returns every (message, info) waiting then,
        oldest first ([] on a timeout or a wake-up). Raises rclpy's errors when the context is
        shut down.

        Parameters
        ----------
        timeout_ns : int
            The longest wait [ns] (0: take what is there).
        """
        ws, h = self._ws, self.sub.handle
        ws.clear_entities()
        with h, self._guard.handle:
            ws.add_subscription(h)
            ws.add_guard_condition(self._guard.handle)
            ws.wait(timeout_ns)
            if not ws.is_ready("subscription", 0):
                return []
            take, mt, out = h.take_message, self.msg_type, []
            while len(out) < self.limit:
                got = take(mt, False)
                if got is None:
                    break
                out.append(got)
            return out

    def take_now(self) -> list[tuple[Any, dict]]:
        """Every message waiting now, without waiting."""
        return self.wait(0)

    def destroy(self) -> None:
        """Destroy the subscription and the guard condition."""
        if self.closed:
            return
        self.closed = True
        for obj in (self.sub, self._guard):
            try:
                obj.destroy()
            except Exception:  # noqa: BLE001 - the context may be gone after a signal
                pass


def _off_executor(node, sub) -> None:
    """Take ``sub`` off the node's executor: the executor neither waits on it nor takes from it.
    Its QoS event handlers go too (as destroy_subscription does): Fast DDS wakes them with every
    message, and the executor would spin on each.
    """
    node._subscriptions.remove(sub)
    waitables = node._Node__waitables
    for eh in sub.event_handlers:
        if eh in waitables:
            waitables.remove(eh)
    node._wake_executor()


class TakerSet:
    """Several subscriptions of ``node`` in one wait set of their own, taken raw (serialized CDR)
    with their message info (``publication_sequence_number``, ``publisher_gid``): the recorder's
    loop (``flexlink record``), which stores what it takes without deserialising it.

    Parameters
    ----------
    node : Node
        The node the subscriptions are made on.
    limit : int
        Take at most this many messages per subscription and wait.
    """

    def __init__(self, node, *, limit: int = 1000) -> None:
        self.node = node
        self.limit = limit
        self.subs: list = []
        self._guard = GuardCondition(None, None, node.context)
        self._ws = None

    def add(self, msg_type, topic: str, qos, *, raw: bool = True) -> int:
        """Subscribe ``topic``; returns its index in what :meth:`wait` returns.

        Parameters
        ----------
        msg_type : type
            The message type.
        topic : str
            The topic.
        qos : QoSProfile
            The subscription's QoS.
        raw : bool
            Take the serialized CDR (True) or the deserialized message.
        """
        sub = self.node.create_subscription(msg_type, topic, _never_called, qos, raw=raw)
        _off_executor(self.node, sub)
        self.subs.append(sub)
        self._ws = None  # made again with the new size
        return len(self.subs) - 1

    def wake(self) -> None:
        """Make a :meth:`wait` in progress return at once."""
        self._guard.trigger()

    def wait(self, timeout_ns: int) -> list[tuple[int, Any, dict]]:
        """Wait up to ``timeout_ns``; returns every (index, message, info) waiting then.

        Parameters
        ----------
        timeout_ns : int
            The longest wait [ns] (0: take what is there).
        """
        if not self.subs:
            return []
        ctx = self.node.context
        if self._ws is None:
            with ctx.handle:
                self._ws = _rclpy.WaitSet(len(self.subs), 1, 0, 0, 0, 0, ctx.handle)
        ws = self._ws
        ws.clear_entities()
        out = []
        with self._guard.handle:
            for sub in self.subs:
                with sub.handle:
                    ws.add_subscription(sub.handle)
            ws.add_guard_condition(self._guard.handle)
            ws.wait(timeout_ns)
        for i, sub in enumerate(self.subs):
            if not ws.is_ready("subscription", i):
                continue
            with sub.handle:
                take, mt, raw = sub.handle.take_message, sub.msg_type, sub.raw
                for _ in range(self.limit):
                    got = take(mt, raw)
                    if got is None:
                        break
                    out.append((i, got[0], got[1]))
        return out

    def destroy(self) -> None:
        """Destroy the subscriptions and the guard condition."""
        for obj in (*self.subs, self._guard):
            try:
                obj.destroy()
            except Exception:  # noqa: BLE001 - the context may be gone after a signal
                pass
        self.subs = []


def _never_called(msg) -> None:  # pragma: no cover - the subscription is off the executor
    raise AssertionError("the loop's subscription is taken by its own wait set")


def thread_realtime(priority: int = 0, cpus: list[int] | None = None) -> list[str]:
    """SCHED_FIFO ``priority`` (> 0) and the CPU affinity ``cpus`` for the calling thread only;
    returns what was applied, raises OSError for what the process may not do.

    Linux scheduling attributes are per thread: the middleware's threads and the executor's stay
    at normal priority (as ros2_control raises only its control thread), so a process beside the
    loop is not starved.

    Parameters
    ----------
    priority : int
        SCHED_FIFO priority (0: unchanged).
    cpus : list of int, optional
        The CPUs to pin this thread to.
    """
    done = []
    if priority > 0:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        done.append(f"SCHED_FIFO {priority} (the loop thread only)")
    if cpus:
        os.sched_setaffinity(0, {int(c) for c in cpus})
        done.append(f"loop thread on CPUs {sorted(cpus)}")
    return done


def _name_native_thread(name: str) -> None:
    """The thread's name as the kernel shows it (``top -H``, ``/proc/PID/task/TID/comm``; at
    most 15 bytes): Linux only, silently nothing elsewhere.
    """
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(15, ctypes.c_char_p(name.encode()[:15]), 0, 0, 0)  # PR_SET_NAME
    except (OSError, AttributeError):
        pass


class LoopThread:
    """The per-sample loop in a thread of its own: ``on_batch(batch, now)`` for every batch the
    :class:`Taker` returns, ``on_idle(now)`` after a wait that returned nothing and at least
    every ``idle_period`` while messages arrive (the watchdog's check: the messages may all be
    invalid). ``now`` is ``time.monotonic()``, read once per wait.

    Parameters
    ----------
    taker : Taker
        The loop's subscription.
    on_batch : callable
        Called with the list of (message, info) taken and the monotonic time [s].
    on_idle : callable
        Called with the monotonic time [s] when a wait timed out or was woken, and at least
        every ``idle_period``.
    idle_period : float
        The longest wait [s].
    setup : callable, optional
        Called first in the thread (its real-time setup); returns lines to log.
    on_error : callable, optional
        Called with an exception that ends the loop while the context is still valid.
    name : str
        The thread's name.
    """

    def __init__(
        self,
        taker: Taker,
        on_batch: Callable[[list, float], None],
        on_idle: Callable[[float], None],
        idle_period: float,
        *,
        setup: Callable[[], None] | None = None,
        on_error: Callable[[BaseException], None] | None = None,
        name: str = "control loop",
    ) -> None:
        self.taker = taker
        self.on_batch = on_batch
        self.on_idle = on_idle
        self.timeout_ns = max(int(idle_period * 1e9), 100_000)
        self.setup = setup
        self.on_error = on_error
        self._stop = False
        self.error: BaseException | None = None
        self.native_id: int | None = None
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)

    def start(self) -> None:
        """Start the thread."""
        self._thread.start()

    def stop(self, timeout: float = 2.0) -> None:
        """End the loop (from another thread) and wait for it.

        Parameters
        ----------
        timeout : float
            The longest wait for the thread [s].
        """
        self._stop = True
        try:
            self.taker.wake()
        except Exception:  # noqa: BLE001 - the context may be gone after a signal
            pass
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(timeout)

    @property
    def alive(self) -> bool:
        """Whether the thread runs."""
        return self._thread.is_alive()

    def _run(self) -> None:
        self.native_id = threading.get_native_id()
        _name_native_thread(self._thread.name)
        wait, on_batch, on_idle, tmo = (
            self.taker.wait,
            self.on_batch,
            self.on_idle,
            self.timeout_ns,
        )
        period = tmo * 1e-9
        clock = time.monotonic
        last_idle = clock()
        try:
            if self.setup is not None:
                self.setup()
            while not self._stop:
                batch = wait(tmo)
                if self._stop:
                    break
                now = clock()  # the one clock read of the batch
                if batch:
                    on_batch(batch, now)
                    if now - last_idle < period:
                        continue
                last_idle = now
                on_idle(now)
        except BaseException as exc:  # noqa: BLE001 - reported to the node, not lost
            self.error = exc
            if self.on_error is not None and not self._stop:
                self.on_error(exc)

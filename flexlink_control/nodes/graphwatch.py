"""What the ROS graph says about the publishers of /joint_states, for fo_smc's source lock.

The graph is eventually consistent: a publisher's data can flow before the graph names it. The
node asks the graph (a query costs the process about a millisecond of CPU and holds the
interpreter meanwhile) when the number of matched publishers changed and every second (the node's
0.1 s timer), once for every publisher a message came from that the last poll did not see, and at
most every 50 ms of wall time while the first lock waits for a publisher to appear. Every tenth
poll also runs the node's check for another commander of the joints.
"""

from __future__ import annotations

import time
from typing import Callable

__all__ = ["GraphWatch"]


class GraphWatch:
    """The publishers of /joint_states the graph names, handed to the node's source lock.

    Parameters
    ----------
    node : rclpy.node.Node
        The node whose graph is asked.
    lock : callable
        Returns the node's :class:`~flexlink_control.core.guards.sourcelock.SourceLock` (None
        before it is configured).
    every_tenth : callable
        Called on every tenth poll (the node's check for another commander).
    log : logger
        The node's logger.
    """

    TOPIC = "/joint_states"
    #: The least wall time between two polls while the first lock waits [s].
    SOON = 0.05

    def __init__(self, node, lock: Callable, every_tenth: Callable[[], None], log) -> None:
        self._node = node
        self._lock = lock
        self._every_tenth = every_tenth
        self._log = log
        self.by_gid = True  # the loop's own wait set takes the message info (publisher GID)
        self.gids: set = set()
        self.polls = 0
        self._polled_for: set = set()
        self._waited_for: set = set()  # publishers waited for (said once each)
        self._last_soon = 0.0
        self._last_count = -1

    def poll(self) -> None:
        """Ask the graph now: the publishers with their nodes' names, to the source lock."""
        self.polls += 1
        if self.polls % 10 == 1:
            self._every_tenth()
        lock = self._lock()
        if lock is None or not self.by_gid:
            return
        pubs = {}
        for info in self._node.get_publishers_info_by_topic(self.TOPIC):
            ns = info.node_namespace.rstrip("/")
            known = "_UNKNOWN_" not in info.node_name  # the middleware has not said yet
            pubs[bytes(info.endpoint_gid)] = f"{ns}/{info.node_name}" if known else None
        self.gids = set(pubs)
        lock.set_publishers(pubs)

    def poll_if_changed(self, matched: int) -> None:
        """The 0.1 s timer: a poll when the matched publishers' number changed, or every second.

        Parameters
        ----------
        matched : int
            The publishers of /joint_states matched now.
        """
        self.polls += 1
        if matched != self._last_count or self.polls % 10 == 1:
            self._last_count = matched
            self.polls -= 1  # poll counts it
            self.poll()

    def saw(self, src: bytes | None) -> None:
        """A message from ``src``: a poll, once per publisher, if the last poll did not see it.

        Parameters
        ----------
        src : bytes or None
            The publisher's GID.
        """
        if src is not None and src not in self.gids and src not in self._polled_for:
            self._polled_for.add(src)
            self.poll()

    def poll_soon(self) -> None:
        """A poll at most every :attr:`SOON` of wall time (from the loop's thread)."""
        now = time.monotonic()
        if now - self._last_soon > self.SOON:
            self._last_soon = now
            self.poll()

    def wait_for(self, src: bytes | None, why: str) -> None:
        """A measurement from a publisher the graph does not name yet, before any lock: said once
        per publisher, and a poll soon (the 0.1 s timer runs on the node's clock, which stands
        still in lockstep while the measurement is unanswered).

        Parameters
        ----------
        src : bytes or None
            The publisher's GID.
        why : str
            The source lock's words.
        """
        if src not in self._waited_for:
            self._waited_for.add(src)
            self._log.info(f"measurements: {why}; waiting for it before the first lock")
        self.poll_soon()

"""Which publisher of the measurement topic is the arm's sensor, free of ROS.

:class:`SourceLock` does not guess: with a named driver node only that node's publisher; with
none, only a publisher that is the one possible source in the graph (other drivers' joints on a
shared /joint_states are ignored). A second source while locked is a fault (a controlled stop,
:meth:`~flexlink_control.core.guards.safety.SafeLoop.fault`); a silent source's lock moves only to
a publisher of the named node, or to the only sender left.
"""

from __future__ import annotations

import math
import re

from flexlink_control.core.errors import ConfigError

__all__ = ["SourceLock", "short_id"]

_NODE_NAME = re.compile(r"/?([A-Za-z_][A-Za-z0-9_]*/)*[A-Za-z_][A-Za-z0-9_]*")


class SourceLock:
    """Which publisher of the measurement topic is the arm's sensor (module docstring).

    Sources are compared by an opaque identity (the publisher GID; ``None`` means "unknown"
    and is treated as one source). :meth:`set_publishers` gives the graph: every publisher of
    the topic by identity, with its node's fully qualified name.

    With a named node the lock goes to a publisher of that node only, and moves only to
    another publisher of it after the locked one fell silent (a restarted driver); other
    nodes' messages with the joints are ignored (and reported). With none named, the first
    lock needs the sender to be the only publisher of the topic that may carry the joints
    (publishers seen sending other joints only do not count): a stale simulator and the real
    driver side by side are refused until one is gone or named. Once locked, another sender
    of the joints is a fault, unless the locked one has been silent and the new one is the
    only sender heard since.

    Parameters
    ----------
    silence : float
        After this long [s] without a message a locked source counts as silent
        (fo_smc: ``safety.source_timeout``).
    source_node : str
        The node whose publisher the lock may go to (``name`` or ``/namespace/name``;
        fo_smc: ``measurement.source_node``); empty for none named.
    listen : float
        With none named, how long [s, wall clock] to listen for other senders before the first
        lock (fo_smc: ``measurement.listen_time``; default ``silence``).
    """

    ACCEPT, IGNORE, FOREIGN = "accept", "ignore", "foreign"
    #: before a first lock with no node named: listening for ``silence`` seconds (wall clock)
    #: for other senders of the joints, which the graph may not show yet
    LISTEN = "listen"
    #: refused before a lock: several possible sources, or a sender not yet in the graph
    AMBIGUOUS, WAIT = "ambiguous", "wait"
    #: another node's joints while the named node is locked: ignored, reported
    OTHER_NODE = "other_node"

    def __init__(self, silence: float, source_node: str = "", listen: float | None = None) -> None:
        self.silence = silence
        self.listen = silence if listen is None else listen
        self.source_node = source_node.strip()
        if self.source_node and not _NODE_NAME.fullmatch(self.source_node):
            raise ConfigError(
                f"measurement.source_node {source_node!r} is not a node name (name or "
                "/namespace/name: letters, digits, underscores)"
            )
        self.publishers: dict = {}
        self._names: dict = {}  # every publisher's node as the graph last named it
        self.others: set = set()  # publishers seen sending other joints only
        self.heard: dict = {}  # identity -> last time it sent the joints
        self.source: bytes | None = None
        self.locked = False
        self.last_heard = -math.inf
        self.moves = 0
        self.message = ""
        self._listen_from: float | None = None
        #: publishers the subscription is matched with (the middleware's count, which runs
        #: ahead of the graph's names); None: not known
        self.matched: int | None = None

    def set_publishers(self, publishers: dict) -> None:
        """The graph: ``{identity: '/namespace/name'}`` of every publisher of the topic (None for
        a publisher whose node the middleware has not named yet).

        Parameters
        ----------
        publishers : dict
            Identity to node name of every publisher of the topic.
        """
        self.publishers = dict(publishers)
        self._names.update({g: n for g, n in publishers.items() if n})

    def node_of(self, source) -> str:
        """The node of a publisher, as the graph names it (or named it while it was there).

        Parameters
        ----------
        source : bytes or None
            A publisher's identity.
        """
        return (
            self.publishers.get(source) or self._names.get(source) or ("a node not yet identified")
        )

    def matches(self, fqn: str | None) -> bool:
        """Whether the node ``fqn`` (``/ns/name``) is the named source node.

        Parameters
        ----------
        fqn : str or None
            A node's fully qualified name.
        """
        if fqn is None:
            return False
        want = self.source_node
        return fqn == want if want.startswith("/") else fqn.rsplit("/", 1)[-1] == want

    def candidates(self) -> list:
        """The graph's publishers of /joint_states not known to send something else."""
        return [g for g in self.publishers if g not in self.others]

    def _first_lock(self, source: bytes | None, now: float, wall: float) -> str:
        """The verdict on a message before any lock: the graph is eventually consistent (a
        publisher's data can flow before the graph names it), so the first lock also needs a
        while of listening with no other sender of the joints heard, whatever the graph says.
        """
        if self._listen_from is None:
            self._listen_from = wall
        if wall - self._listen_from < self.listen:
            self.message = "listening for other sources before the first lock"
            return self.LISTEN
        other = [g for g, t in self.heard.items() if g != source and now - t <= self.silence]
        if other:
            names = sorted({self.node_of(g) for g in other} | {self.node_of(source)})
            self.message = (
                f"{len(other) + 1} sources send the joints on /joint_states ("
                + ", ".join(names)
                + "): refusing to guess; stop the stale one or name the arm's driver with "
                "measurement.source_node"
            )
            return self.AMBIGUOUS
        cands = self.candidates()
        if source not in self.publishers and source is not None:
            self.message = f"publisher {short_id(source)} is not in the graph yet"
            return self.WAIT
        if self.matched is not None and self.matched > len(self.publishers):
            # another driver is matched but neither heard nor in the graph yet (it may be the
            # arm's, the one heard a stale simulator's)
            self.message = (
                f"{self.matched} publishers of /joint_states matched, the graph shows "
                f"{len(self.publishers)} yet"
            )
            return self.WAIT
        if source is None or cands == [source]:
            return self._lock(source, now)
        names = sorted(self.node_of(g) for g in cands)
        self.message = (
            f"{len(cands)} publishers of /joint_states may send the joints ("
            + ", ".join(names)
            + "): refusing to guess; stop the stale one or name the arm's driver with "
            "measurement.source_node"
        )
        return self.AMBIGUOUS

    def classify(
        self, source: bytes | None, carries_joints: bool, now: float, wall: float | None = None
    ) -> str:
        """One message's verdict; :attr:`message` says why for the refusals. ``now`` is the
        node's clock, ``wall`` a monotonic wall clock (default ``now``; they differ on
        simulated time, which stands still while a lockstep peer waits for an answer).

        Parameters
        ----------
        source : bytes or None
            The message's publisher identity (None: unknown).
        carries_joints : bool
            Whether the message carries the arm's joints.
        now : float
            The node's clock [s].
        wall : float, optional
            A monotonic wall clock [s] (default now).
        """
        wall = now if wall is None else wall
        if self.locked and source == self.source:
            self.last_heard = now
            return self.ACCEPT
        if not carries_joints:
            if source not in self.heard:
                self.others.add(source)
            return self.IGNORE
        self.others.discard(source)
        self.heard[source] = now
        if self.source_node:
            return self._named(source, now)
        if not self.locked:
            return self._first_lock(source, now, wall)
        if now - self.last_heard > self.silence:
            recent = [g for g, t in self.heard.items() if now - t <= self.silence]
            if recent == [source]:
                self.moves += 1
                return self._lock(source, now)
        self.message = (
            f"a second source of the joints: {self.node_of(source)} (publisher "
            f"{short_id(source)}) beside {self.node_of(self.source)} (publisher "
            f"{short_id(self.source)})"
        )
        return self.FOREIGN

    def _named(self, source, now: float) -> str:
        fqn = self.publishers.get(source)
        if fqn is None:
            self.message = f"publisher {short_id(source)} is not in the graph yet"
            # while the named node's publisher drives the arm, a sender not yet identified is
            # ignored; before, nothing is driven until it is identified
            return self.OTHER_NODE if self.locked else self.WAIT
        if not self.matches(fqn):
            self.message = (
                f"{fqn} sends the joints on /joint_states; ignored (the arm's driver is "
                f"{self.source_node})"
            )
            return self.OTHER_NODE
        if not self.locked or now - self.last_heard > self.silence:
            if self.locked:
                self.moves += 1
            return self._lock(source, now)
        self.message = f"two publishers of {fqn} send the joints at once"
        return self.FOREIGN

    def _lock(self, source, now: float) -> str:
        self.source, self.locked, self.last_heard = source, True, now
        return self.ACCEPT

    def reset(self) -> None:
        """Forget the lock and every source heard."""
        self.source, self.locked, self.last_heard = None, False, -math.inf
        self.heard.clear()
        self._listen_from = None


def short_id(source: bytes | None) -> str:
    """A publisher GID in hex (all of it: two processes' publishers differ in the prefix, two
    publishers of one process in the suffix).

    Parameters
    ----------
    source : bytes or None
        The publisher's GID (None: not known).
    """
    return "unknown" if source is None else source.hex()

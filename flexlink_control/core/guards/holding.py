"""Whether a real-time loop is being held: the share of its answers that came too late.

The designs are verified with the command one period late and more (``Design.rho_delays``: the
``late_periods`` the design is stable with): an answer later than that, or one withheld after a
stall (the driver then holds an older command for several periods), drives the arm in a way no
check covered. :class:`HoldGuard` counts both over a sliding window of samples; the node warns
beyond ``warn`` and makes a controlled stop beyond ``limit`` (docs/safety.md, "A loop that is not
held").
"""

from __future__ import annotations

import math
from collections import deque

__all__ = ["CommandLog", "HoldGuard", "allowed_periods", "periods_words"]


def periods_words(n: int) -> str:
    """'one period', 'two periods', ... (the hold's words).

    Parameters
    ----------
    n : int
        Periods.
    """
    words = {1: "one period", 2: "two periods", 3: "three periods"}
    return words.get(n, f"{n} periods")


def allowed_periods(late_periods: int) -> int:
    """The lateness :class:`HoldGuard` allows for a design stable with the command up to
    ``late_periods`` periods late (``Design.late_periods``): one period less, so that an answer
    allowed acts no later than the design is verified for, whatever the driver's phase; but one
    period at least (an answer within a period of the one in time may act a period later than
    it at the worst phase: that ambiguity is accepted for a design verified one period late).

    Parameters
    ----------
    late_periods : int
        The most periods the command may act late, the design stable with every delay up to it.
    """
    return max(1, int(late_periods) - 1)


class HoldGuard:
    """The late and withheld answers of the last ``window`` measurements that stepped the law.

    An answer counts when its measurement's age at the answer exceeds ``periods`` periods beyond
    the smallest age seen over the last two blocks of ``window`` samples (the transport's own
    latency and any fixed offset between the driver's stamps and this clock are not lateness):
    the answer in time acts one period late, one a period later than that may act two periods
    late, and so on. :meth:`late` asks one period (a backlog's sign). An answer withheld (a
    newer measurement waited behind it) counts as late by its place in the run of withheld
    ones: the first leaves the driver a command one period older than due, as an answer a
    period beyond the one in time does, so the i-th in a row (from 0) counts from i =
    ``periods`` on.

    Parameters
    ----------
    window : int
        Samples in the sliding window.
    dt : float
        The control period [s].
    limit : float
        Stop when more than this share of the window was late or withheld (0..1).
    warn : float
        Warn when more than this share was.
    periods : int, optional
        The lateness allowed [periods beyond the answer in time] (1 or more). The answer in time
        acts from the driver's next tick (one period late); one ``periods`` periods later acts
        up to ``periods + 1`` periods late, at the worst phase. Default: what
        :func:`allowed_periods` allows for ``late_periods``.
    late_periods : int
        The most periods the command may act late, the design stable with every delay up to it
        (``Design.late_periods``; 1 for a node without a design); the stop's words name it.
    """

    def __init__(
        self,
        window: int,
        dt: float,
        limit: float = 0.5,
        warn: float = 0.1,
        periods: int | None = None,
        late_periods: int = 1,
    ) -> None:
        if window < 1:
            raise ValueError(f"window must be at least 1 sample; got {window}")
        self.late_periods = max(1, int(late_periods))
        if periods is None:
            periods = allowed_periods(self.late_periods)
        if periods < 1:
            raise ValueError(f"periods must be at least 1; got {periods}")
        self.periods = int(periods)
        self.window = int(window)
        self.dt_ns = int(round(dt * 1e9))
        self._allowed_ns = self.periods * self.dt_ns
        self.limit = float(limit)
        self.warn = float(warn)
        self._ring = bytearray(self.window)
        self._i = 0
        self.seen = 0
        self.bad = 0  # late or withheld beyond the allowance within the window
        self.bad_withheld = 0  # ... of them withheld
        self._run = 0  # answers withheld in a row up to now
        self.late_total = 0
        self.withheld_total = 0
        self._min_prev = None
        self._min_cur = None
        self._block = 0
        self._backlog = False  # after a gap, before the first answer
        self.backlog_total = 0  # withheld after gaps, not counted
        self._grace_until = None  # samples recorded before it are not judged (a new lock)

    def reset(self, after_gap: bool = False, grace_from: float | None = None) -> None:
        """Forget the window (a new run, a re-activation).

        Parameters
        ----------
        after_gap : bool
            Measurements are back after a gap (the watchdog saw it): the backlog a driver sends
            when it resumes is withheld but not counted, up to the first answer.
        grace_from : float, optional
            Samples recorded within one window's time of this one (``record``'s ``mono`` [s])
            are not judged: at a new lock or after a gap what queued meanwhile reaches the loop
            over several takes, answered late or withheld, before the loop has commanded
            anything.
        """
        self.__init__(
            self.window, self.dt_ns * 1e-9, self.limit, self.warn, self.periods, self.late_periods
        )
        self._backlog = after_gap
        if grace_from is not None:
            self._grace_until = grace_from + self.window * self.dt_ns * 1e-9

    @property
    def latency_ns(self) -> int:
        """The smallest age of an answer seen lately [ns] (the transport's latency and the
        stamps' offset; 0 before any).
        """
        base = self._min_cur
        if self._min_prev is not None and (base is None or self._min_prev < base):
            base = self._min_prev
        return 0 if base is None else base

    def late(self, age_ns: int) -> bool:
        """Whether an answer of this age [ns] would be more than a period beyond the answer in
        time (nothing recorded): it missed the driver's next tick.

        Parameters
        ----------
        age_ns : int
            This clock minus the measurement's stamp [ns].
        """
        seen = self._min_cur is not None or self._min_prev is not None
        return seen and age_ns - self.latency_ns > self.dt_ns

    def record(self, age_ns: int | None, withheld: bool, mono: float | None = None) -> None:
        """One stepped measurement: its age when answered [ns] (None: unknown), or withheld.

        Parameters
        ----------
        age_ns : int or None
            This clock minus the measurement's stamp at the answer [ns].
        withheld : bool
            The answer was withheld (newer measurements waited behind it).
        mono : float, optional
            The monotonic time of the record [s] (for ``reset``'s ``grace_from``).
        """
        late = False
        if age_ns is not None:
            # the latency is learnt in a grace too (what is not judged still tells the
            # transport's latency: without it a backlog right after the grace is not seen as one)
            cur = self._min_cur
            if cur is None or age_ns < cur:
                self._min_cur = cur = age_ns
            base = cur if self._min_prev is None or cur < self._min_prev else self._min_prev
            late = age_ns - base > self._allowed_ns
            self._block += 1
            if self._block >= self.window:
                self._min_prev, self._min_cur, self._block = self._min_cur, None, 0
        if self._grace_until is not None:
            if mono is not None and mono < self._grace_until:
                self.backlog_total += withheld
                return
            self._grace_until = None
        if self._backlog:
            if withheld:
                self.backlog_total += 1
                return
            self._backlog = False
        bad = 0
        if withheld:
            # the i-th answer withheld in a row: the driver holds a command i + 1 periods older
            # than the one due, as late as an answer i + 1 periods beyond the one in time
            self.withheld_total += 1
            if self._run >= self.periods:
                bad = 2
            self._run += 1
        else:
            self._run = 0
            if late:
                self.late_total += 1
                bad = 1
        ring, i = self._ring, self._i
        old = ring[i]
        self.bad += (bad > 0) - (old > 0)
        self.bad_withheld += (bad == 2) - (old == 2)
        ring[i] = bad
        self._i = i + 1 if i + 1 < self.window else 0
        self.seen += 1

    @property
    def full(self) -> bool:
        """Whether the window holds ``window`` samples yet."""
        return self.seen >= self.window

    @property
    def fraction(self) -> float:
        """The late or withheld share of the window (0 before any sample)."""
        n = min(self.seen, self.window)
        return self.bad / n if n else 0.0

    def verdict(self) -> str | None:
        """'stop' when the full window is beyond ``limit``, 'warn' beyond ``warn``, else None."""
        if not self.full:
            return None
        f = self.fraction
        if f > self.limit:
            return "stop"
        if f > self.warn:
            return "warn"
        return None


class CommandLog:
    """The commands sent while a controlled stop brakes, with the times they were sent: which
    of them acted over each period, for the brake's model.

    A command answers a measurement and acts from the driver's next tick. An answer in time is
    sent at the same phase of the driver's period every time: the smallest age of an answer
    seen (``latency_ns``: the transport's latency, the stamps' offset and this process's work
    together) after its measurement's tick. A command sent at that phase (give or take a
    quarter period) acts from the next tick whatever the transport's own latency is; one sent
    near the tick itself may act from that tick or from the next, and the brake's model
    cannot tell which. So while a stop brakes, a late answer (a stall's backlog, a driver
    catching up) is sent only at that phase (:meth:`in_phase`), and a command counts as acting
    from the first tick more than half a period after the phase it was sent at. Over the
    periods before, the driver held the command it had; through a gap in the measurements (the
    watchdog's trip) it held the one it had before the gap (:meth:`resumed`). The stamps must
    advance with the wall clock, as the loop's hold assumes.

    Parameters
    ----------
    before : float
        The command acting when the stop began (the law's last) [N m].
    latency_ns : int
        The smallest age of an answer seen before the stop [ns] (:attr:`HoldGuard.latency_ns`).
    dt_ns : int
        The driver's period [ns].
    """

    def __init__(self, before: float, latency_ns: int = 0, dt_ns: int = 1_000_000) -> None:
        self._log: deque[tuple[float, float]] = deque([(-math.inf, before)])
        self.latency_ns = int(latency_ns)
        self.dt_ns = int(dt_ns)
        self._shift = self.latency_ns - self.dt_ns // 2

    def sent(self, t_ns: int, u: float) -> None:
        """A command sent at ``t_ns`` (this clock's wall time [ns]).

        Parameters
        ----------
        t_ns : int
            When it was sent [ns].
        u : float
            The torque commanded [N m].
        """
        self._log.append((t_ns, u))

    def in_phase(self, stamp_ns: int, now_ns: int) -> bool:
        """Whether a command sent at ``now_ns`` in answer to the measurement stamped
        ``stamp_ns`` is sent within a quarter period of the phase of an answer in time (so
        that the tick it acts from is known), or nothing was sent for five periods (the
        answers' phase moved: the driver must not hold one command for long).

        Parameters
        ----------
        stamp_ns : int
            The measurement's stamp [ns].
        now_ns : int
            This clock's wall time [ns].
        """
        dt = self.dt_ns
        if now_ns - self._log[-1][0] > 5 * dt:
            return True  # nothing sent for five periods (the answers' phase moved): send
        off = (now_ns - stamp_ns - self.latency_ns + dt // 2) % dt - dt // 2
        return abs(off) <= dt // 4

    def resumed(self, since_ns: int, now_ns: int) -> None:
        """The measurements are back at ``now_ns`` after a gap in which the watchdog tripped at
        ``since_ns`` (this clock's wall time [ns]). A driver that went silent is taken to have
        held the command it had until it is back: a stalled driver process reads and writes in
        one loop, and a blackout of the middleware stops both ways (seen here through a relaying
        driver: 330 ms in which plant_sim got none of fo_smc's commands and held the brake's last
        one). The commands sent since the trip (the watchdog's safe torque) act from its return,
        the newest of them.

        Parameters
        ----------
        since_ns : int
            When the watchdog tripped [ns].
        now_ns : int
            When the first measurement after the gap was taken [ns].
        """
        log = self._log
        if log[-1][0] < since_ns:
            return
        u = log[-1][1]
        while len(log) > 1 and log[-1][0] >= since_ns:
            log.pop()
        log.append((max(now_ns, log[-1][0]), u))

    def acting(self, stamp_ns: int) -> float:
        """The torque that acted over the period that starts at the measurement stamped
        ``stamp_ns`` (stamps in increasing order): the last command sent more than half a
        period before that tick's answer in time would be.

        Parameters
        ----------
        stamp_ns : int
            The measurement's stamp [ns].
        """
        log = self._log
        due = stamp_ns + self._shift
        while len(log) > 1 and log[1][0] < due:
            log.popleft()
        return log[0][1]

    def ahead(self, stamp_ns: int, now_ns: int) -> list[float]:
        """The torques that act from the tick of the measurement stamped ``stamp_ns`` up to the
        tick before the one from which a command sent at ``now_ns`` (:meth:`in_phase`) acts
        (empty for an answer in time: it acts from the next tick). Nothing is consumed.

        Parameters
        ----------
        stamp_ns : int
            The measurement's stamp [ns].
        now_ns : int
            This clock's wall time [ns].
        """
        dt = self.dt_ns
        n = (now_ns - self.latency_ns - stamp_ns + dt // 2) // dt
        if n <= 0:
            return []
        log, k, out = self._log, 0, []
        last = len(log) - 1
        due = stamp_ns + self._shift
        for _ in range(min(n, 1000)):
            while k < last and log[k + 1][0] < due:
                k += 1
            out.append(log[k][1])
            due += dt
        return out

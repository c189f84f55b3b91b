"""Offline closed loop: the same controller and plant objects the ROS nodes use.

One sample ``k`` does exactly what the lockstep ROS loop does:
measure ``y_k``, compute ``u_k`` with the reference at ``t_k``, apply it over
``[t_k, t_k + h)``.  Results are columns of a :class:`Trajectory`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from flexlink_control.core.laws.controller import FOSMC
from flexlink_control.core.planning.reference import Reference

__all__ = [
    "Trajectory",
    "run_closed_loop",
    "run_closed_loop_fast",
    "run_closed_loop_timed",
    "metrics",
    "settling_time",
    "SETTLE_HOLD",
    "TRAJECTORY_COLUMNS",
]

TRAJECTORY_COLUMNS = ("t", "theta", "theta_c", "theta_t", "theta_d", "sigma", "u")


@dataclass
class Trajectory:
    """A closed-loop run, one value per sample in each column."""

    t: np.ndarray
    theta: np.ndarray
    theta_c: np.ndarray  # as measured (noise included)
    theta_t: np.ndarray
    theta_d: np.ndarray
    sigma: np.ndarray
    u: np.ndarray  # torque applied [N m]
    u_raw: np.ndarray  # torque before saturation
    tip_true: np.ndarray  # noise-free tip angle
    #: what the timing faults did (:func:`run_closed_loop_timed`), else None
    timing: dict | None = None

    def as_columns(self) -> dict[str, np.ndarray]:
        """The columns of a CSV file by name."""
        return {c: getattr(self, c) for c in TRAJECTORY_COLUMNS}

    def write_csv(self, path) -> None:
        """Write the columns as CSV with a header line.

        Parameters
        ----------
        path : str or Path
            The file written.
        """
        cols = self.as_columns()
        data = np.column_stack([cols[c] for c in TRAJECTORY_COLUMNS])
        np.savetxt(
            path,
            data,
            delimiter=",",
            header=",".join(TRAJECTORY_COLUMNS),
            comments="",
            fmt="%.12g",
        )


def _full(reference) -> Callable[[float], tuple]:
    """theta_d with its derivatives at t: Reference.full (four derivatives, for a quasi-static
    feedforward), or a plain callable's (theta_d, theta_d', theta_d'').
    """
    return getattr(reference, "full", reference)


def run_closed_loop(
    controller: FOSMC,
    plant,
    reference: Reference,
    duration: float,
    *,
    progress: Callable[[float], None] | None = None,
) -> Trajectory:
    """Simulate ``duration`` seconds; returns the trajectory sampled at the control rate.

    Parameters
    ----------
    controller : FOSMC
        The law (or a baseline with the same reset / step); reset first.
    plant : Plant
        The plant, from its present state.
    reference : Reference
        theta_d with its derivatives at t (or a callable of t giving them).
    duration : float
        Simulated seconds.
    progress : callable, optional
        Called with the simulated time every 1000 samples.
    """
    dt = plant.dt
    n = int(round(duration / dt)) + 1
    out = {
        k: np.empty(n)
        for k in ("t", "theta", "theta_c", "theta_t", "theta_d", "sigma", "u", "u_raw", "tip_true")
    }
    controller.reset()
    step = controller.step
    c1 = plant.ss.tip_row  # the tip angle (the tip channel may measure a root strain)
    full = _full(reference)
    for k in range(n):
        t = k * dt
        yc, yt = plant.measure()
        ref = full(t)
        th_d = ref[0]
        r = step(yc, yt, *ref)
        out["t"][k] = t
        out["theta"][k] = plant.x[0]
        out["theta_c"][k] = yc
        out["theta_t"][k] = yt
        out["tip_true"][k] = c1 @ plant.x
        out["theta_d"][k] = th_d
        out["sigma"][k] = r.sigma
        out["u_raw"][k] = r.u
        out["u"][k] = plant.step(r.u_applied)
        if progress is not None and k % 1000 == 0:
            progress(t)
    return Trajectory(**out)


def run_closed_loop_timed(
    controller: FOSMC,
    plant,
    reference: Reference,
    duration: float,
    faults,
    *,
    delay: int = 1,
    effort_feedback: bool = True,
) -> Trajectory:
    """The loop as it runs in real time, at the sample level, with timing faults.

    The command computed at tick k goes through a
    :class:`~flexlink_control.sim.plant.CommandChannel` (``delay`` periods, late and lost commands
    of ``faults``); the driver applies the newest command arrived at each tick and reports it
    as the effort of the period, which the observer takes (fo_smc's ``measurement.use_effort``)
    when ``effort_feedback``. A stall (``faults.stall_period``, ``stall_duration``) stops the
    controller: the measurements wait, and when it runs again it steps its observer through
    them with their efforts, withholds their answers (:meth:`FOSMC.retract` to the last command
    sent) and answers only the newest, as fo_smc does. ``u`` is the torque that acted.
    ``timing`` of the result counts late, lost and withheld commands and stalls.

    Parameters
    ----------
    controller : FOSMC
        The law; reset first.
    plant : Plant
        The plant, from its present state (its own delay bypassed: the channel delays).
    reference : Reference
        theta_d with its derivatives at t.
    duration : float
        Simulated seconds.
    faults : TimingFaults
        Late, lost and stalled commands.
    delay : int
        Whole periods from computation to action of an on-time command.
    effort_feedback : bool
        The observer takes the torque the driver reports as acting.
    """
    from flexlink_control.sim.plant import CommandChannel

    dt = plant.dt
    n = int(round(duration / dt)) + 1
    out = {k: np.empty(n) for k in ("theta", "theta_c", "theta_t", "theta_d", "sigma", "u")}
    out.update(u_raw=np.empty(n), tip_true=np.empty(n))
    ch = CommandChannel(delay, faults)
    controller.reset()
    step, retract = controller.step, controller.retract
    c1 = plant.ss.tip_row  # the tip angle (the tip channel may measure a root strain)
    full = _full(reference)
    T = int(round(faults.stall_period / dt))  # stalls in whole periods
    S = int(round(faults.stall_duration / dt))
    stalls = withheld = 0
    backlog: list[tuple] = []
    sent = 0.0
    sigma = u_raw = 0.0
    for k in range(n):
        t = k * dt
        out["theta"][k] = plant.x[0]
        out["tip_true"][k] = c1 @ plant.x
        yc, yt = plant.measure()
        ref = full(t)
        effort = plant.torque if (effort_feedback and k > 0) else None
        stalled = T > 0 and S > 0 and k >= T and k % T < S
        if stalled:
            if not backlog:
                stalls += 1
            backlog.append((yc, yt, ref, effort))
        else:
            for b_yc, b_yt, b_ref, b_eff in backlog:
                step(b_yc, b_yt, *b_ref, effort=b_eff)
                retract(sent)
                withheld += 1
            backlog.clear()
            r = step(yc, yt, *ref, effort=effort)
            sent = r.u_applied
            sigma, u_raw = r.sigma, r.u
            ch.send(k, sent)
        plant.hold(ch.at_tick(k))  # the channel is the delay
        out["theta_c"][k] = yc
        out["theta_t"][k] = yt
        out["theta_d"][k] = ref[0]
        out["sigma"][k] = sigma
        out["u_raw"][k] = u_raw
        out["u"][k] = plant.torque
    tr = Trajectory(t=np.arange(n) * dt, **out)
    tr.timing = {
        "late_commands": ch.late,
        "lost_commands": ch.lost,
        "stalls": stalls,
        "withheld_commands": withheld,
    }
    return tr


def run_closed_loop_fast(
    controller: FOSMC, plant, reference: Reference, duration: float
) -> Trajectory:
    """The same closed loop as :func:`run_closed_loop`, with plant and observer fused.

    Plant state x and observer state eta are one vector s = [x; eta], advanced by
    one product ``s' = [P Q] [s; y_c; y_t; u]`` with P = blkdiag(Ad, N) and
    Q = [[0, 0, Bd], [L, H]]; the outputs are one product ``R s``.  The scalar
    law is :meth:`FOSMC.law`, shared with the controller.  For sweeps and
    benchmarks; it agrees with :func:`run_closed_loop` to rounding (test_simulate.py).
    A plant that needs sub-steps (Coulomb friction, a delay) runs in
    :func:`_run_closed_loop_friction`, one with a sinusoidal disturbance in
    :func:`run_closed_loop`.

    Parameters
    ----------
    controller : FOSMC
        The law; reset first.
    plant : Plant
        The plant, from its present state (left at the run's end state).
    reference : Reference
        theta_d with its derivatives at t.
    duration : float
        Simulated seconds.
    """
    if (
        plant.disturbance_amplitude
        or plant.current_limited
        or plant.ss.accel
        or getattr(controller, "friction", None) is not None  # its measured hub rate
    ):
        return run_closed_loop(controller, plant, reference, duration)
    if not plant.exact:
        return _run_closed_loop_friction(controller, plant, reference, duration)
    dt = plant.dt
    n = int(round(duration / dt)) + 1
    o = controller.observer
    v = o.order
    nx = plant.nstates
    m = nx + v
    Ad, Bd, C = plant.Ad, plant.Bd[:, 0], plant.ss.C
    PQ = np.zeros((m, m + 3))
    PQ[:nx, :nx] = Ad
    PQ[nx:m, nx:m] = o.N
    PQ[:nx, m + 2] = Bd
    PQ[nx:m, m : m + 2] = o.L
    PQ[nx:m, m + 2] = o.H[:, 0]
    R = np.zeros((6, m + 3))
    R[0, :nx] = C[0]
    R[1, :nx] = C[1]
    R[2, nx:m] = o.D[0]
    R[3, nx:m] = o.D[1]
    R[4, 0] = 1.0
    R[5, :nx] = plant.ss.tip_row  # the tip angle (C[1] may be a root strain)
    G = o.G
    g00, g01, g10, g11 = float(G[0, 0]), float(G[0, 1]), float(G[1, 0]), float(G[1, 1])
    z = np.zeros(m + 3)
    z2 = np.zeros(m + 3)
    head = {id(z): z[:m], id(z2): z2[:m]}  # preallocated views of the state parts
    z[:nx] = plant.x
    controller.reset()
    r = np.empty(6)
    read, noise, refs, cols = _loop_io(plant, reference, n)
    corrects, corrected = controller.corrects_measurement, controller.corrected
    um = plant.u_max  # the actuator's limit (Plant.saturate, inlined: one call per step costs 3 %)
    dist = plant.disturbance
    law = controller.law
    th_l, yc_l, yt_l, thd_l, sg_l, u_l, ur_l, tip_l = cols.values()
    dot = np.dot
    for k in range(n):
        dot(R, z, out=r)
        yc_t, yt_t, de0, de1, th, tip_t = r.tolist()
        yc, yt = read(yc_t, yt_t, *noise[k]) if read else (yc_t, yt_t)  # Plant.measure
        ref = refs[k]
        th_d = ref[0]
        yc_l[k] = yc
        yt_l[k] = yt
        if corrects:  # what the controller takes off the measurement (FOSMC.step)
            yc, yt = corrected(yc, yt, ref)
        if k == 0:  # the controller's own start (least-deflection rest state)
            z[nx:m] = controller.initial_eta((yc, yt))
            de0, de1 = (o.D @ z[nx:m]).tolist()
        u, ua, sigma = law(g00 * yc + g01 * yt + de0, g10 * yc + g11 * yt + de1, *ref)
        up = um if ua > um else (-um if ua < -um else ua)
        th_l[k] = th
        tip_l[k] = tip_t
        thd_l[k] = th_d
        sg_l[k] = sigma
        ur_l[k] = u
        u_l[k] = up
        # The observer gets the controller's applied torque; the plant adds its own saturation and
        # disturbance.
        z[m] = yc
        z[m + 1] = yt
        z[m + 2] = ua
        dot(PQ, z, out=head[id(z2)])
        if up != ua or dist != 0.0:
            z2[:nx] += Bd * (up + dist - ua)
        z, z2 = z2, z
    plant.load_state(z[:nx], n)
    return _trajectory(cols, n, dt)


#: The columns the fused loops fill, in the order they unpack them.
_LOOP_COLUMNS = ("theta", "theta_c", "theta_t", "theta_d", "sigma", "u", "u_raw", "tip_true")


def _loop_io(plant, reference, n: int):
    """What both fused loops read and fill: the sensor's kernel (None for an ideal sensor
    without noise: the channels as they are), the noise pairs as measure() would draw them,
    the reference with its derivatives at every sample, the output columns as lists of ``n``.
    """
    sensor = plant.sensor
    noisy = sensor.noisy
    read = None if (sensor.ideal and not noisy) else sensor.read
    noise = plant.noise_samples(n).tolist() if noisy else [(0.0, 0.0)] * n
    full = _full(reference)
    refs = [full(k * plant.dt) for k in range(n)]
    return read, noise, refs, {k: [0.0] * n for k in _LOOP_COLUMNS}


def _trajectory(cols: dict, n: int, dt: float) -> Trajectory:
    return Trajectory(t=np.arange(n) * dt, **{k: np.asarray(v) for k, v in cols.items()})


def _run_closed_loop_friction(
    controller: FOSMC, plant, reference: Reference, duration: float
) -> Trajectory:
    """:func:`run_closed_loop` for a plant with hub friction or an input delay (no sinusoidal
    disturbance), with the measurement and the observer inlined; the plant's period is its own
    kernel (:meth:`Plant.period`, after its command queue). Agrees with :func:`run_closed_loop`
    to rounding (test_simulate.py).
    """
    dt = plant.dt
    n = int(round(duration / dt)) + 1
    C = np.zeros((4, plant.nstates))  # theta_c, the tip channel, theta, theta_t: one product
    C[:2] = plant.ss.C[:2]
    C[2, 0] = 1.0
    C[3] = plant.ss.tip_row
    M = controller.product
    controller.reset()
    w = controller.buffer  # [y; eta; e], the controller's own (its state after the run; e 0)
    out, X, c2, w_eta = controller.update  # the product's result; then eta = X @ (1, u)
    read, noise, refs, cols = _loop_io(plant, reference, n)
    corrects, corrected = controller.corrects_measurement, controller.corrected
    saturate = plant.saturate
    push = plant.commands.push
    period = plant.period
    law = controller.law
    th_l, yc_l, yt_l, thd_l, sg_l, u_l, ur_l, tip_l = cols.values()
    dot = np.dot
    for k in range(n):
        yc_t, yt_t, th, tip_t = dot(C, plant.x).tolist()
        yc, yt = read(yc_t, yt_t, *noise[k]) if read else (yc_t, yt_t)  # Plant.measure
        ref = refs[k]
        yc_l[k] = yc
        yt_l[k] = yt
        if corrects:  # what the controller takes off the measurement (FOSMC.step)
            yc, yt = corrected(yc, yt, ref)
        if k == 0:
            controller.reset((yc, yt))  # the least-deflection rest state, in w[2:]
        w[0] = yc
        w[1] = yt
        dot(M, w, out=out)
        g0, g1 = out[:2].tolist()
        u, ua, sigma = law(g0, g1, *ref)
        c2[1] = ua
        dot(X, c2, out=w_eta)
        th_l[k] = th
        tip_l[k] = tip_t
        thd_l[k] = ref[0]
        sg_l[k] = sigma
        ur_l[k] = u
        up = saturate(ua)  # the plant's step: saturate, the command queue, one period
        u_l[k] = up
        period(push(up))
    return _trajectory(cols, n, dt)


#: A run counts as settled only if its error stays in the band for at least this long before
#: the run ends [s] (about one period of the first mode of the paper's arm, 2 pi / 20.5 rad/s):
#: a crossing into the band in the last samples is not settling. One definition for simulate,
#: report, robustness, compare and the benchmarks.
SETTLE_HOLD = 0.3


def settling_time(t: np.ndarray, err: np.ndarray, tol: float, hold: float = SETTLE_HOLD) -> float:
    """First time after which |err| stays below tol to the end of the run, provided that is at
    least ``hold`` seconds before the end (inf otherwise, and if it never does).

    Parameters
    ----------
    t : ndarray
        Sample times [s].
    err : ndarray
        The error at each sample.
    tol : float
        The band's half width.
    hold : float
        Least time in the band before the run ends [s].
    """
    bad = np.flatnonzero(~(np.abs(err) < tol))
    if bad.size == 0:
        ts = float(t[0])
    elif bad[-1] == t.size - 1:
        return math.inf
    else:
        ts = float(t[bad[-1] + 1])
    return ts if float(t[-1]) - ts >= hold - 1e-12 else math.inf


def metrics(tr: Trajectory, *, use_true_tip: bool = True, command_unit: str = "N m") -> dict:
    """The metrics of ``flexlink simulate``, each name with its unit: times in s (the settling
    times: within 1 mrad from then on, for ``settling_hold_s`` at least), angles in rad, the
    command in ``command_unit`` (N m, or V for a motor arm).

    Parameters
    ----------
    tr : Trajectory
        The run.
    use_true_tip : bool
        Judge the noise-free tip angle (else the measured one).
    command_unit : str
        The command's unit, for the record.
    """
    tip = tr.tip_true if use_true_tip else tr.theta_t
    err = tip - tr.theta_d
    finite = bool(np.all(np.isfinite(tip)) and np.all(np.isfinite(tr.u)))
    final_d = tr.theta_d[-1]
    # Overshoot beyond the final reference, in the direction of motion.
    direction = math.copysign(1.0, final_d - tip[0]) if final_d != tip[0] else 1.0
    over = float(np.max(direction * (tip - final_d))) if tip.size else 0.0
    return {
        "settling_time_1mrad": settling_time(tr.t, err, 1e-3),
        # against the final reference: a planned move's time to its target (regulation: the same)
        "settling_time_target_1mrad": settling_time(tr.t, tip - final_d, 1e-3),
        "settling_hold_s": SETTLE_HOLD,
        "peak_command": float(np.max(np.abs(tr.u))),
        "command_unit": command_unit,
        "final_tip_error_rad": float(err[-1]),
        "rms_tip_error_rad": float(np.sqrt(np.mean(err**2))),
        "max_overshoot_rad": max(0.0, over),
        "finite": finite,
        "duration": float(tr.t[-1]),
        "samples": int(tr.t.size),
    }

"""Recordings for identification: a rosbag2 directory or a CSV file as a :class:`Recording`.

* **Bag** (MCAP or sqlite3, as ``flexlink record`` or ``ros2 bag record`` writes it):
  ``/joint_states`` (the first two positions are theta_c, theta_t; header stamps) and
  ``/effort_controller/commands`` (std_msgs/Float64MultiArray, the hub torque first). The torque
  over ``[t_k, t_{k+1})`` is found, best first:

  0. **measured**: the hub's ``effort`` in the next ``/joint_states`` message, when the driver
     reports it (plant_sim does: the torque averaged over the period; a hardware driver reports
     its measured effort), so latency and late commands are in it;
  1. **by stamp** from a controller's ``~/signals`` (``/excite/signals``, ``/fo_smc/signals``:
     stamped with the measurement they answer, ``u_applied`` among their names) when the bag
     has them: exact;
  2. **by count** when there are as many commands as measurements: the k-th command;
  3. **by arrival** otherwise: the commands received between two measurements answer the newest
     of the (last ``PAIRING_WINDOW``) measurements still unanswered, in order (two commands after
     two measurements: a late one and an on-time one); older unanswered ones were skipped by the
     controller and keep the previous torque (counted and reported). A mistake stays one sample.

  Commands carry no stamp, and a recorder's two subscriptions may deliver a command and its
  measurement in either order, hence the order of preference. In real time a command acts a
  fraction of a period late: ``identify`` estimates that delay. A measurement re-sent with the
  same stamp (lockstep's resend) counts once.
* **CSV**: a header with the columns ``t, u, theta_c, theta_t`` (any order, more allowed), SI
  units, uniformly sampled, ``u[k]`` the torque applied from ``t[k]`` to ``t[k+1]``.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from flexlink_control.io.bagerrors import BagError
from flexlink_control.tools.identify import IdentificationError, Recording

__all__ = ["load_recording", "read_csv", "read_bag"]

COLUMNS = ("t", "u", "theta_c", "theta_t")
JOINT_TOPIC = "/joint_states"
#: By arrival, a command answers the oldest of the last this many unanswered measurements.
PAIRING_WINDOW = 3
COMMAND_TOPIC = "/effort_controller/commands"
#: the physics model's parameters (``model.source: physics``), unused by a table model
PHYSICS_ONLY = frozenset({"model.rho", "model.EI", "model.J0", "model.m_p", "model.J_p"})
#: hub friction the fit found goes into the generated plant_sim file beyond this many standard
#: errors
FRICTION_SIGNIFICANT = 3.0
#: ... and fo_smc's file a dither of this many times the Coulomb friction found (above a
#: breakaway torque up to 1.5x the Coulomb level, which the excitation's fit does not see) ...
DITHER_PER_COULOMB = 2.5
#: ... or, where a friction experiment measured the breakaway (``flexlink identify
#: --friction``), this many times the breakaway (control.dither_amplitude: about 2x the
#: stiction, docs/design.md)
DITHER_PER_BREAKAWAY = 2.0


def load_recording(
    path: str | Path,
    *,
    uniform: bool = False,
    command_topic: str = COMMAND_TOPIC,
    span: tuple[float, float] | None = None,
) -> tuple[Recording, dict]:
    """A bag directory (or ``.mcap``/``.db3`` file) or a ``.csv`` file; returns the recording
    and what the reader noticed (counts of measurements, commands, unanswered ones).
    ``uniform``: the samples are uniform, only the stamps jitter (:class:`Recording`).

    Parameters
    ----------
    path : str or Path
        The recording.
    uniform : bool
        The samples are uniform, only the stamps jitter.
    command_topic : str
        The topic of the torque commands (a bag).
    span : tuple of float, optional
        Only the samples from ``span[0]`` to ``span[1]`` seconds after the first one.
    """
    p = Path(path)
    if not p.exists():
        raise IdentificationError(f"no recording at {p}")
    if p.is_file() and p.suffix.lower() == ".csv":
        return read_csv(p, uniform=uniform, span=span), {"format": "csv"}
    return read_bag(p, uniform=uniform, command_topic=command_topic, span=span)


def _in_span(t: np.ndarray, span: tuple[float, float] | None, where: str) -> np.ndarray:
    """The indices of the samples within ``span`` (seconds after the first sample)."""
    if span is None:
        return np.arange(t.size)
    a, b = span
    rel = t - t[0]
    k = np.flatnonzero((rel >= a - 1e-9) & (rel <= b + 1e-9))
    if k.size < 3:
        raise IdentificationError(
            f"{where}: --span {a:g}:{b:g} holds {k.size} samples (the recording spans "
            f"0..{rel[-1]:.3f} s)"
        )
    return k


def read_csv(
    path: str | Path, *, uniform: bool = False, span: tuple[float, float] | None = None
) -> Recording:
    """A recording from a CSV file of t, u, theta_c, theta_t (a header line allowed).

    Parameters
    ----------
    path : str or Path
        The CSV file.
    uniform : bool
        The samples are uniform, only the stamps jitter.
    span : tuple of float, optional
        Only the samples from ``span[0]`` to ``span[1]`` seconds after the first one.
    """
    p = Path(path)
    try:
        with p.open(newline="") as fh:
            reader = csv.reader(fh)
            header = next(reader, None)
            if header is None:
                raise IdentificationError(f"{p}: the file is empty")
            names = [h.strip() for h in header]
            missing = [c for c in COLUMNS if c not in names]
            if missing:
                raise IdentificationError(
                    f"{p}: missing column(s) {', '.join(missing)} (has {', '.join(names)}; "
                    f"needs {', '.join(COLUMNS)})"
                )
            idx = [names.index(c) for c in COLUMNS]
            rows = []
            for line, row in enumerate(reader, start=2):
                if not row or all(not x.strip() for x in row):
                    continue
                try:
                    rows.append([float(row[i]) for i in idx])
                except (ValueError, IndexError):
                    raise IdentificationError(
                        f"{p}, line {line}: expected numbers in columns {', '.join(COLUMNS)}"
                    ) from None
    except OSError as exc:
        raise IdentificationError(f"cannot read {p}: {exc.strerror}") from None
    if not rows:
        raise IdentificationError(f"{p}: no data rows")
    a = np.asarray(rows)
    a = a[_in_span(a[:, 0], span, str(p))]
    return Recording(a[:, 0], a[:, 1], a[:, 2], a[:, 3], source=str(p), uniform=uniform)


def _stamp_ns(msg) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


class _BagStreams:
    """The measurements, commands and controller signals of a bag, in the bag's order, with
    each measurement's answer by arrival: the commands received between two measurements answer
    the newest measurements still pending (older pending ones were skipped by the controller).
    """

    def __init__(self, path: Path) -> None:
        self.path = path
        self.stamps: list[int] = []
        self.yc: list[float] = []
        self.yt: list[float] = []
        self.arrival: list[float] = []  # the command that answered measurement k, by arrival
        self.pending: list[int] = []  # measurements not answered yet (the last few)
        self.interval: list[float] = []  # commands received since the last measurement
        self.commands: list[float] = []  # every command, in order
        self.by_stamp: dict[int, float] = {}  # measurement stamp -> u_applied (signals)
        self.effort: list[float] = []  # the hub's effort reported with measurement k (NaN: none)

    def settle(self) -> None:
        n = min(len(self.interval), len(self.pending))
        if n:
            for k, v in zip(self.pending[-n:], self.interval[-n:], strict=True):
                self.arrival[k] = v
            del self.pending[:]
        self.interval.clear()

    def measurement(self, msg) -> None:
        if len(msg.position) < 2:
            raise IdentificationError(
                f"bag {self.path}: a {JOINT_TOPIC} message has {len(msg.position)} positions; "
                "needs theta_c, theta_t"
            )
        ns = _stamp_ns(msg)
        if self.stamps and ns == self.stamps[-1]:
            return  # the same measurement sent again
        self.settle()
        self.stamps.append(ns)
        self.yc.append(float(msg.position[0]))
        self.yt.append(float(msg.position[1]))
        self.arrival.append(np.nan)
        self.effort.append(float(msg.effort[0]) if len(msg.effort) >= 1 else np.nan)
        self.pending.append(len(self.stamps) - 1)
        del self.pending[:-PAIRING_WINDOW]

    def command(self, msg) -> None:
        if len(msg.data) >= 1:
            self.commands.append(float(msg.data[0]))
            self.interval.append(float(msg.data[0]))

    def signals(self, msg) -> None:
        from flexlink_control.core.telemetry import unpack

        for row in unpack(msg):  # a batch of samples, or one JointState
            if "u_applied" in row.name:
                i = list(row.name).index("u_applied")
                if len(row.position) > i:
                    self.by_stamp[_stamp_ns(row)] = float(row.position[i])

    def torques(self, sig_topics: set[str]) -> tuple[np.ndarray, str]:
        """The torque that acted after each measurement, and how it was paired: the effort the
        driver reported, a controller's signals by stamp, the commands by count, or by
        arrival.
        """
        eff = np.asarray(self.effort)
        if eff.size > 1 and np.all(np.isfinite(eff[1:])) and np.any(eff[1:] != 0.0):
            # the effort at k + 1 acted over [t_k, t_{k+1})
            return np.append(eff[1:], np.nan), "measured (effort in /joint_states)"
        if self.by_stamp:
            ua = np.array([self.by_stamp.get(ns, np.nan) for ns in self.stamps])
            return ua, "by stamp (" + ", ".join(sorted(sig_topics)) + ")"
        if len(self.commands) == len(self.stamps):
            return np.asarray(self.commands), "by count"
        return np.asarray(self.arrival), "by arrival"


def _open_bag(p: Path):
    from rosbags.highlevel import AnyReader, AnyReaderError
    from rosbags.typesys import Stores, get_typestore

    if p.is_dir() and not (p / "metadata.yaml").exists():
        raise IdentificationError(
            f"{p} is neither a CSV file nor a rosbag2 directory (metadata.yaml is missing)"
        )
    try:
        reader = AnyReader([p], default_typestore=get_typestore(Stores.ROS2_KILTED))
        reader.open()
    except (AnyReaderError, Exception) as exc:  # noqa: BLE001 - rosbags raises several kinds
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise BagError(f"cannot read bag {p}: {first}") from None
    return reader


def _read_streams(reader, p: Path, command_topic: str) -> tuple[_BagStreams, set[str]]:
    names = {c.topic for c in reader.connections}
    if JOINT_TOPIC not in names:
        raise IdentificationError(
            f"bag {p} lacks topic {JOINT_TOPIC} (it has {', '.join(sorted(names)) or 'none'})"
        )
    sig_topics = {
        c.topic
        for c in reader.connections
        if c.topic.endswith("/signals")
        and c.msgtype in ("sensor_msgs/msg/JointState", "std_msgs/msg/Float64MultiArray")
    }
    conns = [
        c
        for c in reader.connections
        if c.topic in (JOINT_TOPIC, command_topic) or c.topic in sig_topics
    ]
    st = _BagStreams(p)
    for conn, _t, raw in reader.messages(connections=conns):
        msg = reader.deserialize(raw, conn.msgtype)
        if conn.topic == JOINT_TOPIC:
            st.measurement(msg)
        elif conn.topic == command_topic:
            st.command(msg)
        else:
            st.signals(msg)
    st.settle()
    return st, sig_topics


def _losses_said(p: Path) -> str:
    """What the recorder counted, for a refusal of gaps."""
    from flexlink_control.io.bagreport import recorded_losses

    doc = recorded_losses(p)
    lost = (doc.get("lost") or {}).get(JOINT_TOPIC)
    stored = (doc.get("stored") or {}).get(JOINT_TOPIC)
    if lost is None:
        return " (by the recorder, the transport or the driver)"
    if lost:
        return (
            f" (the recorder lost {lost} of {lost + (stored or 0)} {JOINT_TOPIC} messages, "
            "as it said when it stopped: the machine could not keep up)"
        )
    return (
        " (not by the recorder, which lost none: the driver did not publish them, or the "
        "transport dropped them before the recorder's queue)"
    )


def read_bag(
    path: str | Path,
    *,
    uniform: bool = False,
    command_topic: str = COMMAND_TOPIC,
    span: tuple[float, float] | None = None,
) -> tuple[Recording, dict]:
    """A recording from a rosbag2 directory, and how it was read.

    Parameters
    ----------
    path : str or Path
        The bag directory.
    uniform : bool
        Treat the samples as uniformly spaced (the period from the stamps' least-squares line).
    command_topic : str
        The topic of the torque commands (not needed when ``/joint_states`` carries the hub's
        effort).
    span : tuple of float, optional
        Only the samples from ``span[0]`` to ``span[1]`` seconds after the first answered one.

    Returns
    -------
    recording : Recording
        From the first to the last measurement a command answered (a measurement nobody
        answered keeps the torque before it).
    info : dict
        Counts (measurements, used, unanswered, commands) and the pairing of torques to
        measurements.
    """
    p = Path(path)
    reader = _open_bag(p)
    try:
        st, sig_topics = _read_streams(reader, p, command_topic)
    finally:
        reader.close()
    if not st.stamps:
        raise IdentificationError(f"bag {p} has no messages on {JOINT_TOPIC}")
    ua, pairing = st.torques(sig_topics)
    answered = np.flatnonzero(np.isfinite(ua))
    if not answered.size:
        if not st.commands and not pairing.startswith("measured"):
            raise IdentificationError(
                f"bag {p}: no torque: {JOINT_TOPIC} carries no hub effort and the bag has no "
                f"command on {command_topic} (--command-topic names another)"
            )
        raise IdentificationError(f"bag {p}: no command on {command_topic} answers a measurement")
    sl = slice(int(answered[0]), int(answered[-1]) + 1)
    ua = ua[sl]
    unanswered = int(np.sum(~np.isfinite(ua)))
    for k in range(1, ua.size):  # a measurement nobody answered: the torque stays
        if not np.isfinite(ua[k]):
            ua[k] = ua[k - 1]
    info = {
        "format": "bag",
        "measurements": len(st.stamps),
        "used": int(ua.size),
        "unanswered": unanswered,
        "commands": len(st.commands),
        "pairing": pairing,
    }
    # seconds from the first sample, from integer nanoseconds: epoch seconds (1.8e9) as a float
    # resolve only 2.4e-7 s, a bias of 6.4e-5 on a 1 ms period taken from them
    ns = np.asarray(st.stamps, dtype=np.int64)[sl]
    t = (ns - ns[0]) * 1e-9
    k = _in_span(t, span, f"bag {p}")
    if span is not None:
        info["span"] = [float(span[0]), float(span[1])]
        info["used"] = int(k.size)
    rec = Recording(
        t[k],
        ua[k],
        np.asarray(st.yc)[sl][k],
        np.asarray(st.yt)[sl][k],
        source=f"bag {p}",
        uniform=uniform,
        losses=_losses_said(p),
    )
    return rec, info


# ----------------------------------------------------------------------------
# flexlink identify
# ----------------------------------------------------------------------------


def arm_configs(
    ident, controller: dict, plant: dict, tip_signal: str = "angle", start=None, above=True
) -> tuple[dict, dict]:
    """fo_smc and plant_sim parameters for the identified arm: the given ones with the
    identified table model, the sliding surface chosen from the arm (``surface.mode: auto``),
    the reference state with the modes' quasi-static deflection (``reference.feedforward``), the
    design and truth models of the identified modes, the sensors' noise measured by the fit
    (``verify.sensor_noise``; plant_sim's ``noise_std``) and their encoders' step (plant_sim's
    ``quantization``), the hub friction it found (plant_sim's ``friction.*``, the breakaway as
    ``friction.stiction`` where a friction experiment measured it, and a dither in fo_smc's
    command above the breakaway with the friction compensated, ``control.dither_amplitude``,
    ``control.friction_compensation``); the observer's N, L kept (a warm start for
    ``flexlink tune``). fo_smc holds the position it finds when it starts and moves on goals
    (``reference.mode: planned`` without a plan file: ``flexlink goal``), as a controller that
    has just started on a real arm should; plant_sim's arm starts at rest where the recording
    started (``start``: its first hub and tip readings; else at pi/8). The arm's model
    (plant_sim's, fo_smc's table and ``verify.truth_modes``, which ``flexlink plan`` plans on)
    carries the determined modes above the requested ones too (``above``;
    ``Identification.with_above``): a move planned without the physical link's fourth mode
    left it ringing, 1.13 s against the 0.83 s predicted. The design keeps
    ``model.design_modes`` of the requested ones.
    """
    import math

    arm = ident.with_above() if above else ident
    model = arm.params()
    n = arm.nmodes
    # the table model uses none of the physics' numbers (the shipped files' rho, EI, J0, m_p,
    # J_p): a generated file holds only what its model uses
    c = {k: v for k, v in controller.items() if k not in PHYSICS_ONLY}
    c.update({k: v for k, v in model.items() if k != "model.modes"})
    c["model.design_modes"] = min(int(c.get("model.design_modes", 2)), ident.nmodes)
    c["surface.mode"] = "auto"
    c["reference.feedforward"] = "quasi_static"  # tracking on an arm that is not Table 1's
    c["verify.truth_modes"] = n
    c["reference.mode"] = "planned"  # hold where it starts, a planned move per goal
    c.pop("reference.plan_file", None)
    noise = list(ident.sensor_noise(tip_signal))
    c["verify.sensor_noise"] = noise  # flexlink tune weighs the command noise at it
    p = {k: v for k, v in plant.items() if k not in PHYSICS_ONLY}
    p.update(model)
    q = ident.extra.get("quantum_rad", {})
    p["quantization"] = [float(q.get("theta_c", 0.0)), float(q.get("theta_t", 0.0))]
    # the simulated arm has the real one's sensor noise: on an encoder's channel what is beyond
    # its step (the step's own error, q / sqrt 12, is in the noise measured; plant_sim
    # quantises as well, and both at once made a predicted move hunt that the arm did not)
    p["noise_std"] = [
        math.sqrt(max(n * n - s * s / 12.0, 0.0))
        for n, s in zip(noise, p["quantization"], strict=True)
    ]
    # ... and its hub friction, where the fit found some (beyond 3 standard errors)
    fr = ident.extra.get("hub_friction")
    if fr:
        for key, name in (("coulomb_N_m", "coulomb"), ("viscous_N_m_s_per_rad", "viscous")):
            v, se = fr[key], fr[key.split("_N_m")[0] + "_stderr"]
            if v > FRICTION_SIGNIFICANT * se and v > 0.0:
                p[f"friction.{name}"] = float(f"{v:.4g}")
    brk = fr.get("breakaway_N_m") if fr else None  # measured by a friction experiment
    if "friction.coulomb" in p:  # a hub that sticks: the dither that keeps it slipping
        dither = DITHER_PER_COULOMB * p["friction.coulomb"]
        if brk:
            p["friction.stiction"] = float(f"{max(brk, p['friction.coulomb']):.4g}")
            dither = DITHER_PER_BREAKAWAY * p["friction.stiction"]  # above the breakaway
        c["control.dither_amplitude"] = float(f"{dither:.3g}")
        c["control.friction_compensation"] = p["friction.coulomb"]  # ... and compensates it
        # a hub held by friction is not a frozen source (the monitor's drift rule): the command
        # wanders by the breakaway, the dither and the compensation while it holds
        held = p.get("friction.stiction", p["friction.coulomb"]) + dither + p["friction.coulomb"]
        c["monitor.hub_friction"] = float(f"{held:.3g}")
    x0 = [0.0] * (2 * n + 2)
    x0[0] = float(start[0]) if start is not None else math.pi / 8  # at rest, the link straight
    p["initial_state"] = x0
    return c, p

"""The paper's figures and metrics.json from a bag of the loop (the work of ``flexlink report``).

Reads bags from ``flexlink record`` and from ``ros2 bag record``, in either storage, with
``rosbags.highlevel.AnyReader``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from flexlink_control.core import jsonio
from flexlink_control.core.errors import FlexlinkError
from flexlink_control.core.telemetry import unpack
from flexlink_control.io.bagerrors import BagError

__all__ = ["read_run", "report", "write_html"]


def _stamp(msg) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def read_run(bag: str | Path) -> dict:
    """The loop's signals from a bag, as arrays (one row per measurement).

    Parameters
    ----------
    bag : str or Path
        The bag directory.
    """
    from rosbags.highlevel import AnyReader, AnyReaderError
    from rosbags.typesys import Stores, get_typestore

    bag = Path(bag)
    if not bag.exists():
        raise BagError(f"no bag at {bag}")
    if bag.is_dir() and not (bag / "metadata.yaml").exists():
        raise BagError(f"{bag} is not a rosbag2 directory: metadata.yaml is missing")
    try:
        reader = AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_KILTED))
        reader.open()
    except (AnyReaderError, Exception) as exc:  # noqa: BLE001 - rosbags raises several kinds
        raise BagError(
            f"cannot read bag {bag}: "
            f"{str(exc).splitlines()[0] if str(exc) else type(exc).__name__}"
        ) from None
    try:
        names = {c.topic for c in reader.connections}
        need = ["/joint_states", "/fo_smc/signals"]
        missing = [t for t in need if t not in names]
        if reader.message_count == 0:
            raise BagError(f"bag {bag} holds no messages")
        if missing:
            raise BagError(
                f"bag {bag} lacks topic(s) {', '.join(missing)} (it has "
                f"{', '.join(sorted(names)) or 'none'})"
            )
        data: dict[str, list] = {"js": [], "sig": [], "gt": [], "cmd": []}
        key = {
            "/joint_states": "js",
            "/fo_smc/signals": "sig",
            "/plant_sim/ground_truth": "gt",
            "/effort_controller/commands": "cmd",
        }
        conns = [c for c in reader.connections if c.topic in key]
        try:
            for conn, t_ns, raw in reader.messages(connections=conns):
                msg = reader.deserialize(raw, conn.msgtype)
                if key[conn.topic] in ("sig", "gt"):  # batches of samples (core.telemetry)
                    data[key[conn.topic]].extend((t_ns, row) for row in unpack(msg))
                else:
                    data[key[conn.topic]].append((t_ns, msg))
        except Exception as exc:  # noqa: BLE001
            raise BagError(f"cannot read bag {bag}: {exc}") from None
    finally:
        reader.close()
    return _assemble(data, bag)


def _assemble(data: dict, bag: Path) -> dict:
    js = data["js"]
    sig = data["sig"]
    if not js or not sig:
        raise BagError(
            f"bag {bag} has no messages on {'/joint_states' if not js else '/fo_smc/signals'}"
        )
    # Joint names: the first two entries of the plant's JointState are hub, tip.
    t_js = np.array([_stamp(m) for _, m in js])
    yc = np.array([m.position[0] for _, m in js])
    yt = np.array([m.position[1] for _, m in js])
    names = list(sig[0][1].name)
    idx = {n: i for i, n in enumerate(names)}
    sig_t = np.array([_stamp(m) for _, m in sig])
    sig_v = np.array([list(m.position) for _, m in sig])
    t0 = sig_t[0]
    run = {
        "t": sig_t - t0,
        "sigma": sig_v[:, idx["sigma"]],
        "u": sig_v[:, idx["u_applied"]],
        "u_raw": sig_v[:, idx["u"]],
        "theta_d": sig_v[:, idx["theta_d"]],
    }
    # Measurements and ground truth aligned on the controller's stamps.
    pos = {round(s * 1e9): i for i, s in enumerate(t_js)}
    sel = np.array([pos.get(round(s * 1e9), -1) for s in sig_t])
    ok = sel >= 0
    run["theta_c"] = np.where(ok, yc[sel], np.nan)
    run["theta_t"] = np.where(ok, yt[sel], np.nan)
    if data["gt"]:
        gt_t = {round(_stamp(m) * 1e9): m for _, m in data["gt"]}
        gt_names = list(data["gt"][0][1].name)
        try:
            i_th, i_tip = gt_names.index("theta"), gt_names.index("theta_t")
        except ValueError:
            raise BagError(
                f"bag {bag}: /plant_sim/ground_truth lacks the joints theta, theta_t "
                f"(has {gt_names})"
            ) from None
        extra = {
            k: gt_names.index(n)
            for k, n in (("theta_c_true", "theta_c"), ("tip_deflection", "tip_deflection"))
            if n in gt_names
        }
        th, tip = [], []
        more: dict[str, list] = {k: [] for k in extra}
        for s in sig_t:
            m = gt_t.get(round(s * 1e9))
            th.append(m.position[i_th] if m is not None else np.nan)
            tip.append(m.position[i_tip] if m is not None else np.nan)
            for k, j in extra.items():
                more[k].append(m.position[j] if m is not None else np.nan)
        run["theta"] = np.array(th)
        run["tip_true"] = np.array(tip)
        run.update({k: np.array(v) for k, v in more.items()})
    # Loop timing from stamps and receive times.
    per = np.diff(t_js)
    recv_js = np.array([t for t, _ in js], dtype=np.int64)
    recv_cmd = np.array([t for t, _ in data["cmd"]], dtype=np.int64)
    n = min(recv_js.size, recv_cmd.size)
    lat = (recv_cmd[:n] - recv_js[:n]) * 1e-9 if n else np.array([])
    run["timing"] = {
        "measurements": int(t_js.size),
        "controller_steps": int(sig_t.size),
        "commands": int(recv_cmd.size),
        "measurement_rate_hz": float((t_js.size - 1) / (t_js[-1] - t_js[0]))
        if t_js.size > 1 and t_js[-1] > t_js[0]
        else None,
        "period_median_us": float(np.median(per) * 1e6) if per.size else None,
        "period_jitter_std_us": float(np.std(per) * 1e6) if per.size else None,
        # by stamp, never negative: measurements the controller did not step on, and steps
        # whose measurement the bag lacks (lost by the recorder)
        "unanswered_measurements": len(set(pos) - {round(s * 1e9) for s in sig_t}),
        "steps_without_measurement_in_bag": int(np.count_nonzero(~ok)),
        "command_latency_at_recorder_p50_us": float(np.percentile(lat, 50) * 1e6)
        if lat.size
        else None,
        "command_latency_at_recorder_p99_us": float(np.percentile(lat, 99) * 1e6)
        if lat.size
        else None,
        "command_latency_at_recorder_max_us": float(np.max(lat) * 1e6) if lat.size else None,
    }
    return run


def recorded_parameters(bag: str | Path) -> dict[str, dict]:
    """The parameters ``flexlink record`` read from the running nodes, ``{node: {name:
    value}}`` (from the bag's metadata.yaml ``custom_data``); {} for a bag without them.
    """
    from flexlink_control.io.bagrecord import PARAMETERS_KEY

    return _custom_json(bag, PARAMETERS_KEY)


def recorded_losses(bag: str | Path) -> dict[str, dict]:
    """What ``flexlink record`` counted: ``{"lost": {topic: n}, "stored": {topic: n}}``; {} for
    a bag another recorder wrote.
    """
    from flexlink_control.io.bagrecord import LOSSES_KEY

    return _custom_json(bag, LOSSES_KEY)


def _custom_json(bag: str | Path, key: str) -> dict:
    import yaml

    try:
        info = yaml.safe_load((Path(bag) / "metadata.yaml").read_text())
        raw = (info["rosbag2_bagfile_information"].get("custom_data") or {}).get(key)
    except (OSError, KeyError, TypeError, AttributeError, yaml.YAMLError):
        return {}
    if not raw:
        return {}
    try:
        doc = json.loads(raw)
    except ValueError:
        return {}
    return doc if isinstance(doc, dict) else {}


#: how a recorded node is recognised: parameters only that node kind declares
_NODE_KINDS = {
    "fo_smc": ("observer.N", "observer.L", "surface.k1"),
    "plant_sim": ("initial_state", "noise_std", "timing"),
}


def recorded_parameter_files(bag: str | Path, out: str | Path) -> dict[str, tuple[Path, str]]:
    """The recorded fo_smc and plant_sim parameters as parameters files in ``out``
    (``fo_smc.recorded.yaml``, ``plant_sim.recorded.yaml``): ``{kind: (file, node)}``, for the
    kinds found. A node of a kind is recognised by its parameters (a renamed fo_smc too); with
    several, the one named like the kind. Only the package's own parameters are kept.
    """
    from flexlink_control.core.parameters.schema import (
        FO_SMC_NODE_PARAMS,
        FO_SMC_PARAMS,
        PLANT_NODE_PARAMS,
        PLANT_PARAMS,
    )
    from flexlink_control.core.params import dump_params_file

    schema = {
        "fo_smc": FO_SMC_PARAMS + FO_SMC_NODE_PARAMS,
        "plant_sim": PLANT_PARAMS + PLANT_NODE_PARAMS,
    }
    rec = recorded_parameters(bag)
    found = {}
    for kind, marks in _NODE_KINDS.items():
        nodes = [n for n, p in rec.items() if isinstance(p, dict) and all(m in p for m in marks)]
        if not nodes:
            continue
        node = next((n for n in nodes if n.rsplit("/", 1)[-1] == kind), sorted(nodes)[0])
        names = {spec.name for spec in schema[kind]}
        # a parameter the node has not set (an empty array: ROS gives it no type) is left to
        # its default
        params = {k: v for k, v in rec[node].items() if k in names and v is not None}
        f = Path(out) / f"{kind}.recorded.yaml"
        f.parent.mkdir(parents=True, exist_ok=True)
        f.write_text(
            f"# recorded by flexlink record from {node}'s parameter services at the run\n"
            + dump_params_file(params, kind)
        )
        found[kind] = (f, node)
    return found


def report(
    bag: str | Path,
    out: str | Path,
    *,
    overlay: bool = False,
    controller: str | None = None,
    plant: str | None = None,
    scenario: str | None = None,
    html: bool = False,
    animation: str | Path | None = None,
    overlay_delay: float | None = None,
    plan: str | Path | None = None,
) -> dict:
    """Figures and metrics.json from a bag; with ``overlay``, side by side with the offline
    simulation; with ``html`` also one self-contained report.html (``animation``: a GIF to embed
    too). ``overlay_delay``: the command delay of the offline run in periods (None: the plant
    file's ``delay``); a realtime run of plant_sim with ``command_timing: next_tick`` has 1.
    ``plan``: the plan file of a ``planned`` scenario.

    Parameters
    ----------
    bag : str or Path
        The bag directory.
    out : str or Path
        The folder written.
    overlay : bool
        Beside the offline simulation of the same design and plant.
    controller, plant : str, optional
        The parameters files of the offline run (default: those the bag recorded, else the shipped
        ones).
    scenario : str, optional
        The reference's scenario of the offline run (default: the controller file's).
    html : bool
        Also one self-contained report.html.
    animation : str or Path, optional
        A GIF to embed in the HTML report.
    overlay_delay : float, optional
        The offline run's command delay [periods] (None: the plant file's).
    plan : str or Path, optional
        The plan file of a planned move's offline run.
    """
    from flexlink_control.io.plotting import paper_figures
    from flexlink_control.sim.moves import split_moves
    from flexlink_control.sim.simulate import SETTLE_HOLD, Trajectory, metrics

    if animation is not None and not Path(animation).is_file():
        raise BagError(f"--embed: no file at {animation}")
    run = read_run(bag)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    # the parameters that ran, as the recorder read them, unless files are given
    sources = {}
    given = controller is not None and plant is not None
    rec = {} if given else recorded_parameter_files(bag, out)
    if controller is None and "fo_smc" in rec:
        controller = str(rec["fo_smc"][0])
        sources["controller"] = f"recorded from {rec['fo_smc'][1]} ({controller})"
    if plant is None and "plant_sim" in rec:
        plant = str(rec["plant_sim"][0])
        sources["plant"] = f"recorded from {rec['plant_sim'][1]} ({plant})"
    t = run["t"]
    tip = run.get("tip_true", run["theta_t"])
    tip = np.where(np.isfinite(tip), tip, run["theta_t"])
    have = np.isfinite(tip)  # judge only the samples the bag has (a recorder may lose some)
    tr = Trajectory(
        t=t[have],
        theta=run.get("theta", np.full_like(t, np.nan))[have],
        theta_c=run["theta_c"][have],
        theta_t=run["theta_t"][have],
        theta_d=run["theta_d"][have],
        sigma=run["sigma"][have],
        u=run["u"][have],
        u_raw=run["u_raw"][have],
        tip_true=tip[have],
    )
    unit = "N m"
    if controller is not None:  # a motor arm's command is a voltage
        from flexlink_control.core.parameters.config import ControllerConfig
        from flexlink_control.sim.loader import controller_params

        unit = ControllerConfig.from_params(controller_params(controller)).model.actuator.unit
    if tr.t.size < 2:
        raise BagError(
            f"bag {bag}: no controller step has its measurement in the bag "
            f"({t.size} steps recorded): the recorder lost them; nothing to judge"
        )
    m = metrics(tr, command_unit=unit)
    m["tip_source"] = "ground truth" if "tip_true" in run else "measured theta_t"
    if "tip_true" in run:  # a real driver has only the measured tip: judged by it too
        mm = metrics(tr, use_true_tip=False, command_unit=unit)
        m["measured_tip"] = {k: mm[k] for k in MEASURED_KEYS}
    # each move of the reference judged apart (a run of goals), by the measured tip
    m["moves_tip_source"] = "measured theta_t"
    m["moves"] = split_moves(tr.t, tr.theta_t, tr.theta_d, 1e-3, SETTLE_HOLD)
    m["samples_judged"] = int(tr.t.size)
    m["samples_missing"] = int(t.size - tr.t.size)
    m["missing_fraction"] = float((t.size - tr.t.size) / t.size) if t.size else 0.0
    m["timing"] = run["timing"]
    m["parameters"] = {
        "controller": sources.get("controller", controller or "the installed default"),
        "plant": sources.get("plant", plant or "the installed default"),
    }
    ov = None
    if overlay:
        ov, diff = _offline_overlay(run, controller, plant, scenario, overlay_delay, plan)
        m["offline_comparison"] = diff
    cols = tr.as_columns()
    if "theta" not in run:
        cols.pop("theta")
    figures = paper_figures(
        cols,
        out,
        title=f"ROS run{(', ' + scenario) if scenario else ''}",
        overlay=ov,
        u_max=float(np.max(np.abs(run["u"]))) or None,
    )
    jsonio.write(out / "metrics.json", m)
    if html:
        write_html(
            out / "report.html",
            m,
            figures + ([animation] if animation else []),
            bag=Path(bag),
            controller=controller,
            plant=plant,
            sources=sources,
        )
    return m


#: the metrics of the measured tip reported beside the ground truth's
MEASURED_KEYS = (
    "settling_time_1mrad",
    "settling_time_target_1mrad",
    "final_tip_error_rad",
    "max_overshoot_rad",
)


def _version() -> dict:
    """The package version and, in a git checkout, its commit."""
    import subprocess

    from flexlink_control import __version__

    root = Path(__file__).resolve().parents[2]  # io/, the package, the checkout
    try:
        r = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            timeout=5,
        )
        commit = r.stdout.strip() if r.returncode == 0 else "unknown (not a git checkout)"
    except (OSError, subprocess.TimeoutExpired):
        commit = "unknown (no git)"
    return {"version": __version__, "commit": commit}


def _table(rows) -> str:
    from html import escape

    body = "".join(
        f"<tr><th>{escape(str(k))}</th><td>{escape(_fmt(v))}</td></tr>" for k, v in rows
    )
    return f"<table>{body}</table>"


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


def write_html(
    path: str | Path,
    metrics: dict,
    figures: list,
    *,
    bag: Path,
    controller: str | None = None,
    plant: str | None = None,
    sources: dict | None = None,
) -> Path:
    """One self-contained report.html: the figures embedded (base64), the metrics and loop
    timing, the parameters of the design and plant (those ``flexlink record`` read from the
    running nodes, ``sources`` saying so, or the given files, else the shipped ones), the
    package version and commit.

    Parameters
    ----------
    path : str or Path
        The file written.
    metrics : dict
        The run's metrics.
    figures : list of Path
        The figures embedded.
    bag : Path
        The bag the report is of.
    controller, plant : str, optional
        The parameters files shown.
    sources : dict, optional
        Where the shown parameters came from.
    """
    import base64
    from html import escape

    from flexlink_control.sim.loader import controller_params, plant_params

    imgs = []
    for f in figures:
        f = Path(f)
        mime = "image/gif" if f.suffix.lower() == ".gif" else "image/png"
        data = base64.b64encode(f.read_bytes()).decode("ascii")
        imgs.append(
            f'<figure><img alt="{escape(f.stem)}" src="data:{mime};base64,{data}">'
            f"<figcaption>{escape(f.name)}</figcaption></figure>"
        )
    m = {k: v for k, v in metrics.items() if not isinstance(v, (dict, list))}
    timing = metrics.get("timing", {})
    measured = metrics.get("measured_tip", {})
    cols = ("start_rad", "goal_rad", "started_at", "settling_time_s", "planned_s")
    cols += ("overshoot_rad", "final_error_rad")
    moves = "".join(
        "<tr>" + "".join(f"<td>{escape(_fmt(mv.get(c)))}</td>" for c in cols) + "</tr>"
        for mv in metrics.get("moves", [])
    )
    moves = (
        "<h2>Moves (judged by the measured tip)</h2><table><tr>"
        + "".join(f"<th>{c}</th>" for c in cols)
        + f"</tr>{moves}</table>"
        if moves
        else ""
    )
    comp = metrics.get("offline_comparison", {})
    ver = _version()
    params = []
    sources = sources or {}
    for title, fn, given, key in (
        ("fo_smc parameters", controller_params, controller, "controller"),
        ("plant_sim parameters", plant_params, plant, "plant"),
    ):
        src = (
            sources.get(key)
            or given
            or (
                "the installed default (the bag holds no recorded parameters: not recorded by "
                "flexlink record, or the node was not running)"
            )
        )
        rows = sorted(fn(given).items())
        params.append(
            f"<details><summary>{escape(title)}: {escape(str(src))}</summary>"
            f"{_table(rows)}</details>"
        )
    css = (
        "body{font-family:sans-serif;max-width:1000px;margin:2em auto;color:#222}"
        "table{border-collapse:collapse;margin:0.5em 0}th,td{border:1px solid #ccc;"
        "padding:2px 8px;text-align:left;font-size:90%}img{max-width:100%}"
        "figure{margin:1em 0}"
    )
    doc = (
        "<!DOCTYPE html><html><head><meta charset='utf-8'>"
        f"<title>flexlink_control run report: {escape(bag.name)}</title>"
        f"<style>{css}</style></head><body>"
        f"<h1>flexlink_control run report</h1><p>bag: <code>{escape(str(bag))}</code></p>"
        f"<h2>Metrics</h2>{_table(m.items())}"
        + (f"<h2>By the measured tip</h2>{_table(measured.items())}" if measured else "")
        + moves
        + f"<h2>Loop timing</h2>{_table(timing.items())}"
        + (f"<h2>Against the offline simulation</h2>{_table(comp.items())}" if comp else "")
        + f"<h2>Figures</h2>{''.join(imgs)}"
        f"<h2>Parameters</h2>{''.join(params)}"
        f"<h2>Package</h2>{_table(ver.items())}"
        "</body></html>\n"
    )
    path = Path(path)
    path.write_text(doc)
    return path


def _offline_overlay(run: dict, controller, plant, scenario, delay=None, plan=None):
    from flexlink_control.sim.loader import Setup

    over = None if delay is None else {"delay": float(delay)}
    if scenario == "planned" and not plan:
        raise FlexlinkError("--scenario planned needs --plan FILE (the plan the run used)")
    setup = Setup.from_files(
        controller,
        plant,
        scenario=scenario or None,
        plant_overrides=over,
        controller_overrides={"reference.plan_file": str(plan)} if plan else None,
    )
    # with a delay given: fo_smc's loop against a driver (the observer fed the reported effort)
    tr = setup.run(float(run["t"][-1]), node_loop=delay is not None)
    n = min(tr.t.size, run["t"].size)
    cols = tr.as_columns()
    diff = {}
    for k, key_run in (
        ("theta_t", "tip_true" if "tip_true" in run else "theta_t"),
        ("u", "u"),
        ("sigma", "sigma"),
    ):
        a = run[key_run][:n]
        b = (tr.tip_true if k == "theta_t" else cols[k])[:n]
        ok = np.isfinite(a)
        if ok.any():
            i = int(np.argmax(np.abs(a[ok] - b[ok])))
            diff[f"max_abs_diff_{k}"] = float(np.abs(a[ok] - b[ok])[i])
            diff[f"at_t_{k}"] = float(run["t"][:n][ok][i])
    return cols, diff

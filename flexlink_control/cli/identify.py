"""``flexlink identify``: the table model of an arm from a recording (a bag or a CSV), and the
arm's parameters files.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from flexlink_control.io.recordings import COMMAND_TOPIC, arm_configs, load_recording
from flexlink_control.tools.identify import IdentificationError

__all__ = ["add_subcommand"]


def _say_identified(ident, a, motor: bool, say) -> None:
    """The identified model with its standard errors, one line per mode."""
    import math

    for i in range(ident.nmodes):
        se = ident.stderr
        say(
            f"  mode {i + 1}: {ident.omega[i] / (2 * math.pi):.4f} Hz "
            f"(omega {ident.omega[i]:.4f} +- {se['omega'][i]:.2g} rad/s), zeta "
            f"{ident.zeta[i]:.4f} +- {se['zeta'][i]:.2g}, phi'(0) {ident.phi_prime_0[i]:.4f}, "
            f"phi(l) {ident.phi_tip[i]:.4f}"
        )
    ab = ident.above
    for i in range(ident.nabove):
        se = ab["stderr"]
        say(
            f"  mode {ident.nmodes + i + 1} (above --modes {ident.nmodes}"
            + (", in the arm's files" if a.configs and not a.no_modes_above else "")
            + f"): {ab['omega'][i] / (2 * math.pi):.4f} Hz (omega {ab['omega'][i]:.4f} +- "
            f"{se['omega'][i]:.2g} rad/s), zeta {ab['zeta'][i]:.4f} +- {se['zeta'][i]:.2g}, "
            f"phi'(0) {ab['phi_prime_0'][i]:.4f}, phi(l) {ab['phi_tip'][i]:.4f}"
        )
    if motor and a.inertia is None:
        say(f"  J per volt {ident.J:.6g} +- {ident.stderr['J']:.2g} kg m^2 / (N m/V)")
    else:
        say(f"  J {ident.J:.6g} +- {ident.stderr['J']:.2g} kg m^2")
    sn = ident.sensor_noise(a.tip_signal)
    say(
        "  sensor noise (the white part of the fit's residuals, an encoder's step / sqrt 12 at "
        f"least): hub {sn[0]:.3g} rad, tip channel {sn[1]:.3g}"
        + (" (verify.sensor_noise in the fo_smc.yaml below: tune weighs it)" if a.configs else "")
    )
    if motor:
        mo = ident.extra["motor"]
        say(
            f"  motor gain {mo['gain_N_m_per_V']:.6g} +- {mo['gain_stderr']:.2g} N m/V, damping "
            f"{mo['damping_N_m_s_per_rad']:.6g} +- {mo['damping_stderr']:.2g} N m s/rad"
        )


def _validated(a, ident, say) -> dict:
    """The model on ``--validate``'s recording (not used in the fit), said in one line (a
    WARNING when a channel's rms residual is beyond VALIDATION_RMS_RATIO times the fit's).
    """
    from flexlink_control.tools.identify.validation import VALIDATION_RMS_RATIO, validate

    rec, _ = load_recording(
        a.validate, uniform=a.uniform, command_topic=a.command_topic, span=a.validate_span
    )
    if a.tip_signal == "deflection":
        rec = dataclasses.replace(rec, theta_t=rec.theta_c + rec.theta_t)
    v = validate(ident, rec)
    v["recording"] = str(a.validate)
    vaf, rms, ratio = v["vaf_percent"], v["rms_residual_rad"], v["rms_ratio"]
    line = (
        f"validation on {a.validate} ({v['samples']} samples, not used in the fit): VAF "
        f"{vaf['theta_c']:.4f} % (hub), {vaf['theta_t']:.4f} % (tip); rms residual hub "
        f"{rms['theta_c']:.3g} rad, tip {rms['theta_t']:.3g} ({ratio['theta_c']:.2f}x and "
        f"{ratio['theta_t']:.2f}x the fit's)"
    )
    if v["worse"]:
        line = (
            f"WARNING: {line}: the model explains the arm worse than on the data it was fitted "
            f"to (beyond {VALIDATION_RMS_RATIO:g}x on a channel): a mode, friction or a drift the "
            "second recording shows; excite longer or wider, or ask for more modes"
        )
    say(line)
    return v


def _friction_run(a):
    """The hub friction from a friction experiment's recording (``--friction``), fitted before
    the long identification (a wrong file is said at once); it replaces the excitation fit's
    (whose data cannot tell the dry friction apart), breakaway included.
    """
    from flexlink_control.tools.identify import quantum
    from flexlink_control.tools.identify.friction import fit_friction

    rec, _ = load_recording(a.friction, uniform=a.uniform, command_topic=a.command_topic)
    try:
        return fit_friction(
            rec.t, rec.theta_c, rec.u, quantum=quantum(rec.theta_c), theta_t=rec.theta_t
        )
    except ValueError as e:
        raise IdentificationError(f"{a.friction}: {e}") from None


def _header(a, ident, motor: bool) -> str:
    """The generated files' first lines: the command that made them and the fit's quality."""
    opts = (
        "".join(
            f" --{k.replace('_', '-')} {v:g}"
            if isinstance(v, float)
            else f" --{k.replace('_', '-')} {v}"
            for k, v in (
                ("actuator", a.actuator if motor else None),
                ("inertia", a.inertia),
                ("tip_signal", a.tip_signal if a.tip_signal != "angle" else None),
            )
            if v is not None
        )
        + (" --no-friction" if a.no_friction else "")
        + (f" --friction {a.friction}" if a.friction else "")
    )
    header = (
        f"# identified by: flexlink identify {a.data} --modes {a.modes} --length {a.length:g}"
        f"{opts}\n"
        f"# {ident.samples} samples, VAF {ident.vaf['theta_c']:.4f} % (hub) "
        f"{ident.vaf['theta_t']:.4f} % (tip); a fragment for any node (/**)\n"
    )
    return header


def _write_configs(a, ident, rec, header: str, doc: dict, say) -> None:
    """``--configs``: the arm's fo_smc.yaml, plant_sim.yaml and model.json."""
    from flexlink_control.core import jsonio
    from flexlink_control.core.params import dump_params_file
    from flexlink_control.sim.loader import controller_params, plant_params

    d = Path(a.configs)
    d.mkdir(parents=True, exist_ok=True)
    c, p = arm_configs(
        ident,
        controller_params(a.controller),
        plant_params(a.plant),
        a.tip_signal,
        start=(float(rec.theta_c[0]), float(rec.theta_t[0])),
        above=not a.no_modes_above,
    )
    (d / "fo_smc.yaml").write_text(header + dump_params_file(c, "fo_smc"))
    (d / "plant_sim.yaml").write_text(header + dump_params_file(p, "plant_sim"))
    jsonio.write(d / "model.json", doc)
    say(
        f"wrote {d / 'fo_smc.yaml'}, {d / 'plant_sim.yaml'} and {d / 'model.json'}; next: "
        f"flexlink tune {d / 'fo_smc.yaml'} --out {d / 'fo_smc.yaml'}"
    )


def _recording(a, say):
    """The recording to identify, and what its loading found (said: measurements no command
    answered); a deflection channel made the tip angle.
    """
    rec, info = load_recording(
        a.data, uniform=a.uniform, command_topic=a.command_topic, span=a.span
    )
    if info.get("unanswered"):
        say(f"{info['unanswered']} of {info['used']} measurements had no command: torque held")
    if a.tip_signal == "deflection":  # a strain gauge's alpha: theta_t = theta_c + alpha
        rec = dataclasses.replace(rec, theta_t=rec.theta_c + rec.theta_t)
    return rec, info


def cmd_identify(a) -> int:
    import sys

    from flexlink_control.core import jsonio
    from flexlink_control.core.params import dump_params_file
    from flexlink_control.tools.identify import identify

    def say(msg: str) -> None:
        if not a.quiet:
            print(msg, file=sys.stderr, flush=True)

    rec, info = _recording(a, say)
    fric = _friction_run(a) if a.friction else None
    motor = a.actuator == "dc_motor"
    if a.inertia is not None and not motor:
        raise IdentificationError("--inertia splits a motor's gain off: give --actuator dc_motor")
    ident = identify(
        rec,
        a.modes,
        a.length,
        extra_modes=a.extra_modes,
        delay=a.delay,
        motor=motor,
        inertia=a.inertia,
        friction=not a.no_friction,
        progress=say,
    )
    if fric is not None:
        ident.extra["hub_friction"] = fric.as_dict()
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    header = _header(a, ident, motor)
    out.write_text(header + dump_params_file(ident.params(), "/**"))
    say(f"wrote {out}")
    _say_identified(ident, a, motor, say)
    if fric is not None:
        say("  in the files, in place of the fit's: " + fric.summary())
    doc = dict(ident.to_json(), recording=info)
    if a.validate:
        doc["validation"] = _validated(a, ident, say)
    if a.plots:
        from flexlink_control.io.plotting import identification_figures

        for f in identification_figures(rec, ident, a.plots):
            say(f"wrote {f}")
    if a.configs:
        _write_configs(a, ident, rec, header, doc, say)
    if a.json:
        print(jsonio.dumps(doc))
    return 0


def _span(text: str) -> tuple[float, float]:
    import argparse

    try:
        a, b = (float(x) for x in text.split(":"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not A:B (seconds, A < B)") from None
    if not (0.0 <= a < b):
        raise argparse.ArgumentTypeError(f"{text!r}: needs 0 <= A < B")
    return a, b


def add_subcommand(sub) -> None:
    """Register the subcommand on the ``flexlink`` parser's subparsers.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The subparsers of ``flexlink``.
    """
    p = sub.add_parser(
        "identify",
        help="the arm's table model (J, omega, zeta, phi'(0), phi(l)) from a bag or CSV "
        "recording of torque and both angles",
    )
    p.add_argument("data", help="rosbag2 directory, or CSV with columns t, u, theta_c, theta_t")
    p.add_argument("--modes", type=int, required=True, help="flexible modes to identify")
    p.add_argument("--length", type=float, required=True, help="link length l [m]")
    p.add_argument("--out", required=True, help="parameters-file fragment to write (model.*)")
    p.add_argument(
        "--json", action="store_true", help="print the model, standard errors and fit quality"
    )
    p.add_argument(
        "--configs",
        help="also write fo_smc.yaml, plant_sim.yaml and model.json for this arm into this "
        "directory (from --controller / --plant, default the installed ones)",
    )
    p.add_argument("--controller", help="fo_smc parameters file to start --configs from")
    p.add_argument("--plant", help="plant_sim parameters file to start --configs from")
    p.add_argument(
        "--extra-modes",
        type=int,
        default=2,
        help="modes above the requested ones fitted too when the data shows them (default 2)",
    )
    p.add_argument(
        "--validate",
        metavar="RECORDING",
        help="another recording of the arm (a bag or a CSV; a second excitation, a move): the "
        "model fitted here driven by its torque, its VAF and rms residual beside the fit's "
        "(model.json: validation)",
    )
    p.add_argument(
        "--validate-span",
        type=_span,
        metavar="A:B",
        help="--validate's samples from A to B seconds after its first",
    )
    p.add_argument(
        "--no-modes-above",
        action="store_true",
        help="--configs: the arm's model with the requested modes only (default: with the "
        "fitted modes above them that the recording determines, which a planned move and "
        "flexlink simulate need)",
    )
    p.add_argument(
        "--uniform",
        action="store_true",
        help="the arm was sampled on a steady clock and only the stamps jitter (software "
        "stamps, plant_sim in real time): use the median step",
    )
    p.add_argument(
        "--span",
        type=_span,
        metavar="A:B",
        help="identify only the samples from A to B seconds after the first (a stretch without "
        "gaps)",
    )
    p.add_argument(
        "--delay",
        type=float,
        default=None,
        help="samples the recorded torque acts late (default: estimated, 0..2)",
    )
    p.add_argument(
        "--actuator",
        choices=("torque", "dc_motor"),
        default="torque",
        help="what the recorded command is: torque, or a DC motor's voltage (its gain and "
        "damping are estimated with the modes; default torque)",
    )
    p.add_argument(
        "--inertia",
        type=float,
        help="with --actuator dc_motor: the arm's known total inertia J [kg m^2] (servo and "
        "link), which splits the gain [N m/V] off the per-volt model",
    )
    p.add_argument(
        "--no-friction",
        action="store_true",
        help="do not fit the hub's Coulomb and viscous friction with the modes (by default "
        "they are: without them a hub that sticks shows as modal damping)",
    )
    p.add_argument(
        "--friction",
        metavar="BAG",
        help="the hub friction from a recording of the friction experiment (excite with "
        "config/excite_friction.yaml): Coulomb, viscous and breakaway, in place of the "
        "excitation fit's (which cannot tell the dry friction apart)",
    )
    p.add_argument(
        "--tip-signal",
        choices=("angle", "deflection"),
        default="angle",
        help="what the tip joint carries: angle, or the deflection alpha = theta_t - theta_c "
        "(a strain gauge; default angle)",
    )
    p.add_argument(
        "--command-topic",
        default=COMMAND_TOPIC,
        help=f"the bag's command topic (default {COMMAND_TOPIC}; a voltage interface's, for "
        "example /voltage_controller/commands)",
    )
    p.add_argument(
        "--plots",
        metavar="DIR",
        help="write frf.png (measured against fitted frequency response of hub and tip, with "
        "the coherence) and residuals.png (residuals and their autocorrelation) into DIR",
    )
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_identify)

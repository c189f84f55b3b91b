"""``flexlink plan``: the minimum-time rest-to-rest move of the arm's model."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from flexlink_control.cli.common import add_config_argument, print_json
from flexlink_control.core.errors import ConfigError, FlexlinkError

__all__ = ["add_subcommand", "cmd_plan"]


def _scales(text: str | None) -> tuple[float, ...]:
    if not text:
        return ()
    try:
        return tuple(float(v) for v in text.split(","))
    except ValueError:
        raise FlexlinkError(f"--robust must be comma-separated numbers; got {text!r}") from None


def _payload_truths(a: argparse.Namespace, params: dict, modes: int) -> dict:
    """``--robust-payload``'s truths by label
    (:func:`~flexlink_control.core.parameters.config.payload_truths`).
    """
    from flexlink_control.core.parameters.config import payload_truths

    if not a.robust_payload:
        return {}
    try:
        masses = [float(v) for v in a.robust_payload.split(",")]
    except ValueError:
        raise FlexlinkError(
            f"--robust-payload must be comma-separated masses [kg]; got {a.robust_payload!r}"
        ) from None
    try:
        return payload_truths(params, masses, modes)
    except ConfigError as exc:
        raise FlexlinkError(f"--robust-payload: {exc}") from None


def _say_residuals(plan, robust: tuple, payloads: dict) -> None:
    """The plan's residual tip vibration on its robust truths, a line each kind."""
    if robust:
        vib = ", ".join(
            f"x{s:g}: {plan.residual[f'tip_vibration_x{s:g}'] * 1e3:.3g} mrad" for s in robust
        )
        print(f"  residual tip vibration on the frequency-scaled truths: {vib}")
    if payloads:
        vib = ", ".join(
            f"{k}: {plan.residual[f'tip_vibration_{k}'] * 1e3:.3g} mrad" for k in payloads
        )
        print(
            f"  residual tip vibration with the payloads: {vib} (the rigid end moves with the "
            "inertia: the feedback's part)"
        )


def _plan_move_args(a: argparse.Namespace, cfg) -> tuple[float, float]:
    """The move of ``flexlink plan``: from the plant's initial angle (or --start) to the
    reference's target (or --target).
    """
    from flexlink_control.core.parameters.config import PlantConfig
    from flexlink_control.sim.loader import plant_params

    start = a.start
    if start is None:
        start = PlantConfig.coerce(plant_params(a.plant)).start_angle
    target = cfg.reference.target if a.target is None else a.target
    for name, v in (("--start", start), ("--target", target)):
        if not math.isfinite(v):
            raise FlexlinkError(f"{name} must be a finite angle; got {v!r}")
    return start, target


def cmd_plan(a: argparse.Namespace) -> int:
    """Plan the minimum-time move of the arm's model and write the plan file.

    Parameters
    ----------
    a : argparse.Namespace
        The parsed arguments.
    """
    from flexlink_control.core.parameters.config import ControllerConfig
    from flexlink_control.core.planning import plan_for
    from flexlink_control.sim.loader import controller_params

    params = controller_params(a.config)
    cfg = ControllerConfig.coerce(params)
    modes = a.modes or max(cfg.design_modes, cfg.verify.truth_modes)
    if modes < cfg.design_modes:
        raise FlexlinkError(f"--modes must be at least the design model's {cfg.design_modes}")
    start, target = _plan_move_args(a, cfg)
    robust = _scales(a.robust)
    payloads = _payload_truths(a, params, modes)

    def progress(h, ok):
        if not a.quiet:
            word = "feasible" if ok else "infeasible"
            print(f"  {h:.3f} s: {word}", file=sys.stderr, flush=True)

    # margin and rate limit: the config's (plan_for) unless given; --rate-limit is per second
    kw = dict(modes=modes, vibration_tol=a.vibration_tol, max_horizon=a.max_horizon)
    if a.rate_limit is not None:
        kw["rate_limit"] = a.rate_limit * cfg.dt
    plan = plan_for(
        cfg,
        start,
        target,
        margin=a.margin,
        robust_scales=robust,
        robust_truths=payloads,
        progress=progress,
        **kw,
    )
    margin = plan.margin
    prices = []
    if margin > 0.0 or robust or payloads:  # what the margin and the robustness cost
        full = plan_for(cfg, start, target, margin=0.0, **kw)
        prices.append(f"at full torque, nominal only: {full.horizon:.3f} s")
        if margin > 0.0 and (robust or payloads):
            nom = plan_for(cfg, start, target, margin=margin, **kw)
            prices.append(f"with the margin, nominal only: {nom.horizon:.3f} s")
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    plan.save(out)
    figure = None
    if not a.no_figures:
        from flexlink_control.io.plotting import plan_figure

        figure = plan_figure(plan, out.with_suffix(".png"))
    doc = plan.to_dict()
    summary = {k: v for k, v in doc.items() if k not in ("u", "x", "model")}
    summary.update(modes=modes, file=str(out), figure=str(figure) if figure else None)
    if a.json:
        print_json(summary)
        return 0
    print(
        f"minimum-time move {start:.6g} -> {target:.6g} rad of the {modes}-mode model: "
        f"{plan.horizon:.3f} s at |u| <= {plan.u_limit:.4g} {plan.modal.actuator.unit} (rigid "
        "bang-bang bound "
        f"{plan.rigid_bound:.3f} s); {plan.lp_solves} LPs in {plan.solve_seconds:.2f} s"
    )
    _say_residuals(plan, robust, payloads)
    for line in prices:
        print(f"  {line}")
    print(f"  wrote {out}" + (f" and {figure}" if figure else ""))
    return 0


def add_subcommand(sub) -> None:
    """Register the subcommand on the ``flexlink`` parser's subparsers.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The subparsers of ``flexlink``.
    """
    p = sub.add_parser(
        "plan",
        help="the minimum-time rest-to-rest move of the arm's model (LP per horizon, HiGHS): a "
        "plan file for reference.mode planned, and a figure",
    )
    add_config_argument(p)
    p.add_argument(
        "--start",
        type=float,
        help="start angle [rad] (default: the plant file's initial angle)",
    )
    p.add_argument("--plant", help="plant_sim parameters file for the default start")
    p.add_argument("--target", type=float, help="target angle [rad] (default: reference.target)")
    p.add_argument(
        "--margin",
        type=float,
        default=None,
        help="plan within u_max (1 - margin), so that the feedback keeps authority (default: the "
        "config's reference.plan_margin, 0.2 in the shipped ones; docs/design.md)",
    )
    p.add_argument(
        "--rate-limit",
        type=float,
        help="largest torque rate [N m/s] (default: the config's control.rate_limit, which is per "
        "period, times rate_hz; none if it has none)",
    )
    p.add_argument(
        "--robust",
        metavar="SCALES",
        help="also end with the tip's vibration within --vibration-tol on the models with the "
        "frequencies scaled so, e.g. 0.9,1.1",
    )
    p.add_argument(
        "--robust-payload",
        metavar="MASSES",
        help="also end with the tip's vibration within --vibration-tol on the arm with each of "
        "these tip masses [kg], e.g. 0,0.05 (model.source physics)",
    )
    p.add_argument(
        "--vibration-tol",
        type=float,
        default=1e-4,
        help="residual tip vibration allowed on the --robust and --robust-payload models [rad] "
        "(default 1e-4)",
    )
    p.add_argument(
        "--modes",
        type=int,
        default=0,
        help="modes of the model planned on (default: verify.truth_modes, else the design's)",
    )
    p.add_argument("--max-horizon", type=float, default=20.0, help="longest move searched [s]")
    p.add_argument("--out", required=True, help="the plan file (JSON)")
    p.add_argument("--no-figures", action="store_true")
    p.add_argument("--json", action="store_true")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_plan)

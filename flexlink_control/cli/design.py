"""``flexlink design``: build and verify a design from a parameters file."""

from __future__ import annotations

import argparse
import math

import numpy as np

from flexlink_control.cli.common import print_json

__all__ = ["add_subcommand", "cmd_design"]


def cmd_design(a: argparse.Namespace) -> int:
    """Build and verify a design; print its report (JSON); exit 3 if it is refused.

    Parameters
    ----------
    a : argparse.Namespace
        The parsed arguments.
    """
    from flexlink_control.core.assembly import build_design
    from flexlink_control.core.guards.holding import allowed_periods, periods_words
    from flexlink_control.core.parameters.config import ControllerConfig
    from flexlink_control.sim.loader import controller_params

    params = controller_params(a.config)
    d = build_design(params)
    rep = d.report()
    rep["minimum_time_move"] = _minimum_time(params, a.plant)
    if a.json:
        print_json(rep)
    else:
        r = rep["residuals"]
        print(
            f"valid FO-SMC design: observer order {rep['observer_order']}, design model "
            f"{rep['design_modes']} modes, dt = {d.dt:g} s"
        )
        print(
            f"  Gamma B = {rep['Gamma_B']:.6g}; sliding poles "
            f"{np.round(d.sliding_poles, 3).tolist()}"
        )
        print(f"  condition 1: spectral radius of N = {r['condition_1_N_spectral_radius']:.6f}")
        print(
            f"  condition 2: |T A - N T - L C| = {r['condition_2_sylvester_residual']:.2e} "
            "(relative)"
        )
        print(f"  condition 3: |H - T B|         = {r['condition_3_input_residual']:.2e}")
        print(f"  condition 4: |F - G C - D T|   = {r['condition_4_output_residual']:.2e}")
        print(
            f"  condition 5: v = {rep['observer_order']} >= rank(F - G C) = "
            f"{r['condition_5_rank_F_minus_GC']}"
        )
        print(f"  cond([C; T]) = {r['cond_C_T']:.3g}")
        print(
            f"  closed loop spectral radius: design model {d.rho_design:.6f}, "
            f"{d.truth_modes}-mode truth {d.rho_truth:.6f}"
            if d.rho_truth
            else f"  closed loop spectral radius: design model {d.rho_design:.6f}"
        )
        print(f"  command one period late: closed loop spectral radius {d.rho_delay:.6f}")
        later = " / ".join(f"{r:.6f}" for r in d.rho_delays[1:])
        # ("two / three": the delays checked beyond one, from the radii themselves)
        names = " / ".join(periods_words(n).split()[0] for n in range(2, len(d.rho_delays) + 1))
        print(
            f"  command {names} periods late: {later} (the loop's hold allows answers "
            f"{periods_words(allowed_periods(d.late_periods))} beyond the one in time)"
        )
        ccfg = ControllerConfig.coerce(params)
        unit = ccfg.model.actuator.unit
        print(
            f"  measurement noise to command (H2, linear loop): {d.noise.hub:.4g} (hub), "
            f"{d.noise.tip:.4g} (tip) {unit} per rad; 1 mrad white noise on both: command std "
            f"{d.noise.torque_std(1e-3):.3g} {unit}"
        )
        if ccfg.verify.noisy_sensors:
            sn, um = ccfg.verify.sensor_noise, ccfg.control.u_max
            print("  " + d.noise.describe_at(sn, um, unit))
        mt = rep["minimum_time_move"]
        print(
            f"  minimum-time move {mt['start']:.6g} -> {mt['target']:.6g} rad at |u| <= "
            f"{mt['u_max']:g} {unit}"
            + ("" if mt["rate_limit"] is None else f", {mt['rate_limit']:g} {unit} per period")
            + f": {mt['flexible_s']:.3f} s for the {mt['modes']}-mode model "
            f"(flexlink plan), rigid bang-bang bound {mt['rigid_s']:.3f} s"
        )
        print(f"  saturation: {d.gain_scan_summary()}")
        print(f"  hub friction: {d.friction_scan_summary()}")
        ctl = ccfg.control
        if ctl.dither_amplitude > 0.0:
            print(
                f"  dither: {ctl.dither_amplitude:g} {unit} at {ctl.dither_frequency:g} Hz in the "
                "command: a hub whose breakaway torque is below it does not stick"
                + ("" if d.friction_scan.stable else " (but the scan above predicts hunting)")
            )
            if ctl.friction_compensation > 0.0:
                print(
                    f"  friction compensation: {ctl.friction_compensation:g} {unit} of Coulomb "
                    "friction on the hub rate measured over a dither period (an arm with much "
                    "less friction than this hunts: flexlink identify measures it)"
                )
        elif d.friction_scan.stable:
            print(
                "  a hub that sticks (Coulomb friction, stiction) can still hunt near rest: "
                "control.dither_amplitude about 2x its breakaway torque stops it (docs/design.md)"
            )
        if d.darouach.feasible is False:
            ev = ", ".join(
                f"{z.real:.5g}" + (f"{z.imag:+.3g}j" if abs(z.imag) > 1e-12 else "")
                for z in d.darouach.unstable_eigenvalues
            )
            print(
                f"  no stable order-{int(np.linalg.matrix_rank(d.F))} observer exists for this F "
                f"(Darouach 2000: the unique N has unstable eigenvalue(s) {ev})"
            )
    return 0


def _minimum_time(params: dict, plant_file: str | None) -> dict:
    """The arm's minimum-time rest-to-rest move (the plant file's initial angle to the
    reference's target, full torque) beside the rigid body's bang-bang time.
    """
    from flexlink_control.core.parameters.config import ControllerConfig, PlantConfig
    from flexlink_control.core.planning import plan_for
    from flexlink_control.sim.loader import plant_params

    cfg = ControllerConfig.coerce(params)
    start = PlantConfig.coerce(plant_params(plant_file)).start_angle
    p = plan_for(cfg, start, cfg.reference.target, margin=0.0)
    return {
        "start": start,
        "target": cfg.reference.target,
        "u_max": cfg.control.u_max,
        "rate_limit": None if math.isinf(p.rate_limit) else p.rate_limit,
        "modes": p.modes,
        "flexible_s": p.horizon,
        "rigid_s": p.rigid_bound,
    }


def add_subcommand(sub) -> None:
    """Register the subcommand on the ``flexlink`` parser's subparsers.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The subparsers of ``flexlink``.
    """
    p = sub.add_parser("design", help="build and verify a design from a parameters file")
    p.add_argument(
        "config",
        nargs="?",
        help="fo_smc parameters file (default: the installed config/fo_smc.yaml)",
    )
    p.add_argument(
        "--plant",
        help="plant_sim parameters file whose initial angle starts the minimum-time move",
    )
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_design)

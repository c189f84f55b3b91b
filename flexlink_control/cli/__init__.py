"""The ``flexlink`` command line tool.

Subcommands: ``modal``, ``design``, ``tune``, ``robustness``, ``plan``, ``simulate``, ``record``,
``report``, ``doctor`` (will the real-time loop hold on this machine?).  Errors in the input
are reported in one line on stderr with exit status 2; a design that is invalid or infeasible
exits with status 3.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

from flexlink_control.core import jsonio
from flexlink_control.core.errors import ConfigError, DesignError, FlexlinkError

__all__ = ["main"]

EXIT_INPUT = 2
EXIT_DESIGN = 3


def say(msg: str) -> None:
    """A line of progress or a result on stderr (stdout carries the JSON or the file)."""
    print(msg, file=sys.stderr, flush=True)


def _print_json(obj) -> None:
    print(jsonio.dumps(obj))


# ----------------------------------------------------------------------------
def cmd_modal(a: argparse.Namespace) -> int:
    from flexlink_control.core.model import PhysicalParams, compute_modes

    p = PhysicalParams(
        rho=a.rho, length=a.length, EI=a.EI, J0=a.J0, m_p=a.mp, J_p=a.Jp, zeta=a.zeta
    )
    md = compute_modes(p, a.modes)
    out = {
        "beta": md.beta.tolist(),
        "beta_l": (md.beta * p.length).tolist(),
        "omega": md.omega.tolist(),
        "phi_prime_0": md.phi_prime_0.tolist(),
        "phi_tip": md.phi_tip.tolist(),
        "J": p.total_inertia,
    }
    if a.json:
        _print_json(out)
    else:
        print(f"J = {p.total_inertia:.6g} kg m^2")
        slope = "phi_i'(0)"  # the mode shape's slope at the hub
        print(f"{'mode':>4} {'beta l':>10} {'omega [rad/s]':>14} {slope:>12} {'phi_i(l)':>12}")
        for i in range(md.nmodes):
            print(
                f"{i + 1:>4} {md.beta[i] * p.length:>10.5f} {md.omega[i]:>14.4f} "
                f"{md.phi_prime_0[i]:>12.5f} {md.phi_tip[i]:>12.5f}"
            )
    return 0


def cmd_design(a: argparse.Namespace) -> int:
    from flexlink_control.core.assembly import build_design
    from flexlink_control.core.config import ControllerConfig
    from flexlink_control.sim.loader import controller_params

    params = controller_params(a.config)
    d = build_design(params)
    rep = d.report()
    rep["minimum_time_move"] = _minimum_time(params, a.plant)
    if a.json:
        _print_json(rep)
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
    from flexlink_control.core.config import ControllerConfig, PlantConfig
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


def cmd_existence(a: argparse.Namespace) -> int:
    from flexlink_control.core.assembly import build_design
    from flexlink_control.core.design import smallest_feasible_order
    from flexlink_control.sim.loader import controller_params

    params = controller_params(a.config)
    d = build_design(params, check_truth=False)
    om = d.observer_model  # with the disturbance state when the observer estimates one
    rep = smallest_feasible_order(om.discretize(d.dt)[0], om.C, d.Fo, tries=a.tries)
    _print_json(rep)
    return 0


def _tune_search(a: argparse.Namespace, problem: tuple, common: dict):
    """The observer search of ``flexlink tune``: here, or on a Dask cluster (``--cluster``),
    with its progress on stderr.
    """
    from flexlink_control.tools.tuning import tune_observer

    budget = f" of {a.time_budget:g} s" if math.isfinite(a.time_budget) else ""

    def progress(i, f, best):
        if not a.quiet:
            say(f"restart {i + 1}/{a.restarts}: cost {f:.6f} (best {best:.6f})")

    def heartbeat(i, seconds, best, evals):
        say(
            f"  restart {i + 1}/{a.restarts}: {seconds:.0f} s{budget}, lowest cost so far "
            f"{best:.6f}, {evals} evaluations"
        )

    if a.cluster is None:
        hb = None if a.quiet else heartbeat
        return tune_observer(*problem, progress=progress, heartbeat=hb, **common)
    from flexlink_control.sim.parallel import WorkPool
    from flexlink_control.tools.tuning import tune_distributed

    def finished(done, total):
        if not a.quiet:
            say(f"restarts finished: {done}/{total}")

    with WorkPool(a.cluster) as pool:
        if not a.quiet:
            say(
                f"{a.restarts} restarts on {pool.where}, each to convergence (at most "
                f"{a.time_budget:g} s)"
            )
        return tune_distributed(pool, *problem, progress=finished, **common)


def _tune_objective(a: argparse.Namespace, cfg):
    """The cost of ``flexlink tune``: the design's requirements with the command line's
    weights, said on stderr.
    """
    from flexlink_control.tools.tuning import TuneObjective

    objective = TuneObjective.for_design(
        cfg.verify,
        cfg.control.u_max,
        noise_weight=a.noise_weight,
        friction_weight=a.friction_weight,
        offset_max=a.max_disturbance_offset,
        rho_max=a.rho_max,
    )
    if not a.quiet:
        say(f"noise in the cost: {objective.noise.why}")
        if a.rho_max is not None:
            say(f"every scaled truth's spectral radius held below {a.rho_max:g} in the cost")
        if a.friction_weight is None and objective.w_friction:
            say(
                f"friction weight {objective.w_friction:g} in the cost "
                "(verify.require_friction_stable is set)"
            )
    return objective


def _tune_start(a: argparse.Namespace, cfg):
    """The first restart's start: the config's N and L (``--start-from-config`` insists on
    it), or None for random starts.
    """
    from flexlink_control.tools.tuning import warm_start

    if a.no_warm_start:
        return None
    start, why = warm_start(cfg.observer, cfg.dt)
    if why is not None:
        if a.start_from_config:
            raise FlexlinkError(f"--start-from-config: {why}")
        say(f"warm start skipped ({why}): random starts")
    return start


#: tune warns when the command's std at the declared sensor noise exceeds this share of u_max
NOISE_WARN_SHARE = 0.10


def _tune_finish(a: argparse.Namespace, cfg, params: dict, res, objective) -> int:
    """Check the tuned design as ``flexlink design`` and fo_smc will, say its noise, write it."""
    from flexlink_control.core.assembly import build_design
    from flexlink_control.core.params import dump_params_file

    radii = ", ".join(f"x{k:g}: {v:.6f}" for k, v in dict(res.rho).items())
    say(
        f"spectral radii by frequency scale: {radii}; cond([C; T]) = {res.cond_CT:.3g}; "
        f"{res.evaluations} evaluations in {res.seconds:.1f} s"
    )
    try:
        tuned = build_design(params)
    except DesignError as exc:
        say(
            f"flexlink tune: no design met the requirements in {res.seconds:.0f} s: {exc}. "
            "Relax: a longer --time-budget or more --restarts, a slower surface "
            "(surface.auto_speed, surface.k1), or the failed verify.* requirement"
        )
        return EXIT_DESIGN
    unit = cfg.model.actuator.unit
    say(
        f"command noise under 1 mrad white noise on both angles: "
        f"{tuned.noise.torque_std(1e-3):.3g} {unit} ({objective.noise.why})"
    )
    if cfg.verify.noisy_sensors:
        say(tuned.noise.describe_at(cfg.verify.sensor_noise, cfg.control.u_max, unit))
        share = tuned.noise.at(*cfg.verify.sensor_noise) / cfg.control.u_max
        if share > NOISE_WARN_SHARE:
            say(
                f"WARNING: at the declared sensor noise the command's std is {100 * share:.0f} % "
                f"of u_max (more than {100 * NOISE_WARN_SHARE:.0f} %): the torque will chatter "
                "and saturate; check verify.sensor_noise (flexlink identify's estimate includes "
                "misfit), filter the sensors, or tune with a larger noise weight (docs/design.md, "
                "'Noise-aware tuning')"
            )
    text = dump_params_file(params, "fo_smc")
    if a.out:
        Path(a.out).write_text(text)
        say(f"wrote {a.out}")
    else:
        print(text)
    return 0


def cmd_tune(a: argparse.Namespace) -> int:
    from flexlink_control.core.assembly import design_problem
    from flexlink_control.core.config import ControllerConfig
    from flexlink_control.core.design import disturbance_functional
    from flexlink_control.core.params import merge_defaults
    from flexlink_control.core.schema import FO_SMC_PARAMS
    from flexlink_control.sim.loader import controller_params
    from flexlink_control.tools.tuning import NLCodec, SearchOptions

    if a.restarts < 1:
        raise FlexlinkError(f"--restarts must be >= 1; got {a.restarts}")
    if not a.time_budget > 0:
        raise FlexlinkError(f"--time-budget must be positive; got {a.time_budget}")
    if a.rho_max is not None and not 0.0 < a.rho_max < 1.0:
        raise FlexlinkError(f"--rho-max must be in (0, 1); got {a.rho_max}")
    params = merge_defaults(FO_SMC_PARAMS, controller_params(a.config))
    cfg = ControllerConfig.from_params(params)
    n, nt = cfg.design_modes, a.truth_modes or cfg.verify.truth_modes
    md, dm, S, F = design_problem(cfg, nt)
    dist = cfg.observer.disturbance
    if dist:
        F = disturbance_functional(F)
    objective = _tune_objective(a, cfg)
    search = SearchOptions(
        restarts=a.restarts, seed=a.seed, start=_tune_start(a, cfg), time_budget=a.time_budget
    )
    common = dict(objective=objective, search=search, disturbance=dist)
    res = _tune_search(a, (md, n, nt, F, cfg.dt), common)
    if a.polish:
        from flexlink_control.tools.tuning import polish_observer

        say("stage 2: polishing on the simulated scenarios (minutes) ...")
        res = polish_observer(
            md,
            n,
            nt,
            S,
            F,
            cfg.dt,
            res.observer,
            u_max=cfg.control.u_max,
            disturbance=dist,
            progress=lambda i, f: say(f"polish round {i + 1}: cost {f:.4f}"),
        )
    params.update(NLCodec.to_params(res.observer))
    return _tune_finish(a, cfg, params, res, objective)


def cmd_simulate(a: argparse.Namespace) -> int:
    from flexlink_control.io.plotting import paper_figures
    from flexlink_control.sim.loader import Setup
    from flexlink_control.sim.simulate import metrics

    over = {}
    if a.scenario == "planned":
        plan = a.plan
        if not plan:  # the minimum-time move of this arm, as `flexlink plan` makes it by default
            from flexlink_control.sim.loader import controller_params, plant_params
            from flexlink_control.tools.compare import plan_of

            out_dir = Path(a.out)
            out_dir.mkdir(parents=True, exist_ok=True)
            made = plan_of(controller_params(a.controller), plant_params(a.plant))
            plan = str(out_dir / "plan.json")
            made.save(plan)
            if not a.quiet:
                print(
                    f"  planned the move {made.start:.6g} -> {made.target:.6g} rad: "
                    f"{made.horizon:.3f} s ({plan})",
                    file=sys.stderr,
                )
        over["reference.plan_file"] = plan
    setup = Setup.from_files(a.controller, a.plant, scenario=a.scenario, controller_overrides=over)
    design = setup.design
    duration = (
        a.duration if a.duration is not None else (4.0 if a.scenario == "regulation" else 6.0)
    )
    if not duration > 0:
        raise FlexlinkError(f"--duration must be positive; got {duration}")
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)

    def progress(t):
        if not a.quiet and t > 0:  # called once per simulated second
            print(f"  simulated {t:.0f} / {duration:g} s", file=sys.stderr, flush=True)

    tr = setup.run(duration, progress=progress)
    tr.write_csv(out / "trajectory.csv")
    m = metrics(tr, command_unit=setup.config.model.actuator.unit)
    m.update(
        scenario=a.scenario,
        spectral_radius_truth=design.rho_truth,
        observer_order=design.observer.order,
    )
    jsonio.write(out / "metrics.json", m)
    if not a.no_figures:
        paper_figures(
            tr.as_columns(),
            out,
            title=f"{a.scenario} (offline)",
            u_max=setup.config.control.u_max,
        )
    print(jsonio.dumps(m, indent=None))
    return 0


def _scales(text: str | None) -> tuple[float, ...]:
    if not text:
        return ()
    try:
        return tuple(float(v) for v in text.split(","))
    except ValueError:
        raise FlexlinkError(f"--robust must be comma-separated numbers; got {text!r}") from None


def _payload_truths(a: argparse.Namespace, params: dict, modes: int) -> dict:
    """``--robust-payload``'s truths by label (:func:`planning.payload_truths`)."""
    from flexlink_control.core.planning import payload_truths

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
    from flexlink_control.core.config import PlantConfig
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
    from flexlink_control.core.config import ControllerConfig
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
        _print_json(summary)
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


def cmd_robustness(a: argparse.Namespace) -> int:
    from flexlink_control.io.plotting import robustness_figure
    from flexlink_control.sim.loader import controller_params, plant_params
    from flexlink_control.sim.montecarlo import RANGES, REAL_ARM_RANGES, PassRule, run_robustness

    if a.samples < 1:
        raise FlexlinkError(f"--samples must be >= 1; got {a.samples}")
    if a.workers is not None and a.workers < 1:
        raise FlexlinkError(f"--workers must be >= 1; got {a.workers}")
    if a.settle_by is not None and not a.settle_by > 0.0:
        raise FlexlinkError(f"--settle-by must be positive; got {a.settle_by}")
    from flexlink_control.core.params import merge_defaults
    from flexlink_control.core.schema import PLANT_PARAMS

    c = controller_params(a.config)
    p = merge_defaults(PLANT_PARAMS, plant_params(a.plant))  # a fragment: defaults filled in
    ranges = RANGES
    if a.real_arms:  # issue 35's study: friction, stiction, starts; settled by 8 s
        ranges = REAL_ARM_RANGES
        settle = 8.0 if a.settle_by is None else a.settle_by
        rule = PassRule(
            settle_by=settle, duration=settle + 1.5, target=float(c["reference.target"])
        )
    else:
        rule = PassRule.for_params(c, p, settle_by=a.settle_by)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    step = max(1, a.samples // 20)
    shown = [0]

    def progress(done, total):  # a cluster reports whole chunks: a line per step crossed
        if not a.quiet and (done // step > shown[0] or done == total):
            shown[0] = done // step
            print(f"  {done} / {total} samples", file=sys.stderr, flush=True)

    rep = run_robustness(
        c,
        p,
        a.samples,
        seed=a.seed,
        rule=rule,
        workers=a.workers,
        progress=progress,
        cluster=a.cluster,
        ranges=ranges,
    )
    jsonio.write(out / "robustness.json", rep)
    lines = [
        f"{rep['samples']} samples (seed {rep['seed']}, {rep['ran_on']}, "
        f"{rep['wall_time_s']:.1f} s); pass rule: {rep['pass_rule']}",
        "",
        f"pass fraction: {rep['pass_fraction'] * 100:.1f} %; settling time p50 / p90 / p99: "
        + " / ".join(
            "never" if v is None else f"{v:.3f} s"
            for v in rep["settling_time_percentiles_s"].values()
        ),
        "",
        "| worst sample | within 1 mrad from [s] | peak late tip error [mrad] | omega scale "
        "(mode 1) | zeta | J (table) or J0 (physics) [kg m^2] | noise [rad] | delay [samples] "
        "| disturbance [N m] "
        "| Coulomb [N m] |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    om0 = p["model.omega"][0]
    for r in rep["worst"]:
        q = r["plant"]
        if "model.EI" in q:  # a physics arm: omega ~ sqrt(EI), J0 for the hub
            om, J = math.sqrt(q["model.EI"] / p["model.EI"]), q["model.J0"]
        else:
            om, J = q["model.omega"][0] / om0, q["model.J"]
        lines.append(
            f"| {r['index']} | {r['settling_time']:.3f} | {r['late_peak_tip_error'] * 1e3:.3f} "
            f"| {om:.3f} | {q['model.zeta']:.3f} | {J:.4f} "
            f"| {q['noise_std'][0]:.2e} | {q['delay']:.2f} | {q['disturbance']:+.4f} "
            f"| {q['friction.coulomb']:.4f} |"
        )
    (out / "robustness.md").write_text("\n".join(lines) + "\n")
    wrote = ["robustness.json", "robustness.md"]
    if not a.no_figures:
        robustness_figure(rep, out / "robustness.png")
        wrote.append("robustness.png")
    summary = {
        k: rep[k]
        for k in (
            "samples",
            "pass_fraction",
            "settling_time_percentiles_s",
            "wall_time_s",
            "workers",
        )
    }
    if a.json:
        print(jsonio.dumps(summary, indent=None))
        return 0
    pct = rep["settling_time_percentiles_s"]
    worst = rep["worst"][0] if rep["worst"] else None
    print(
        f"{rep['samples']} samples (seed {rep['seed']}, {rep['wall_time_s']:.1f} s): "
        f"{rep['pass_fraction'] * 100:.1f} % pass ({rep['pass_rule']}); settling "
        + ", ".join(f"p{k} {'never' if v is None else f'{v:.3f} s'}" for k, v in pct.items())
    )
    if worst is not None and not worst.get("passed", False):
        st = worst["settling_time"]
        print(
            f"worst: sample {worst['index']}, peak late tip error "
            f"{worst['late_peak_tip_error'] * 1e3:.3g} mrad, within 1 mrad "
            + ("never" if st is None or not math.isfinite(st) else f"from {st:.3f} s")
            + " (its plant in robustness.json; the ten worst in robustness.md)"
        )
    print(f"wrote {', '.join(str(out / w) for w in wrote)}")
    return 0


# ----------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="flexlink",
        description="Functional-observer based sliding mode control of a single-link flexible "
        "manipulator.",
    )
    sub = ap.add_subparsers(dest="cmd", required=True)

    p = sub.add_parser(
        "modal", help="natural frequencies and mode shapes from physical parameters"
    )
    p.add_argument("--rho", type=float, required=True, help="linear mass density [kg/m]")
    p.add_argument("--length", type=float, required=True, help="link length [m]")
    p.add_argument("--EI", type=float, required=True, help="flexural rigidity [N m^2]")
    p.add_argument("--J0", type=float, default=0.0, help="hub inertia [kg m^2]")
    p.add_argument(
        "--m_p", "--mp", dest="mp", type=float, default=0.0, help="payload mass [kg] (model.m_p)"
    )
    p.add_argument(
        "--J_p",
        "--Jp",
        dest="Jp",
        type=float,
        default=0.0,
        help="payload inertia [kg m^2] (model.J_p)",
    )
    p.add_argument("--zeta", type=float, default=0.0, help="modal damping ratio")
    p.add_argument("--modes", type=int, default=5, help="number of modes")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_modal)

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

    p = sub.add_parser("existence", help="smallest feasible observer order for a design's F")
    p.add_argument("config", nargs="?")
    p.add_argument("--tries", type=int, default=200)
    p.set_defaults(func=cmd_existence)

    p = sub.add_parser(
        "robustness",
        help="Monte Carlo: the design's regulation on plants drawn around the nominal one "
        "(frequencies, damping, inertia, noise, delay, disturbance, friction), on all cores",
    )
    p.add_argument("config", nargs="?", help="fo_smc parameters file (default: the shipped one)")
    p.add_argument("--plant", help="plant_sim parameters file of the nominal plant")
    p.add_argument("--samples", type=int, default=1000)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--workers", type=int, default=None, help="processes (default: all cores)")
    p.add_argument(
        "--cluster",
        metavar="ADDRESS",
        help="run on a Dask cluster: tcp://HOST:PORT (its scheduler) or local:N (a LocalCluster "
        "of N workers here); default: the local process pool (docs/cluster.md)",
    )
    p.add_argument(
        "--settle-by",
        type=float,
        default=None,
        help="pass: within 1 mrad from this time [s] (default: the later of 2.5 s and the arm's "
        "2 T_rigid + 2 T_1; the run lasts 1.5 s longer, at least 4 s)",
    )
    p.add_argument("--out", required=True, help="directory for robustness.json, .md, .png")
    p.add_argument(
        "--real-arms",
        action="store_true",
        help="draw real arms' hub friction (Coulomb 0..0.03 N m, stiction) and starts at rest "
        "0.005..0.6 rad from the target on either side; pass: within 1 mrad by 8 s",
    )
    p.add_argument(
        "--json", action="store_true", help="print the summary as JSON instead of a sentence"
    )
    p.add_argument("--no-figures", action="store_true")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_robustness)

    p = sub.add_parser(
        "tune",
        help="search the observer's free parameters (N, L) against spillover; writes a parameters "
        "file",
    )
    p.add_argument("config", nargs="?")
    p.add_argument("--truth-modes", type=int, default=0)
    p.add_argument("--restarts", type=int, default=20)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--max-disturbance-offset",
        type=float,
        default=math.inf,
        metavar="RAD_PER_NM",
        help="bound the steady tip offset per N m of constant disturbance torque (trades against "
        "margin; docs/design.md)",
    )
    p.add_argument(
        "--noise-weight",
        type=float,
        default=None,
        help="weight of the command std under 1 mrad of noise on both channels (H2 norm) in the "
        "cost (default: the command std at the sensors' own noise, verify.sensor_noise, which "
        "flexlink identify measures, as a fraction of u_max; none for ideal sensors)",
    )
    p.add_argument(
        "--friction-weight",
        type=float,
        default=None,
        help="weight of the instability with viscous hub damping (the hunting Coulomb friction "
        "causes) in the cost (default: 50 when the config sets verify.require_friction_stable, "
        "else 0; docs/design.md)",
    )
    p.add_argument(
        "--rho-max",
        type=float,
        default=None,
        metavar="RHO",
        help="hold the loop's spectral radius on the truths with frequencies x 0.9..1.1 below "
        "this in the cost (default 0.997; lower makes the slowest decay on a mismatched arm "
        "faster: the planned designs use 0.993, docs/design.md)",
    )
    p.add_argument(
        "--start-from-config",
        action="store_true",
        help="insist that the first restart starts from the config's N and L (the default when "
        "they can seed it; how the shipped designs were refined)",
    )
    p.add_argument(
        "--no-warm-start", action="store_true", help="random starts only (reproduces old tunes)"
    )
    p.add_argument(
        "--time-budget",
        type=float,
        default=170.0,
        metavar="SECONDS",
        help="stop searching after this long and keep the best so far (default 170 s: a tune "
        "ends within 3 minutes)",
    )
    p.add_argument(
        "--polish",
        action="store_true",
        help="second stage: minimise the simulated late tip error (docs/design.md)",
    )
    p.add_argument(
        "--cluster",
        metavar="ADDRESS",
        help="every restart a job on a Dask cluster: tcp://HOST:PORT (its scheduler) or local:N "
        "(a LocalCluster of N workers here); each restart runs to convergence, --time-budget "
        "capping each one; the result depends only on --seed and --restarts (docs/cluster.md). "
        "Default: the restarts in turn, here, within --time-budget",
    )
    p.add_argument("--out", help="write the parameters file here (default: stdout)")
    p.add_argument(
        "--quiet", action="store_true", help="no progress lines (restarts, every 15 s inside one)"
    )
    p.set_defaults(func=cmd_tune)

    p = sub.add_parser(
        "plan",
        help="the minimum-time rest-to-rest move of the arm's model (LP per horizon, HiGHS): a "
        "plan file for reference.mode planned, and a figure",
    )
    p.add_argument("config", nargs="?", help="fo_smc parameters file (default: the shipped one)")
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

    p = sub.add_parser(
        "simulate", help="offline closed loop; writes trajectory.csv, metrics.json and figures"
    )
    p.add_argument(
        "--scenario",
        choices=("regulation", "tracking", "step", "ramp", "planned"),
        default="regulation",
    )
    p.add_argument(
        "--plan",
        help="with --scenario planned: the plan file of 'flexlink plan' (default: plan the arm's "
        "move now, margin 0.2, into OUT/plan.json)",
    )
    p.add_argument("--duration", type=float)
    p.add_argument("--controller", help="fo_smc parameters file")
    p.add_argument("--plant", help="plant_sim parameters file")
    p.add_argument("--out", required=True)
    p.add_argument("--no-figures", action="store_true")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_simulate)

    from flexlink_control.cli import doctor
    from flexlink_control.tools import compare

    compare.add_subcommand(sub)
    doctor.add_subcommand(sub)

    from flexlink_control.io import animation, bagrecord, bagreport, recordings

    bagrecord.add_subcommand(sub)
    bagreport.add_subcommand(sub)
    animation.add_subcommand(sub)
    recordings.add_subcommand(sub)
    return ap


def main(argv: list[str] | None = None) -> int:
    """Run the flexlink command line with ``argv`` (default: sys.argv); returns the exit code.

    Parameters
    ----------
    argv : list of str, optional
        The arguments after the program's name; None for sys.argv's.
    """
    ap = build_parser()
    a = ap.parse_args(argv)
    try:
        return int(a.func(a) or 0)
    except DesignError as exc:
        print(f"flexlink {a.cmd}: design refused: {exc}", file=sys.stderr)
        return EXIT_DESIGN
    except FlexlinkError as exc:
        print(f"flexlink {a.cmd}: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

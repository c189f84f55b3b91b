"""``flexlink tune``: search the observer's free parameters (N, L) and write a verified design."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from flexlink_control.cli.common import EXIT_DESIGN, add_config_argument, say
from flexlink_control.core.errors import DesignError, FlexlinkError

__all__ = ["add_subcommand", "cmd_tune"]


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
    """Search the observer's N and L, verify the result and write it (exit 3 if none passes).

    Parameters
    ----------
    a : argparse.Namespace
        The parsed arguments.
    """
    from flexlink_control.core.assembly import design_problem
    from flexlink_control.core.design import disturbance_functional
    from flexlink_control.core.parameters.config import ControllerConfig
    from flexlink_control.core.parameters.schema import FO_SMC_PARAMS
    from flexlink_control.core.params import merge_defaults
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


def add_subcommand(sub) -> None:
    """Register the subcommand on the ``flexlink`` parser's subparsers.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The subparsers of ``flexlink``.
    """
    p = sub.add_parser(
        "tune",
        help="search the observer's free parameters (N, L) against spillover; writes a parameters "
        "file",
    )
    add_config_argument(p)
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

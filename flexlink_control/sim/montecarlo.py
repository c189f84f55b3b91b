"""Monte Carlo robustness: one design against many plants drawn around the nominal one.

Each sample is the regulation problem (the paper's X(0) to pi/4) on a plant whose natural
frequencies, damping, hub inertia, sensor noise, input delay, constant disturbance and hub
friction are drawn at random (:data:`RANGES`); the design is built once per worker process and
only the plant changes. A sample passes when its tip stays within ``tol`` of the target from
``settle_by`` seconds on and the torque stays finite (the pass rule is recorded with the
results). ``flexlink robustness`` is the command.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Callable, Mapping

import numpy as np

from flexlink_control.core.assembly import build_monitor
from flexlink_control.core.guards.monitor import MonitorConfig
from flexlink_control.core.parameters.config import PlantConfig
from flexlink_control.core.parameters.schema import PLANT_NODE_PARAMS, PLANT_PARAMS
from flexlink_control.core.params import merge_defaults, strip_node_params
from flexlink_control.sim.loader import Setup, build_plant
from flexlink_control.sim.parallel import WorkPool
from flexlink_control.sim.plant import whole_periods
from flexlink_control.sim.simulate import run_closed_loop_fast, settling_time

__all__ = ["RANGES", "REAL_ARM_RANGES", "PassRule", "draw_plants", "run_robustness"]

#: What is drawn, uniformly (log-uniform for zeta), per sample: the factor on each natural
#: frequency (drawn per mode for a table model; for a physics model all together, through EI),
#: the modal damping ratio, the factor on the rigid inertia J (table) or the hub inertia J0
#: (physics), the sensor noise std [rad], the input delay [samples], the constant disturbance
#: [N m] and the Coulomb hub friction [N m].
RANGES: dict[str, tuple[float, float]] = {
    "omega_scale": (0.9, 1.1),
    "zeta": (0.01, 0.1),
    "J_scale": (0.8, 1.2),
    "noise_std": (0.0, 1e-4),
    "delay": (0.0, 1.0),
    "disturbance": (-0.05, 0.05),
    "coulomb": (0.0, 0.005),
}

#: ``flexlink robustness --real-arms`` (the real-arms study): RANGES with the hub friction of real
#: arms (Coulomb 0..0.03 N m, stiction up to 0.01 N m above it) and a start at rest 0.005..0.6
#: rad from the target on either side (in place of the plant file's), judged by 8 s
#: (:data:`REAL_ARMS_RULE`).
REAL_ARM_RANGES: dict[str, tuple[float, float]] = {
    **RANGES,
    "coulomb": (0.0, 0.03),
    "stiction": (0.0, 0.01),
    "start": (0.005, 0.6),
}


@dataclass(frozen=True)
class PassRule:
    """What counts as a pass in a Monte Carlo sample: settled within a tolerance by a time."""

    tol: float = 1e-3  # rad, on the true tip angle
    settle_by: float = 2.5  # s: within tol from then on
    duration: float = 4.0  # s of regulation per sample
    target: float = math.pi / 4  # rad: the regulation's target (the controller's)

    @classmethod
    def for_arm(
        cls,
        J: float,
        omega_1: float,
        u_max: float,
        settle_by: float | None = None,
        *,
        move: float = math.pi / 8,
        target: float = math.pi / 4,
    ):
        """The default rule for an arm and a move (``move`` rad to ``target``): within 1 mrad
        from the later of 2.5 s and the arm's bound 2 T_rigid + 2 T_1 (T_rigid = 2 sqrt(move J /
        u_max), T_1 = 2 pi / omega_1), in a run 1.5 s longer than that. The paper's arm and move,
        and every arm and move as fast, get the 2.5 s / 4 s rule; a slow arm (a heavy payload:
        bound 4.6 s) or a long move is not failed for being slow.

        Parameters
        ----------
        J : float
            The arm's inertia about the hub (per volt for a motor) [kg m^2].
        omega_1 : float
            The first mode's frequency [rad/s].
        u_max : float
            The command limit.
        settle_by : float, optional
            The time to settle by [s]; None for the rule above.
        move : float
            The move's size [rad].
        target : float
            The move's target [rad].
        """
        if settle_by is None:
            bound = 4.0 * math.sqrt(abs(move) * J / u_max) + 4.0 * math.pi / omega_1
            settle_by = max(2.5, round(bound, 2))
        return cls(settle_by=settle_by, duration=max(4.0, settle_by + 1.5), target=float(target))

    @classmethod
    def for_params(cls, controller: Mapping, plant: Mapping, settle_by: float | None = None):
        """:meth:`for_arm` of the nominal plant's parameters (a fragment is filled in), the
        controller's torque limit and the move the two files make (the plant's initial angle to
        ``reference.target``): what ``flexlink robustness`` applies by default.

        Parameters
        ----------
        controller : mapping
            fo_smc's parameters.
        plant : mapping
            plant_sim's parameters (a fragment is filled in with the defaults).
        settle_by : float, optional
            The time to settle by [s]; None for the arm's rule.
        """
        from flexlink_control.core.parameters.config import ControllerConfig

        p = merge_defaults(PLANT_PARAMS, strip_node_params(dict(plant), PLANT_NODE_PARAMS))
        pc = PlantConfig.coerce(p)
        md = pc.model.modal(1)
        cc = ControllerConfig.coerce(controller)
        target = float(cc.reference.target)
        start = pc.start_angle
        return cls.for_arm(
            md.J_command,
            float(md.omega[0]),
            cc.control.u_max,
            settle_by=settle_by,
            move=target - start,
            target=target,
        )

    def text(self) -> str:
        """The rule in words."""
        return (
            f"|theta_t - {self.target:.6g}| < {self.tol * 1e3:g} mrad from t = "
            f"{self.settle_by:g} s to the end of a {self.duration:g} s regulation run to "
            f"{self.target:.6g} rad, torque finite"
        )


def draw_plants(
    base: Mapping,
    n: int,
    seed: int,
    ranges: Mapping[str, tuple[float, float]] = RANGES,
    target: float | None = None,
) -> list[dict]:
    """``n`` plant-parameter overrides of the flat plant parameters ``base`` (seeded).

    Parameters
    ----------
    base : mapping
        plant_sim's flat parameters (the nominal plant).
    n : int
        Number of plants.
    seed : int
        Seed of the draws.
    ranges : mapping of str to (float, float)
        The relative range of each drawn quantity.
    target : float, optional
        The regulation's target [rad]: with a ``start`` range, each plant starts at rest that
        far from it, on a random side.
    """
    rng = np.random.default_rng(seed)
    # a plant file may be a fragment (config/practice_arm/plant_sim.yaml): defaults filled in
    base = merge_defaults(PLANT_PARAMS, strip_node_params(dict(base), PLANT_NODE_PARAMS))
    omega = np.asarray(base["model.omega"], dtype=float)
    pc = PlantConfig.coerce(base)
    model = pc.model
    physics = model.source == "physics"
    J0 = model.modal(len(omega)).J
    # timing faults (faults.*) go through fo_smc's loop at the sample level: the delay is then the
    # plant file's, in whole periods (the channel's), and each sample draws its own late and
    # lost commands
    faults = pc.faults.active
    if faults:
        whole_periods(pc.delay)
    out = []
    for i in range(n):

        def u(key):
            lo, hi = ranges[key]
            return float(rng.uniform(lo, hi))

        zlo, zhi = ranges["zeta"]
        lo, hi = ranges["omega_scale"]
        if physics:
            # a physical arm: the frequencies follow from EI (omega ~ sqrt(EI): all together),
            # the hub side from J0
            arm = {
                "model.EI": float(base["model.EI"] * rng.uniform(lo, hi) ** 2),
                "model.J0": float(base["model.J0"] * u("J_scale")),
            }
        else:
            arm = {
                "model.omega": (omega * rng.uniform(lo, hi, omega.size)).tolist(),
                "model.J": float(J0 * u("J_scale")),
            }
        out.append(
            {
                **arm,
                "model.zeta": float(math.exp(rng.uniform(math.log(zlo), math.log(zhi)))),
                "noise_std": [u("noise_std")] * 2,
                "delay": u("delay"),
                "disturbance": u("disturbance"),
                "friction.coulomb": u("coulomb"),
                "seed": int(seed * 100003 + i),
            }
        )
        if faults:
            out[-1]["delay"] = float(base["delay"])
            out[-1]["faults.seed"] = int(seed * 100003 + i)
        # drawn only when asked for (the default study's draws stay as they were)
        if "stiction" in ranges:
            out[-1]["friction.stiction"] = out[-1]["friction.coulomb"] + u("stiction")
        if "start" in ranges and target is not None:
            x0 = [0.0] * len(pc.initial_state)
            x0[0] = float(target + rng.choice((-1.0, 1.0)) * u("start"))
            out[-1]["initial_state"] = x0
    return out


def _finite(v: float) -> float | None:
    return v if math.isfinite(v) else None


_WORKER: dict = {}


def _init(controller_params: dict, plant_params: dict) -> None:
    s = Setup.from_params(controller_params, plant_params, scenario="regulation")
    _WORKER["setup"] = s
    _WORKER["plant"] = plant_params
    _WORKER["monitor"] = build_monitor(s.config, MonitorConfig())
    _WORKER["move"] = s.reference.envelope()


def _run_one(job: tuple[int, dict, PassRule]) -> dict:
    i, over, rule = job
    s = _WORKER["setup"]
    pcfg = PlantConfig.coerce(dict(_WORKER["plant"], **over))
    plant = build_plant(pcfg)
    if pcfg.faults.active:
        tr = s.run_node_loop(rule.duration, plant, pcfg)
    else:
        tr = run_closed_loop_fast(s.controller, plant, s.reference, rule.duration)
    err = tr.tip_true - tr.theta_d
    finite = bool(np.all(np.isfinite(err)) and np.all(np.isfinite(tr.u)))
    ts = settling_time(tr.t, err, rule.tol) if finite else math.inf
    late = tr.t >= rule.settle_by
    # the node's consistency monitor, replayed on the loop: it must not trip on a healthy plant
    mon = _WORKER["monitor"]
    mon.reset_for_move((tr.theta_c[0], tr.theta_t[0]), _WORKER["move"])
    peak, trip = mon.replay(tr.theta_c, tr.theta_t, tr.u, tr.theta_d) if finite else (math.inf, 0)
    return {
        "index": i,
        "monitor_peak": float(peak),
        "monitor_trip_time": None if trip is None else float(tr.t[trip]),
        "passed": finite and ts <= rule.settle_by,
        "settling_time": ts,
        "final_tip_error_rad": float(err[-1]) if finite else math.nan,
        "late_peak_tip_error": float(np.max(np.abs(err[late]))) if finite else math.inf,
        "plant": over,
    }


def run_robustness(
    controller_params: dict,
    plant_params: dict,
    samples: int,
    *,
    seed: int = 0,
    rule: PassRule = PassRule(),
    workers: int | None = None,
    ranges: Mapping[str, tuple[float, float]] = RANGES,
    progress: Callable[[int, int], None] | None = None,
    cluster: str | None = None,
) -> dict:
    """Run ``samples`` closed loops on all cores (``workers``), or on a Dask ``cluster``
    (:class:`~flexlink_control.sim.parallel.WorkPool`); the report of robustness.json. Every sample
    is drawn here from ``seed`` and its index, so where it runs does not change the results.

    Parameters
    ----------
    controller_params : dict
        fo_smc's parameters.
    plant_params : dict
        plant_sim's parameters (the nominal plant).
    samples : int
        Number of drawn plants.
    seed : int
        Seed of the draws.
    rule : PassRule
        What counts as a pass.
    workers : int, optional
        The local pool's processes (default: the cores).
    ranges : mapping of str to (float, float)
        The relative range of each drawn quantity.
    progress : callable, optional
        Called with (done, total).
    cluster : str, optional
        A Dask cluster (:func:`~flexlink_control.sim.parallel.parse_cluster`) in place of the pool.
    """
    t0 = time.perf_counter()
    plants = draw_plants(plant_params, samples, seed, ranges, target=rule.target)
    jobs = [(i, p, rule) for i, p in enumerate(plants)]
    with WorkPool(
        cluster, workers=workers, initializer=_init, initargs=(controller_params, plant_params)
    ) as pool:
        workers = pool.workers
        where = pool.where
        # small chunks: the last one is what one core runs while the others wait
        results = pool.map(
            _run_one, jobs, chunksize=max(1, samples // (workers * 32)), progress=progress
        )
    wall = time.perf_counter() - t0
    passed = [r for r in results if r["passed"]]
    worst = sorted(results, key=lambda r: -r["late_peak_tip_error"])[:10]
    ts = np.array([r["settling_time"] for r in results])
    return {
        "samples": samples,
        "seed": seed,
        "workers": workers,
        "ran_on": where,
        "pass_rule": rule.text(),
        "rule": {
            "tol": rule.tol,
            "settle_by": rule.settle_by,
            "duration": rule.duration,
            "target": rule.target,
        },
        "pass_fraction": len(passed) / samples if samples else math.nan,
        "monitor_trips": sum(r["monitor_trip_time"] is not None for r in results),
        "monitor_peak": max((r["monitor_peak"] for r in results), default=0.0),
        "settling_time_percentiles_s": {
            str(q): _finite(float(np.percentile(ts, q, method="nearest"))) for q in (50, 90, 99)
        },
        "ranges": {k: list(v) for k, v in ranges.items()},
        "worst": worst,
        "results": results,
        "wall_time_s": wall,
    }

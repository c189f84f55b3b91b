"""The baselines (flexlink_control.core.laws.baselines) and flexlink compare
(flexlink_control.tools.compare)."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest
from scipy import signal

from flexlink_control.core.laws.baselines import LAWS, PD, time_optimal_bound, zv, zvd
from flexlink_control.core.model import paper
from flexlink_control.core.resources import config_path
from flexlink_control.sim.loader import controller_params, plant_params
from flexlink_control.tools.compare import (
    SCENARIOS,
    build_law,
    compare,
    load_baselines,
    run_law,
)
from flexlink_control.tools.compare.run import _setup

C, P = controller_params(), plant_params()


def test_time_optimal_bound_of_the_paper_move():
    """Issue 13: 2 sqrt(dtheta J / u_max) = 0.728 s for the paper's pi/8 move (J of Table 1:
    J0 + rho l^3 / 3 = 0.16867 kg m^2, u_max 0.5 N m)."""
    assert time_optimal_bound(paper.J, paper.U_MAX, math.pi / 8) == pytest.approx(0.728, abs=5e-4)


def _residual(shaper, omega, zeta, dt=1e-4, T=6.0):
    """Residual vibration amplitude of a second-order mode after a shaped unit step."""
    n = int(T / dt)
    u = np.zeros(n)
    for a, d in zip(shaper.amplitudes, shaper.delays, strict=True):
        u[d:] += a
    A = np.array([[0.0, 1.0], [-(omega**2), -2 * zeta * omega]])
    B, Cm, D = np.array([[0.0], [omega**2]]), np.array([[1.0, 0.0]]), np.zeros((1, 1))
    Ad, Bd, Cd, Dd, _ = signal.cont2discrete((A, B, Cm, D), dt, "zoh")
    y = signal.dlsim((Ad, Bd, Cd, Dd, dt), u)[1][:, 0]
    tail = y[int(0.7 * n) :]
    return float(np.max(np.abs(tail - 1.0)))


def test_zv_and_zvd_cancel_the_mode_and_zvd_is_robust():
    """Singer and Seering (1990): ZV leaves no residual vibration at its design frequency; ZVD
    also none, and at a 15 % frequency error under a tenth of the unshaped residual."""
    w, z = 2 * math.pi * 1.0, 0.01
    none = _residual(zv(w, 1e-9, 1e-4).__class__(amplitudes=(1.0,), delays=(0,)), w, z)
    assert _residual(zv(w, z, 1e-4), w, z) < 0.01 * none
    assert _residual(zvd(w, z, 1e-4), w, z) < 0.01 * none
    assert _residual(zvd(w, z, 1e-4), 1.15 * w, z) < 0.1 * none
    assert _residual(zv(w, z, 1e-4), 1.15 * w, z) > _residual(zvd(w, z, 1e-4), 1.15 * w, z)
    s = zvd(w, z, 1e-3)
    assert sum(s.amplitudes) == pytest.approx(1.0) and s.delays[0] == 0


def test_pd_is_collocated_and_clipped():
    law = PD(2.0, 0.5, 1e-3, u_max=0.5)
    r = law.step(0.0, 0.0, 0.1)
    assert r.u == pytest.approx(0.2) and r.u_applied == pytest.approx(0.2)
    r = law.step(0.0, 0.0, 1.0)
    assert r.u_applied == 0.5 and r.u > 0.5


def test_lqg_loop_and_filter_are_stable():
    s, _ = _setup(C, P, "regulation")
    law = build_law(
        "lqg", s.design, s.config, load_baselines(config_path("baselines.yaml"))["lqg"]
    )
    A_lqr = law.Ad - np.outer(law.Bd, law.K[: law.n])
    A_est = law.Ad @ (np.eye(law.n) - law.M @ law.C)
    assert max(abs(np.linalg.eigvals(A_lqr))) < 1.0
    assert max(abs(np.linalg.eigvals(A_est))) < 1.0


def test_fo_smc_row_is_flexlink_simulate(tmp_path):
    """The fo_smc row of the comparison is flexlink simulate's run of the same scenario."""
    m = run_law("fo_smc", C, P, "regulation")
    r = subprocess.run(
        [sys.executable, "-m", "flexlink_control.cli", "simulate", "--scenario", "regulation"]
        + ["--duration", "8", "--out", str(tmp_path), "--no-figures", "--quiet"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    sim = json.loads((tmp_path / "metrics.json").read_text())
    for k in ("settling_time_1mrad", "peak_command", "final_tip_error_rad", "rms_tip_error_rad"):
        assert m[k] == sim[k], k


def test_compare_writes_json_table_and_figures(tmp_path):
    r = subprocess.run(
        [sys.executable, "-m", "flexlink_control.cli", "compare", "--controllers", "fo_smc", "pd"]
        + ["--scenarios", "regulation", "delay_1", "--out", str(tmp_path), "--quiet"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    doc = json.loads((tmp_path / "comparison.json").read_text())
    assert set(doc["controllers"]) == {"fo_smc", "pd"}
    assert set(doc["controllers"]["pd"]) == {"regulation", "delay_1"}
    for k in ("settling_time_1mrad", "peak_command", "final_tip_error_rad", "rms_tip_error_rad"):
        assert k in doc["controllers"]["fo_smc"]["regulation"]
    assert "max_overshoot_rad" in doc["controllers"]["pd"]["delay_1"]
    assert "torque_std" in doc["controllers"]["pd"]["delay_1"]
    assert doc["time_optimal_bound"] == pytest.approx(0.728, abs=5e-4)
    # the flexible link's minimum-time move (flexlink plan at full torque; issue 23's LP)
    assert doc["flexible_time_optimal_bound"]["seconds"] == pytest.approx(0.748, abs=1e-9)
    md = (tmp_path / "comparison.md").read_text()
    assert "| regulation | fo_smc |" in md and "peak torque [N m]" in md
    assert (tmp_path / "regulation.png").stat().st_size > 10_000


def test_the_table_names_a_motor_arms_command_in_volts():
    """A motor arm's command is a voltage: the table's columns say V, not N m."""
    from flexlink_control.io.comparison import table

    doc = {
        "controllers": {"pd": {"regulation": {"settling_time_1mrad": 1.0}}},
        "scenarios": ["regulation"],
        "command_unit": "V",
    }
    head = table(doc).splitlines()[0]
    assert "peak command [V]" in head and "command std [V]" in head and "N m" not in head


def test_planned_laws_run_the_moves_only(tmp_path):
    """The laws that run a plan (flexlink plan, margin 0.2) are compared on the regulation
    scenarios and left out of the tracking ones; FO-SMC with the plan settles by 0.85 s. The
    plan files of the run (its own and its workers') are gone when it ends (issue 36: a
    temporary plan folder was left behind on every run)."""
    import os

    tmp = tmp_path / "tmp"
    tmp.mkdir()
    r = subprocess.run(
        [sys.executable, "-m", "flexlink_control.cli", "compare", "--controllers"]
        + ["fo_smc", "fo_smc_planned", "plan_ol", "--scenarios", "regulation", "tracking"]
        + ["--out", str(tmp_path), "--quiet", "--no-figures"],
        capture_output=True,
        text=True,
        timeout=300,
        env=dict(os.environ, TMPDIR=str(tmp)),
    )
    assert r.returncode == 0, r.stderr
    assert [p.name for p in tmp.iterdir()] == []
    doc = json.loads((tmp_path / "comparison.json").read_text())
    assert set(doc["controllers"]["fo_smc"]) == {"regulation", "tracking"}
    assert set(doc["controllers"]["plan_ol"]) == {"regulation"}
    planned = doc["controllers"]["fo_smc_planned"]["regulation"]
    assert planned["settling_time_1mrad"] <= 0.85
    assert (
        planned["settling_time_1mrad"]
        < doc["controllers"]["fo_smc"]["regulation"]["settling_time_1mrad"]
    )
    assert "| tracking | plan_ol |" not in (tmp_path / "comparison.md").read_text()


#: The designs tuned for the planned reference (issue 23, item 4) and the shipped designs of
#: the same arms: (planned file, shipped controller file, plant file).
PLANNED_DESIGNS = {
    "paper": ("fo_smc_planned.yaml", "fo_smc.yaml", "plant_sim.yaml"),
    "physical": (
        "physical/fo_smc_planned.yaml",
        "physical/fo_smc.yaml",
        "physical/plant_sim.yaml",
    ),
}


@pytest.mark.parametrize("arm", sorted(PLANNED_DESIGNS))
def test_the_planned_designs_settle_mismatched_arms_faster(arm):
    """The designs re-tuned for the planned reference (config/*fo_smc_planned.yaml: the loop's
    spectral radius on the frequency-scaled truths held below 0.993) pass every check of
    flexlink design, are designs of the shipped arm, keep the paper's move within 0.85 s and
    settle the arm with every frequency 10 % off at least 0.1 s sooner than the shipped design
    tracking the same plan (docs/design.md: 1.857 -> 1.338 s and 1.608 -> 1.016 s on the
    physical link)."""
    from flexlink_control.core.assembly import build_design
    from flexlink_control.tools.compare import plan_params, same_arm

    fp, fc, fpl = (config_path(f) for f in PLANNED_DESIGNS[arm])
    planned, shipped, plant = controller_params(fp), controller_params(fc), plant_params(fpl)
    assert planned["reference.mode"] == "planned"
    build_design(planned)  # raises DesignError naming a failed check
    same_arm(shipped, planned)
    shipped, plan = plan_params(shipped, plant)
    planned = dict(planned, **{"reference.plan_file": shipped["reference.plan_file"]})
    assert run_law("fo_smc_planned", planned, plant, "regulation")["settling_time_1mrad"] <= 0.85
    for scenario in ("omega_0.9", "omega_1.1"):
        new = run_law("fo_smc_planned", planned, plant, scenario)["settling_time_1mrad"]
        old = run_law("fo_smc_planned", shipped, plant, scenario)["settling_time_1mrad"]
        assert new <= old - 0.1, (scenario, new, old)


def test_plans_keep_the_controllers_rate_limit(tmp_path):
    """A plan made for a controller with control.rate_limit (flexlink plan, simulate, compare and
    fo_smc's goals all plan with planning.plan_for) keeps that limit, so the law applies the
    planned torque: the physical link's planned design with 0.05 N m per period settles the
    paper's move within 0.85 s (0.814 s here); the same move planned without the limit, whose
    torque jumps 0.8 N m at its switch, takes over 0.2 s longer (1.242 s here)."""
    from flexlink_control.core.parameters.config import ControllerConfig
    from flexlink_control.core.planning import plan_move
    from flexlink_control.tools.compare import plan_params

    c = controller_params(config_path("physical/fo_smc_planned.yaml"))
    c["control.rate_limit"] = 0.05
    p = plant_params(config_path("physical/plant_sim.yaml"))
    limited, plan = plan_params(c, p)
    assert plan.rate_limit == 0.05 and np.max(np.abs(np.diff(plan.u))) <= 0.05 + 1e-9
    t_limited = run_law("fo_smc_planned", limited, p, "regulation")["settling_time_1mrad"]
    assert t_limited <= 0.85
    cfg = ControllerConfig.coerce(c)
    free = plan_move(cfg.model.modal(5), cfg.dt, plan.start, plan.target, 0.5, margin=0.2)
    free.save(tmp_path / "free.json")
    c["reference.plan_file"] = str(tmp_path / "free.json")
    t_free = run_law("fo_smc_planned", c, p, "regulation")["settling_time_1mrad"]
    assert t_free > t_limited + 0.2, (t_free, t_limited)


def test_with_a_rate_limit_small_steps_hunt_and_planned_moves_settle():
    """Table 1 with control.rate_limit 0.05 N m per period, the link straight at rest 0.02 rad
    below pi/4: the regulation hunts (not settled in 8 s; with no rate limit 0.338 s), the
    planned move, planned within the same limit, settles (0.270 s here; docs/design.md)."""
    from flexlink_control.tools.compare import plan_params

    c = dict(C, **{"control.rate_limit": 0.05})
    p = dict(P, initial_state=[math.pi / 4 - 0.02] + [0.0] * (len(P["initial_state"]) - 1))
    assert run_law("fo_smc", c, p, "regulation")["settling_time_1mrad"] == math.inf
    free = dict(C, **{"control.rate_limit": 0.0})
    assert run_law("fo_smc", free, p, "regulation")["settling_time_1mrad"] < 0.5
    planned, plan = plan_params(c, p)
    assert np.max(np.abs(np.diff(plan.u))) <= 0.05 + 1e-9
    assert run_law("fo_smc_planned", planned, p, "regulation")["settling_time_1mrad"] < 0.4


def test_a_planned_design_for_another_arm_is_refused(tmp_path):
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "flexlink_control.cli",
            "compare",
            "--controllers",
            "fo_smc_planned",
        ]
        + ["--planned-controller", str(config_path("physical/fo_smc_planned.yaml"))]
        + ["--scenarios", "regulation", "--out", str(tmp_path), "--quiet", "--no-figures"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 2, r.stderr
    assert "the planned design is for another arm: model." in r.stderr


def test_compare_refuses_unknown_names(tmp_path):
    r = subprocess.run(
        [sys.executable, "-m", "flexlink_control.cli", "compare", "--controllers", "mpc"]
        + ["--out", str(tmp_path)],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2 and "unknown controller(s) mpc" in r.stderr


@pytest.mark.slow
def test_every_law_on_every_scenario_within_the_torque_limit():
    """Issue 13's acceptance on the shipped arm: every law within |u| <= 0.5 N m in every
    scenario; the tuned LQG settles no later than the untuned 3.69 s (issue 13) on the nominal
    regulation."""
    doc, _ = compare(C, P, LAWS, tuple(SCENARIOS), load_baselines(config_path("baselines.yaml")))
    for law, rows in doc["controllers"].items():
        for s, m in rows.items():
            assert m["peak_command"] <= 0.5 + 1e-12, (law, s)
            assert m["finite"], (law, s)
    assert doc["controllers"]["lqg"]["regulation"]["settling_time_1mrad"] <= 3.69


def test_friction_from_rest_is_a_scenario_for_every_law_and_the_dither_answers_it():
    """Issue 35's item 3: ``friction_rest`` starts every law at rest 0.02 rad below the target
    with Coulomb 0.02 N m and 0.03 breakaway. On the physical link the shipped FO-SMC hunts there
    (never within 1 mrad in 8 s) and the tuned LQG settles (0.538 s, docs/comparison.md); with
    the dither and the identified friction compensated under it, FO-SMC settles in 0.759 s."""
    pc = controller_params(config_path("physical/fo_smc.yaml"))
    pp = plant_params(config_path("physical/plant_sim.yaml"))
    setup, _ = _setup(pc, pp, "friction_rest")
    assert setup.plant_config.initial_state == (pc["reference.target"] - 0.02,)
    pcfg = setup.plant_config
    assert (pcfg.friction_coulomb, pcfg.friction_stiction) == (0.02, 0.03)
    bl = load_baselines(config_path("physical/baselines.yaml"))
    doc, _ = compare(pc, pp, ("fo_smc", "lqg"), ("friction_rest",), bl, workers=1)
    rows = {k: r["friction_rest"]["settling_time_1mrad"] for k, r in doc["controllers"].items()}
    assert rows["fo_smc"] is None or not math.isfinite(rows["fo_smc"]), rows
    assert rows["lqg"] == pytest.approx(0.538, abs=0.002)
    answer = dict(
        pc,
        **{
            "control.dither_amplitude": 0.05,
            "control.dither_frequency": 100.0,
            "control.friction_compensation": 0.02,
        },
    )
    doc, _ = compare(answer, pp, ("fo_smc",), ("friction_rest",), bl, workers=1)
    assert doc["controllers"]["fo_smc"]["friction_rest"]["settling_time_1mrad"] == pytest.approx(
        0.759, abs=0.002
    )

"""flexlink robustness: plants drawn around the nominal one, the pass rule, the report."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from flexlink_control.sim.loader import Setup, controller_params, plant_params
from flexlink_control.sim.montecarlo import RANGES, PassRule, draw_plants, run_robustness
from flexlink_control.sim.simulate import metrics

from cliutil import flexlink


def test_draws_are_seeded_and_in_range():
    base = plant_params()
    a, b = draw_plants(base, 50, 3), draw_plants(base, 50, 3)
    assert a == b and a != draw_plants(base, 50, 4)
    for q in a:
        for w, w0 in zip(q["model.omega"], base["model.omega"], strict=True):
            assert 0.9 * w0 <= w <= 1.1 * w0
        assert RANGES["zeta"][0] <= q["model.zeta"] <= RANGES["zeta"][1]
        assert 0.0 <= q["delay"] <= 1.0 and 0.0 <= q["friction.coulomb"] <= 0.005
        assert abs(q["disturbance"]) <= 0.05 and q["noise_std"][0] <= 1e-4


def test_real_arm_draws_add_stiction_and_starts_and_keep_the_default_draws():
    """--real-arms (issue 35's study): Coulomb 0..0.03 N m with stiction at or above it, a rest
    start 0.005..0.6 rad from the target on both sides; the default study's draws unchanged."""
    from flexlink_control.sim.montecarlo import REAL_ARM_RANGES

    base = plant_params()
    default = draw_plants(base, 200, 3)
    real = draw_plants(base, 200, 3, REAL_ARM_RANGES, target=math.pi / 4)
    assert default == draw_plants(base, 200, 3, target=math.pi / 4)  # no start range: none
    assert all("initial_state" not in q and "friction.stiction" not in q for q in default)
    offs = []
    for q in real:
        assert 0.0 <= q["friction.coulomb"] <= 0.03
        assert q["friction.coulomb"] <= q["friction.stiction"] <= q["friction.coulomb"] + 0.01
        x0 = q["initial_state"]
        assert len(x0) == len(base["initial_state"]) and not any(x0[1:])
        offs.append(x0[0] - math.pi / 4)
    offs = np.array(offs)
    assert np.all((np.abs(offs) >= 0.005) & (np.abs(offs) <= 0.6))
    assert (offs > 0).sum() > 60 and (offs < 0).sum() > 60  # both sides


def test_nominal_samples_reproduce_the_offline_run():
    # Every range collapsed onto the nominal plant: each sample is the shipped regulation run,
    # settling when `flexlink simulate` says (1.107 s), and all pass.
    nominal = {k: (v, v) for k, v in (("omega_scale", 1.0), ("zeta", 0.05), ("J_scale", 1.0))}
    nominal.update({k: (0.0, 0.0) for k in ("noise_std", "delay", "disturbance", "coulomb")})
    rep = run_robustness(controller_params(), plant_params(), 4, workers=2, ranges=nominal)
    expected = metrics(Setup.from_files().run(4.0))["settling_time_1mrad"]
    assert rep["pass_fraction"] == 1.0
    assert all(r["settling_time"] == pytest.approx(expected, abs=1e-9) for r in rep["results"])


def test_pass_rule_is_the_settling_time():
    rule = PassRule(settle_by=1.2)
    rep = run_robustness(controller_params(), plant_params(), 6, seed=1, rule=rule, workers=2)
    assert len(rep["results"]) == 6 and rep["pass_rule"] == rule.text()
    for r in rep["results"]:
        assert r["passed"] == (r["settling_time"] <= 1.2)
    assert rep["pass_fraction"] == sum(r["passed"] for r in rep["results"]) / 6
    worst = [r["late_peak_tip_error"] for r in rep["worst"]]
    assert worst == sorted(worst, reverse=True)


def test_command_writes_json_table_figure(tmp_path):
    r = flexlink(
        "robustness", "--samples", "4", "--workers", "2", "--out", str(tmp_path), "--quiet"
    )
    assert r.returncode == 0, r.stderr
    rep = json.loads((tmp_path / "robustness.json").read_text())
    assert rep["samples"] == 4 and "wall_time_s" in rep
    assert (tmp_path / "robustness.png").stat().st_size > 1000
    assert "pass fraction" in (tmp_path / "robustness.md").read_text()
    # the sentence its page shows on stdout (issue 37), the JSON by option
    said = r.stdout.strip().splitlines()
    assert said[0].startswith("4 samples (seed 0") and "% pass" in said[0], r.stdout
    assert "settling p50 " in said[0] and said[-1].startswith("wrote "), r.stdout
    j = flexlink(
        "robustness", "--samples", "2", "--out", str(tmp_path), "--quiet", "--no-figures", "--json"
    )
    assert json.loads(j.stdout)["samples"] == 2


def test_a_plant_file_fragment_is_completed_with_defaults(tmp_path):
    """config/practice_arm/plant_sim.yaml holds only the arm (a fragment over the shipped file):
    robustness fills in the rest (a KeyError on model.omega before)."""
    from flexlink_control.core.resources import config_path

    r = flexlink(
        "robustness",
        str(config_path("practice_arm/fo_smc.yaml")),
        "--plant",
        str(config_path("practice_arm/plant_sim.yaml")),
        "--samples",
        "2",
        "--out",
        str(tmp_path),
        "--quiet",
        "--no-figures",
    )
    assert r.returncode == 0, r.stderr
    assert json.loads((tmp_path / "robustness.json").read_text())["samples"] == 2


@pytest.mark.parametrize(
    "args, msg",
    [
        (["--samples", "0"], "--samples must be >= 1"),
        (["--settle-by", "0"], "--settle-by must be positive"),
        (["--workers", "0"], "--workers must be >= 1"),
    ],
)
def test_bad_arguments_one_line(tmp_path, args, msg):
    r = flexlink("robustness", *args, "--out", str(tmp_path))
    assert r.returncode == 2 and msg in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_default_pass_rule_follows_the_arm():
    """PassRule.for_params: the later of 2.5 s and issue 11's bound 2 T_rigid + 2 T_1, in a run
    1.5 s longer (at least 4 s). Table 1 (J 0.1687, omega_1 20.53 rad/s: bound 2.07 s) keeps the
    2.5 s / 4 s rule; the payload arm (J 0.538 kg m^2, omega_1 6.31 rad/s: T_rigid 1.300 s,
    T_1 0.996 s) gets 4.59 s / 6.09 s."""
    from flexlink_control.core.resources import config_path
    from flexlink_control.sim.loader import controller_params, plant_params

    r = PassRule.for_params(controller_params(None), plant_params(None))
    assert (r.settle_by, r.duration) == (2.5, 4.0)
    c = controller_params(config_path("payload_arm/fo_smc.yaml"))
    r = PassRule.for_params(c, plant_params(config_path("payload_arm/plant_sim.yaml")))
    assert r.settle_by == pytest.approx(4.59, abs=0.005) and r.duration == r.settle_by + 1.5
    assert PassRule.for_params(c, {}, settle_by=3.0).settle_by == 3.0


def test_pass_rule_of_another_move():
    """A move other than the shipped one (pi/8 -> 2.0 rad: 4.4 times as far) gets the bound of
    that move, 2 T_rigid + 2 T_1 with T_rigid = 2 sqrt(move J / u_max) (Table 1: 2.93 + 0.61 =
    3.54 s), and the rule says the target it checks."""
    from flexlink_control.sim.loader import controller_params, plant_params

    c = {**controller_params(None), "reference.target": 2.0}
    r = PassRule.for_params(c, plant_params(None))
    J, w1 = 0.16866666666666666, 20.53
    bound = 4 * math.sqrt((2.0 - math.pi / 8) * J / 0.5) + 4 * math.pi / w1
    assert r.settle_by == pytest.approx(round(bound, 2)) and r.target == 2.0
    assert "|theta_t - 2|" in r.text() and "to 2 rad" in r.text()

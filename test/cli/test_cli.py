"""The flexlink command line tool, run as a user runs it (a subprocess)."""

from __future__ import annotations

import csv
import json
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


from cliutil import flexlink  # noqa: E402


def test_modal_json_paper():
    r = flexlink(
        "modal",
        "--rho",
        "0.5",
        "--length",
        "1",
        "--EI",
        "1",
        "--J0",
        "0.002",
        "--mp",
        "0",
        "--Jp",
        "0",
        "--modes",
        "4",
        "--json",
    )
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert set(d) >= {"beta", "omega", "phi_prime_0", "phi_tip"}
    assert [round(w, 2) for w in d["omega"]] == [20.53, 55.88, 101.36, 177.66]  # paper Table 1


def test_modal_takes_the_files_names_and_labels_the_slope():
    """--m_p / --J_p as the parameters files spell them (--mp / --Jp still work), the same
    modes; the table's column is phi_i'(0), the slope at the hub (issue 37)."""
    base = ["modal", "--rho", "0.2", "--length", "1", "--EI", "1.5", "--J0", "0.01"]
    a = flexlink(*base, "--m_p", "0.05", "--J_p", "1e-4", "--json")
    b = flexlink(*base, "--mp", "0.05", "--Jp", "1e-4", "--json")
    c = flexlink(*base, "--json")
    assert a.returncode == b.returncode == 0, a.stderr
    assert json.loads(a.stdout) == json.loads(b.stdout) != json.loads(c.stdout)
    t = flexlink(*base, "--m_p", "0.05")
    assert "phi_i'(0)" in t.stdout.splitlines()[1] and "phi_i(0)" not in t.stdout


@pytest.mark.parametrize(
    "args, msg",
    [
        (["--rho", "0.5", "--length", "-1", "--EI", "1"], "length must be positive"),
        (
            ["--rho", "0.5", "--length", "1", "--EI", "1", "--modes", "0"],
            "number of modes n must be",
        ),
        (["--rho", "nan", "--length", "1", "--EI", "1"], "rho must be a number"),
    ],
)
def test_modal_bad_input_one_line(args, msg):
    r = flexlink("modal", *args)
    assert r.returncode == 2
    assert msg in r.stderr
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_design_json_shipped():
    r = flexlink("design", "--json")
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert d["observer_order"] == 5 and d["estimates_disturbance"] is True
    for k in (
        "F",
        "N",
        "L",
        "H",
        "G",
        "D",
        "T",
        "residuals",
        "spectral_radius_design",
        "spectral_radius_truth",
    ):
        assert k in d
    res = d["residuals"]
    assert (
        res["condition_2_sylvester_residual"] < 1e-9 and res["condition_4_output_residual"] < 1e-9
    )
    assert d["spectral_radius_truth"] < 1.0
    # With the disturbance state the order-q test does not settle it (N not unique there);
    # without it (the paper-only design) no stable order-2 observer exists: test_design.py.
    assert d["order_q_darouach"]["feasible"] is None


def test_design_paper_as_printed_refused():
    r = flexlink("design", str(ROOT / "config" / "paper_as_printed.yaml"), "--json")
    assert r.returncode == 3
    assert "condition 2" in r.stderr and "condition 4" in r.stderr
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert r.stdout == ""


def test_design_missing_file_and_bad_yaml(tmp_path):
    r = flexlink("design", str(tmp_path / "nope.yaml"))
    assert r.returncode == 2 and "cannot read parameters file" in r.stderr
    bad = tmp_path / "bad.yaml"
    bad.write_text("fo_smc: [unclosed\n")
    r = flexlink("design", str(bad))
    assert r.returncode == 2 and "not valid YAML" in r.stderr
    other = tmp_path / "other.yaml"
    other.write_text("someone_else:\n  ros__parameters: {a: 1}\n")
    r = flexlink("design", str(other))
    assert r.returncode == 2 and "no section for node 'fo_smc'" in r.stderr


def test_simulate_writes_outputs(tmp_path):
    out = tmp_path / "run"
    r = flexlink(
        "simulate", "--scenario", "regulation", "--duration", "2", "--out", str(out), "--quiet"
    )
    assert r.returncode == 0, r.stderr
    with open(out / "trajectory.csv") as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["t", "theta", "theta_c", "theta_t", "theta_d", "sigma", "u"]
    assert len(rows) == 2002
    m = json.loads((out / "metrics.json").read_text())
    for k in (
        "settling_time_1mrad",
        "peak_command",
        "final_tip_error_rad",
        "rms_tip_error_rad",
        "max_overshoot_rad",
    ):
        assert k in m
    assert m["settling_time_1mrad"] <= 1.2
    for png in ("positions.png", "sliding.png", "control.png"):
        assert (out / png).stat().st_size > 10_000


def test_the_positions_figure_has_the_tip_error_zoomed_to_the_1_mrad_band():
    """Issue 37: positions.png spanned 0..0.8 rad, so the 1 mrad band could not be seen: a
    panel of theta_t - theta_d in mrad with the band, zoomed to the run's tail."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from flexlink_control.io.plotting import tip_error_panel

    t = np.linspace(0.0, 4.0, 4001)
    settled = {"theta_t": np.pi / 4 - 0.4 * np.exp(-5 * t), "theta_d": np.full(t.size, np.pi / 4)}
    hunting = dict(settled, theta_t=np.pi / 4 + 6e-3 * np.sin(5 * t))
    fig, (a, b) = plt.subplots(2, 1)
    tip_error_panel(a, t, settled)
    tip_error_panel(b, t, hunting)
    assert a.get_ylim() == (-5.0, 5.0)  # settled: +-5 mrad around the band
    assert b.get_ylim()[1] == pytest.approx(9.0, rel=1e-3)  # 1.5 x the tail's 6 mrad
    band = [p for p in a.patches if p.get_label() == "within 1 mrad"]
    assert len(band) == 1
    plt.close(fig)


def test_one_file_for_node_and_cli(tmp_path):
    # node-only parameters (safety, executor, use_sim_time) in the same file do not bother the CLI
    text = (
        (ROOT / "config" / "fo_smc.yaml")
        .read_text()
        .replace(
            "    rate_hz: 1000.0\n",
            "    rate_hz: 1000.0\n    use_sim_time: false\n    executor: events\n    safety:\n    "
            "  watchdog_periods: 20\n",
            1,
        )
    )
    f = tmp_path / "fo_smc.yaml"
    f.write_text(text)
    r = flexlink("design", str(f), "--json")
    assert r.returncode == 0, r.stderr
    r = flexlink("design", str(f).replace("fo_smc.yaml", "nope.yaml"))
    assert r.returncode == 2


@pytest.mark.parametrize(
    "args, msg",
    [
        (["--out", "x.txt"], "--out must end in .gif or .mp4"),
        (["--out", "x.gif", "--fps", "0"], "--fps must be positive"),
        (["--out", "x.gif", "--speed", "-1"], "--speed must be positive"),
    ],
)
def test_animate_bad_arguments_one_line(tmp_path, args, msg):
    r = flexlink("animate", str(tmp_path / "nobag"), *args)
    assert r.returncode == 2 and msg in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_animate_missing_bag_one_line(tmp_path):
    r = flexlink("animate", str(tmp_path / "nobag"), "--out", str(tmp_path / "a.gif"))
    assert r.returncode == 2 and "no bag at" in r.stderr


def test_tune_keeps_its_time_budget_and_refuses_what_fails(tmp_path):
    # Table 1's arm cannot be made friction-stable (docs/design.md, "Hub friction"), so a tune
    # that must verify it ends with exit 3 naming the failed requirement, within its budget,
    # and writes no file.
    src = (ROOT / "config" / "fo_smc.yaml").read_text()
    f = tmp_path / "c.yaml"
    f.write_text(
        src.replace(
            "require_delay_stable: true",
            "require_delay_stable: true\n      require_friction_stable: true",
        )
    )
    out = tmp_path / "out.yaml"
    t0 = time.monotonic()
    r = flexlink("tune", str(f), "--time-budget", "3", "--out", str(out))
    assert r.returncode == 3, r.stderr
    assert "no design met the requirements" in r.stderr and "hub damping" in r.stderr
    assert time.monotonic() - t0 < 60 and not out.exists()


def test_tune_puts_a_required_friction_check_into_its_cost(tmp_path):
    # A config that requires friction stability is tuned with the friction term by default
    # (without it the search ended, on an arm whose own start passed, on a design the final
    # verification refused); an explicit --friction-weight wins.
    cfg = str(ROOT / "config" / "physical" / "fo_smc.yaml")
    r = flexlink("tune", cfg, "--time-budget", "2", "--out", str(tmp_path / "a.yaml"))
    assert "friction weight 50 in the cost" in r.stderr, r.stderr
    r = flexlink(
        "tune", cfg, "--time-budget", "2", "--friction-weight", "0", "--out", str(tmp_path / "b")
    )
    assert "friction weight" not in r.stderr, r.stderr


def test_tune_warns_when_the_declared_noise_makes_the_command_chatter(tmp_path):
    """Issue 37: tune wrote a design whose command noise was 55 % of u_max without a word.
    With 0.01 rad declared on both angles the command's std is far beyond 10 % of u_max: a
    WARNING naming what to check; the radii are rounded (no dict at full precision)."""
    src = (ROOT / "config" / "fo_smc.yaml").read_text()
    f = tmp_path / "c.yaml"
    f.write_text(
        src.replace(
            "require_delay_stable: true",
            "require_delay_stable: true\n      sensor_noise: [0.01, 0.01]",
            1,
        )
    )
    r = flexlink("tune", str(f), "--time-budget", "2", "--out", str(tmp_path / "o.yaml"))
    assert r.returncode == 0, r.stderr
    warn = [ln for ln in r.stderr.splitlines() if ln.startswith("WARNING: at the declared")]
    assert len(warn) == 1 and "check verify.sensor_noise" in warn[0], r.stderr
    share = float(warn[0].split("std is ")[1].split(" %")[0])
    assert share > 10
    radii = next(ln for ln in r.stderr.splitlines() if ln.startswith("spectral radii"))
    assert "{" not in radii and "x1: 0.9" in radii, radii
    # the shipped file declares no noise: no warning
    r = flexlink("tune", "--time-budget", "2", "--out", str(tmp_path / "p.yaml"))
    assert r.returncode == 0 and "WARNING: at the declared" not in r.stderr, r.stderr


@pytest.mark.parametrize(
    "args, msg",
    [
        (["--restarts", "0"], "--restarts must be >= 1"),
        (["--time-budget", "0"], "--time-budget"),
        (["--rho-max", "1.0"], "--rho-max must be in (0, 1)"),
    ],
)
def test_tune_bad_arguments(args, msg):
    r = flexlink("tune", *args)
    assert r.returncode == 2 and msg in r.stderr


@pytest.mark.parametrize("tool", ["design", "tune", "simulate", "robustness"])
def test_a_misspelt_node_parameter_gets_its_did_you_mean_in_every_tool(tool, tmp_path):
    """Issue 37: `flexlink design` said "unknown parameter 'safety.tip_limts'" without the
    node's "did you mean": a node-only name is a name of the file's node too."""
    f = tmp_path / "c.yaml"
    f.write_text("fo_smc:\n  ros__parameters:\n    safety:\n      tip_limts: [-1.0, 2.0]\n")
    extra = {"simulate": ["--out", str(tmp_path / "s")], "robustness": ["--out", str(tmp_path)]}
    args = (
        [tool, str(f), *extra.get(tool, [])]
        if tool != "simulate"
        else [tool, "--controller", str(f), *extra[tool]]
    )
    r = flexlink(*args)
    assert r.returncode == 2, r.stderr
    assert "unknown parameter 'safety.tip_limts' (did you mean safety.tip_limits?)" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr

"""The friction experiment (``excite.waveform: friction``) and its fit, on the simulated arm.

The arms: the physical link (``config/physical/``) with hub Coulomb friction, stiction, an
encoder's step on both angles and a tip mass, as issue 43 describes them. Targets (issue 43):
the Coulomb level within 15 % and the breakaway within 25 % on arms with Coulomb
0.003..0.02 N m, stiction up to 1.5x Coulomb, encoders of 0.1..1 mrad.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from flexlink_control.core.errors import ConfigError
from flexlink_control.core.laws.excitation import ExcitationConfig
from flexlink_control.core.laws.frictiontest import FrictionTest
from flexlink_control.sim.loader import Setup
from flexlink_control.tools.identify.friction import fit_friction

PHYSICAL = Path(__file__).resolve().parents[2] / "config" / "physical"


def run_experiment(coulomb, stiction, q, m_p, viscous=0.0, **cfg):
    """The friction experiment on the physical link; (t, hub, tip, torque, law)."""
    po = {
        "friction.coulomb": coulomb,
        "friction.stiction": stiction,
        "friction.viscous": viscous,
        "quantization": [q, q],
        "model.m_p": m_p,
        "initial_state": [0.0] * 12,
    }
    s = Setup.from_files(PHYSICAL / "fo_smc.yaml", PHYSICAL / "plant_sim.yaml", plant_overrides=po)
    law = FrictionTest(ExcitationConfig(waveform="friction", **cfg), s.plant.dt)
    s.plant.reset()
    rows = []
    while not law.finished and len(rows) < 300_000:
        yc, yt = s.plant.measure()
        r = law.step(yc, yt)
        rows.append((len(rows) * s.plant.dt, yc, yt, r.u_applied))
        s.plant.step(r.u_applied)
    t, th, tt, u = np.array(rows).T
    return t, th, tt, u, law


@pytest.mark.parametrize(
    "coulomb, stiction, q, m_p",
    [
        (0.006, 0.009, 5e-4, 0.02),  # issue 43's first arm: the excitation's fit said 0.0023
        (0.01, 0.015, 3e-4, 0.02),  # ... its second: 0.0156
    ],
)
def test_the_friction_experiment_measures_the_arms_of_the_issue(coulomb, stiction, q, m_p):
    t, th, tt, u, law = run_experiment(coulomb, stiction, q, m_p)
    f = fit_friction(t, th, u, quantum=q, theta_t=tt)
    assert f.coulomb == pytest.approx(coulomb, rel=0.15), f.summary()
    assert f.breakaway == pytest.approx(stiction, rel=0.25), f.summary()
    assert f.stiction >= f.coulomb
    assert len(f.breakaways) == 4 and len(f.cruises) == 6, f.summary()
    assert t[-1] < 1.05 * law.nominal_duration
    assert np.max(np.abs(u)) < 0.2  # a gentle experiment: far from u_max


def test_the_friction_experiment_on_arms_drawn_from_the_target_range():
    """Eight arms drawn at random (seed 2026, not chosen) from the target range, with a little
    viscous friction too: the Coulomb level within 15 % or, where it is not, within three of
    its standard errors (honest error bars); the breakaway within 25 % on every one."""
    rng = np.random.default_rng(2026)
    misses = []
    for _ in range(8):
        fc, ratio = rng.uniform(0.003, 0.02), rng.uniform(1.0, 1.5)
        q, m_p, cv = rng.uniform(1e-4, 1e-3), rng.uniform(0.0, 0.05), rng.uniform(0.0, 0.005)
        t, th, tt, u, _ = run_experiment(fc, fc * ratio, q, m_p, viscous=cv)
        f = fit_friction(t, th, u, quantum=q, theta_t=tt)
        err = abs(f.coulomb - fc)
        assert err <= max(0.15 * fc, 3.0 * f.coulomb_stderr), (fc, ratio, q, m_p, f.summary())
        assert f.breakaway == pytest.approx(fc * ratio, rel=0.25), (fc, ratio, q, f.summary())
        misses += [err > 0.15 * fc]
    assert sum(misses) <= 1, misses


def test_a_hub_that_does_not_break_away_is_said_and_the_fit_needs_cruises():
    """A breakaway beyond breakaway_max is recorded as none (the ramp gives up there); a
    recording without cruises both ways is refused with what to record."""
    cfg = dict(breakaway_max=0.004)
    t, th, tt, u, law = run_experiment(0.006, 0.009, 1e-4, 0.0, **cfg)
    assert [b for _, b in law.breakaways] == [None] * 4
    assert np.max(np.abs(u[t < 10.0])) <= 0.004 + 1e-9  # (the searches: the cruises come later)
    f = fit_friction(t, th, u, quantum=1e-4, theta_t=tt)
    assert f.breakaway is None and f.coulomb == pytest.approx(0.006, rel=0.15)
    half = t < t[-1] / 3  # the breakaway searches only
    with pytest.raises(ValueError, match="five cruises"):
        fit_friction(t[half], th[half], u[half])


def test_the_experiments_parameters_are_checked():
    with pytest.raises(ConfigError, match="friction_speeds"):
        ExcitationConfig(waveform="friction", friction_speeds=(0.1, -0.1))
    with pytest.raises(ConfigError, match="breakaway_max"):
        ExcitationConfig(waveform="friction", breakaway_max=0.6)
    with pytest.raises(ConfigError, match="friction_kp"):
        ExcitationConfig(waveform="friction", friction_kp=0.0)


def _identified_physical_link():
    """An identified model of the physical link's first two modes (no fit: its numbers)."""
    from flexlink_control.tools.identify.result import Identification

    two = np.array([0.0, 0.0])
    return Identification(
        J=0.1687,
        omega=np.array([20.53, 55.88]),
        zeta=np.array([0.05, 0.05]),
        phi_prime_0=np.array([32.8184, 10.4096]),
        phi_tip=np.array([0.3214, -1.6407]),
        length=1.0,
        stderr={"J": 0.0, "omega": two, "zeta": two},
        vaf={"theta_c": 99.9, "theta_t": 99.9},
        fit_modes=2,
        rms_residual={"theta_c": 1e-4, "theta_t": 1e-4},
        decimation=1,
        band_hz=(0.2, 100.0),
        seconds=20.0,
        samples=20000,
        dt=1e-3,
    )


def test_the_measured_breakaway_sets_the_arms_stiction_and_dither():
    """arm_configs: plant_sim sticks as the measured arm does (friction.stiction = the
    breakaway), and fo_smc dithers at twice the breakaway (control.dither_amplitude's rule),
    with the Coulomb level compensated."""
    from flexlink_control.io.recordings import DITHER_PER_BREAKAWAY, arm_configs
    from flexlink_control.sim.loader import controller_params, plant_params

    t, th, tt, u, _ = run_experiment(0.006, 0.009, 5e-4, 0.02)
    fit = fit_friction(t, th, u, quantum=5e-4, theta_t=tt)
    idn = _identified_physical_link()
    idn.extra = {"hub_friction": fit.as_dict()}
    c, p = arm_configs(idn, controller_params(), plant_params())
    assert p["friction.coulomb"] == pytest.approx(fit.coulomb, rel=1e-3)
    assert p["friction.stiction"] == pytest.approx(fit.breakaway, rel=1e-3)
    assert c["control.dither_amplitude"] == pytest.approx(
        DITHER_PER_BREAKAWAY * p["friction.stiction"], rel=0.01
    )
    assert c["control.friction_compensation"] == p["friction.coulomb"]
    # what a hub held by friction does not move under: the monitor's drift rule (safety.md)
    held = p["friction.stiction"] + c["control.dither_amplitude"] + p["friction.coulomb"]
    assert c["monitor.hub_friction"] == pytest.approx(held, rel=1e-2)


def _write_csv(path, t, u, th, tt):
    import csv

    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["t", "u", "theta_c", "theta_t"])
        w.writerows(zip(t, u, th, tt, strict=True))


def test_identify_takes_the_friction_from_the_friction_run(tmp_path):
    """``flexlink identify EXCITATION --friction FRICTION_RUN --configs DIR`` on issue 43's first
    arm: the modes from the excitation, the hub friction from the friction experiment (Coulomb
    within 15 %, the breakaway within 25 %) in the arm's plant_sim.yaml, fo_smc's dither at
    twice the breakaway; a recording without cruises given as the friction run is one line,
    exit 2."""
    import subprocess
    import sys

    from flexlink_control.core.laws.excitation import Excitation
    from flexlink_control.core.params import load_params_file

    po = {
        "friction.coulomb": 0.006,
        "friction.stiction": 0.009,
        "quantization": [5e-4, 5e-4],
        "model.m_p": 0.02,
        "initial_state": [0.0] * 12,
    }
    s = Setup.from_files(PHYSICAL / "fo_smc.yaml", PHYSICAL / "plant_sim.yaml", plant_overrides=po)
    law = Excitation(ExcitationConfig(duration=20.0, hold_before=0.0, hold_after=0.0), 1e-3)
    s.plant.reset()
    rows = []
    while not law.finished:
        yc, yt = s.plant.measure()
        r = law.step(yc, yt)
        rows.append((len(rows) * 1e-3, r.u_applied, yc, yt))
        s.plant.step(r.u_applied)
    t, u, th, tt = np.array(rows).T
    _write_csv(tmp_path / "excite.csv", t, u, th, tt)
    t, th, tt, u, _ = run_experiment(0.006, 0.009, 5e-4, 0.02)
    _write_csv(tmp_path / "friction.csv", t, u, th, tt)
    cmd = [sys.executable, "-m", "flexlink_control.cli", "identify", str(tmp_path / "excite.csv")]
    cmd += ["--modes", "2", "--length", "1.0", "--out", str(tmp_path / "m.yaml")]
    r = subprocess.run(
        cmd + ["--configs", str(tmp_path / "arm"), "--friction", str(tmp_path / "friction.csv")],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    assert "hub friction (friction experiment, 6 cruises)" in r.stderr, r.stderr
    p = load_params_file(tmp_path / "arm" / "plant_sim.yaml", "plant_sim")
    c = load_params_file(tmp_path / "arm" / "fo_smc.yaml", "fo_smc")
    assert p["friction.coulomb"] == pytest.approx(0.006, rel=0.15)
    assert p["friction.stiction"] == pytest.approx(0.009, rel=0.25)
    assert c["control.dither_amplitude"] == pytest.approx(2.0 * p["friction.stiction"], rel=0.01)
    bad = subprocess.run(
        cmd + ["--friction", str(tmp_path / "excite.csv")], capture_output=True, text=True
    )
    assert bad.returncode == 2 and "five cruises" in bad.stderr, bad.stderr
    assert len(bad.stderr.strip().splitlines()) == 1, bad.stderr

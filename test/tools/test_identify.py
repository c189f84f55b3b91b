"""Identification (flexlink_control.tools.identify) on data from the core plant, its errors, the
CSV
path, the excitation law and per-mode damping.

Targets of issue 12 (simulated data, sensor noise 1e-5 rad, 20 s at 1 kHz, 3 flexible modes of
a 5-mode arm): omega within 0.5 %, J within 1 %, phi'(0) and phi(l) within 3 %, zeta within
20 %. The arm is not the paper's (a payload, another stiffness and hub).
"""

from __future__ import annotations

import csv
import math
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest

from flexlink_control.core.errors import ConfigError
from flexlink_control.core.laws.excitation import Excitation, ExcitationConfig, excitation_torque
from flexlink_control.core.model import PhysicalParams, compute_modes, state_space
from flexlink_control.core.parameters.config import ControllerConfig
from flexlink_control.core.params import load_params_file
from flexlink_control.sim.loader import controller_params
from flexlink_control.sim.plant import Plant
from flexlink_control.tools.identify import (
    IdentificationError,
    Recording,
    identify,
    record_excitation,
)

ARM = PhysicalParams(rho=0.8, length=0.9, EI=2.5, J0=0.01, m_p=0.05, J_p=0.0, zeta=0.02)
DT = 1e-3


def _record(noise=1e-5, duration=20.0, seed=1, arm=ARM, **excite) -> tuple[Recording, object]:
    truth = compute_modes(arm, 5)
    plant = Plant(truth, DT, x0=np.zeros(12), noise_std=(noise, noise), seed=seed)
    cfg = ExcitationConfig(duration=duration, hold_before=0.0, hold_after=0.0, **excite)
    return record_excitation(Excitation(cfg, DT), plant), truth


@pytest.fixture(scope="module")
def nominal():
    rec, truth = _record()
    return rec, truth, identify(rec, 3, ARM.length)


def _rel(a, b):
    return np.abs(np.asarray(a) - np.asarray(b)) / np.abs(np.asarray(b))


def test_targets_on_the_core_plant(nominal):
    rec, truth, idn = nominal
    assert rec.samples == 20000
    assert np.all(_rel(idn.omega, truth.omega[:3]) < 0.005)
    assert _rel(idn.J, truth.J) < 0.01
    assert np.all(_rel(idn.phi_prime_0, truth.phi_prime_0[:3]) < 0.03)
    assert np.all(_rel(idn.phi_tip, truth.phi_tip[:3]) < 0.03)
    assert np.all(_rel(idn.zeta, 0.02) < 0.2)
    assert np.all(idn.phi_prime_0 > 0.0)
    assert min(idn.vaf.values()) > 99.0


def test_standard_errors_cover_the_errors(nominal):
    """Each estimate within 5 standard errors of the truth (white noise, modes above fitted)."""
    _, truth, idn = nominal
    se = idn.stderr
    assert np.all(np.abs(idn.omega - truth.omega[:3]) < 5 * se["omega"] + 1e-9)
    assert np.all(se["omega"] > 0) and se["J"] > 0
    assert abs(idn.J - truth.J) < 5 * se["J"] + 1e-6 * truth.J


def test_model_reproduces_the_truth_response(nominal):
    """The identified 3-mode model and the truth's first 3 modes: same frequency response of
    both outputs within 3 % at the modes' half-power points and at 0.5 Hz."""
    _, truth, idn = nominal
    ss_id = state_space(idn.modal())
    ss_tr = state_space(replace(truth.truncated(3), zeta=0.02))

    def frf(ss, w):
        n = ss.A.shape[0]
        return ss.C @ np.linalg.solve(1j * w * np.eye(n) - ss.A, ss.B)

    for w in [2 * math.pi * 0.5] + [float(v) * 1.02 for v in truth.omega[:3]]:
        h1, h2 = frf(ss_id, w), frf(ss_tr, w)
        assert np.all(np.abs(h1 - h2) <= 0.03 * np.abs(h2)), w


def test_parameters_fragment_is_a_valid_model(nominal, tmp_path):
    _, truth, idn = nominal
    p = controller_params()
    p.update({k: v for k, v in idn.params().items() if k != "model.modes"})
    p["model.design_modes"] = 2
    cfg = ControllerConfig.from_params(p)
    md = cfg.model.modal(3)
    assert md.zeta.shape == (3,)
    np.testing.assert_allclose(md.omega, idn.omega)
    js = idn.to_json()
    for k in ("J", "omega", "zeta", "phi_prime_0", "phi_tip"):
        assert k in js and k in js["stderr"]
    assert set(js["vaf_percent"]) == {"theta_c", "theta_t"}


def test_the_modes_above_the_requested_ones_go_into_the_arms_files(nominal):
    """identify(rec, 3) on the 5-mode arm keeps the fitted modes above the third that the record
    determines (its 39.4 and 65.3 Hz modes lie inside the chirp's band) apart from the three;
    arm_configs writes them into the arm's model and truth (a move planned without them leaves
    them ringing: bench/bench_chain.py), the design keeps 2 of the requested modes, and
    ``above=False`` writes the three alone."""
    from flexlink_control.io.recordings import arm_configs
    from flexlink_control.sim.loader import plant_params

    _, truth, idn = nominal
    assert idn.nmodes == 3 and idn.nabove >= 1
    n = 3 + idn.nabove
    assert np.all(_rel(idn.above["omega"], truth.omega[3:n]) < 0.01)
    assert np.all(idn.above["stderr"]["omega"] < 0.01 * idn.above["omega"])
    full = idn.with_above()
    assert full.nmodes == n and full.nabove == 0
    np.testing.assert_array_equal(full.omega[:3], idn.omega)
    assert full.stderr["omega"].shape == (n,) and full.stderr["J"] == idn.stderr["J"]
    c, p = arm_configs(idn, controller_params(), plant_params())
    assert (
        c["verify.truth_modes"] == n
        and p["model.modes"] == n
        and len(p["initial_state"]) == 2 * n + 2
    )
    assert c["model.design_modes"] == 2
    c, p = arm_configs(idn, controller_params(), plant_params(), above=False)
    assert c["verify.truth_modes"] == 3 and p["model.modes"] == 3


def test_csv_path_and_cli(nominal, tmp_path):
    rec, truth, _ = nominal
    f = tmp_path / "arm.csv"
    with f.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["theta_t", "t", "u", "theta_c", "extra"])  # any order, more allowed
        for k in range(rec.samples):
            w.writerow([rec.theta_t[k], rec.t[k], rec.u[k], rec.theta_c[k], 0])
    out = tmp_path / "m" / "model.yaml"
    r = subprocess.run(
        [sys.executable, "-m", "flexlink_control.cli", "identify", str(f), "--modes", "3"]
        + ["--length", "0.9", "--out", str(out), "--json", "--configs", str(tmp_path / "arm")]
        + ["--validate", str(f)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    import json

    doc = json.loads(r.stdout)
    assert np.all(_rel(doc["omega"], truth.omega[:3]) < 0.005)
    # validated on its own record: the fit's model with the nuisance refitted is the fit
    v = doc["validation"]
    assert all(abs(x - 1.0) < 1e-6 for x in v["rms_ratio"].values()), v
    assert "validation on " in r.stderr and "not used in the fit" in r.stderr, r.stderr
    frag = load_params_file(out, "fo_smc")  # the /** fragment serves any node
    assert frag["model.source"] == "table" and len(frag["model.zeta"]) == 3
    c = load_params_file(tmp_path / "arm" / "fo_smc.yaml", "fo_smc")
    # the modes above the three asked for that the record determines (this arm's 39.4 and
    # 65.3 Hz lie inside the chirp's band) are in the arm's files, not in the model fragment
    above = doc["modes_above"]
    n = 3 + len(above["omega"])
    assert n > 3 and np.all(_rel(above["omega"], truth.omega[3:n]) < 0.01), above
    assert c["surface.mode"] == "auto" and c["verify.truth_modes"] == n
    assert c["model.design_modes"] == 2 and len(c["model.omega"]) == n
    assert c["reference.feedforward"] == "quasi_static"
    assert load_params_file(tmp_path / "arm" / "plant_sim.yaml", "plant_sim")["model.modes"] == n


# ----------------------------------------------------------------------------- errors


def _cli(*args):
    return subprocess.run(
        [sys.executable, "-m", "flexlink_control.cli", "identify", *args],
        capture_output=True,
        text=True,
        timeout=120,
    )


def test_cli_errors_are_one_line_exit_2(tmp_path):
    f = tmp_path / "bad.csv"
    f.write_text("t,u,theta_c\n0,0,0\n")
    r = _cli(str(f), "--modes", "3", "--length", "1", "--out", str(tmp_path / "m.yaml"))
    assert r.returncode == 2 and "missing column(s) theta_t" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    r = _cli(str(tmp_path / "none"), "--modes", "3", "--length", "1", "--out", "x.yaml")
    assert r.returncode == 2 and "no recording at" in r.stderr
    d = tmp_path / "dir"
    d.mkdir()
    r = _cli(str(d), "--modes", "3", "--length", "1", "--out", "x.yaml")
    assert r.returncode == 2 and "metadata.yaml is missing" in r.stderr


def _rec(n=2000, **over):
    t = np.arange(n) * DT
    a = dict(t=t, u=np.sin(t * 40.0), theta_c=np.zeros(n), theta_t=np.zeros(n))
    a.update(over)
    return Recording(**a)


def test_stamps_must_increase_uniformly():
    t = np.arange(100) * DT
    t[50] = t[49]
    with pytest.raises(IdentificationError, match="do not increase at sample 50"):
        _rec(100, t=t)
    t = np.arange(100) * DT
    t[60:] += 0.0005
    with pytest.raises(IdentificationError, match="not uniformly sampled"):
        _rec(100, t=t)
    with pytest.raises(IdentificationError, match="not finite at sample 3"):
        _rec(10, u=np.array([0, 0, 0, np.nan, 0, 0, 0, 0, 0, 0.0]))


def test_no_torque_saturated_torque_and_too_few_samples():
    with pytest.raises(IdentificationError, match="torque is zero"):
        identify(_rec(u=np.zeros(2000)), 3, 1.0)
    with pytest.raises(IdentificationError, match="mostly saturated"):
        identify(_rec(u=0.5 * np.sign(np.sin(np.arange(2000) * 0.05))), 3, 1.0)
    with pytest.raises(IdentificationError, match="fewer than the .* parameters"):
        identify(_rec(n=30), 3, 1.0)


def test_too_short_for_the_lowest_mode(nominal):
    """1.2 s cut from the chirp where it passes the lowest mode (3.87 Hz at 9.5 s): the mode is
    seen, but 4.6 periods are fewer than the 5 asked for."""
    rec, _, _ = nominal
    k = slice(9000, 10200)
    cut = Recording(rec.t[k], rec.u[k], rec.theta_c[k], rec.theta_t[k])
    with pytest.raises(
        IdentificationError, match="too short for the lowest mode: 1.2 s holds 4.6"
    ):
        identify(cut, 1, ARM.length)
    with pytest.raises(IdentificationError, match="record longer"):
        identify(
            Recording(rec.t[:1000], rec.u[:1000], rec.theta_c[:1000], rec.theta_t[:1000]), 3, 1
        )


def test_no_excitation_in_the_band_of_a_mode():
    rec, _ = _record(duration=10.0, f_low=0.2, f_high=12.0)  # modes 3.9, 9.1, 20.4 Hz
    with pytest.raises(IdentificationError, match="(of 3 modes in|lies above) the excited band"):
        identify(rec, 3, ARM.length, extra_modes=0)


# ----------------------------------------------------------------------------- excitation


def test_excitation_law():
    cfg = ExcitationConfig(duration=2.0, hold_before=0.5, hold_after=0.5, amplitude=0.2)
    x = excitation_torque(cfg, DT)
    assert x.size == 2000 and abs(np.max(np.abs(x)) - 0.2) < 1e-12
    law = Excitation(cfg, DT)
    r = law.step(0.1, 0.1)  # the set angle is the first hub angle (relative)
    assert law.set_angle == 0.1 and r.u_applied == 0.0 and law.phase == "hold_before"
    r = law.step(0.2, 0.2)  # 0.1 rad past the set angle: the PD pushes back
    assert r.u_applied < -cfg.kp * 0.1 + 1e-12
    for _ in range(2997):
        law.step(0.1, 0.1)
    assert not law.finished
    law.step(0.1, 0.1)
    assert law.finished and law.step(5.0, 5.0).u_applied == 0.0
    ms = excitation_torque(replace(cfg, waveform="multisine", lines=50), DT)
    assert abs(np.max(np.abs(ms)) - 0.2) < 1e-12


def test_excitation_rejects_bad_settings():
    with pytest.raises(ConfigError, match="amplitude must be in"):
        ExcitationConfig(amplitude=0.6)
    with pytest.raises(ConfigError, match="f_low .* must be below"):
        ExcitationConfig(f_low=10.0, f_high=5.0)
    with pytest.raises(ConfigError, match="Nyquist"):
        Excitation(ExcitationConfig(f_high=600.0), DT)
    with pytest.raises(ConfigError, match="waveform"):
        ExcitationConfig(waveform="square")


def test_model_zeta_per_mode():
    p = controller_params()
    p["model.zeta"] = [0.01, 0.03, 0.05, 0.07, 0.09]
    md = ControllerConfig.from_params(p).model.modal(5)
    np.testing.assert_allclose(md.zeta, [0.01, 0.03, 0.05, 0.07, 0.09])
    ss = state_space(md, 2)
    # damping row of mode 2: -2 zeta_2 omega_2
    assert ss.A[3 + 2, 3 + 2] == pytest.approx(-2 * 0.03 * md.omega[1])
    p["model.zeta"] = [0.01, 0.03]
    with pytest.raises(ConfigError, match="lists 2 damping ratios but 5 modes"):
        ControllerConfig.from_params(p).model.modal(5)
    p["model.zeta"] = [0.01, 2.0]
    with pytest.raises(ConfigError, match="above the upper bound"):
        ControllerConfig.from_params(p)


# ----------------------------------------------------------------------------- bags


def _write_bag(
    path, rec: Recording, *, commands=True, swap_every=0, skip=(), effort=False, epoch_s=1
):
    """A bag as flexlink record writes it, from a recording (receive times 100 us after the
    stamps; every ``swap_every``-th command arrives before its measurement; ``effort``: the
    measurement carries the torque of the period before it, as plant_sim's does)."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_KILTED)
    JS = ts.types["sensor_msgs/msg/JointState"]
    Header = ts.types["std_msgs/msg/Header"]
    Time = ts.types["builtin_interfaces/msg/Time"]
    F64 = ts.types["std_msgs/msg/Float64MultiArray"]
    Layout = ts.types["std_msgs/msg/MultiArrayLayout"]
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        cj = w.add_connection("/joint_states", JS.__msgtype__, typestore=ts)
        cc = (
            w.add_connection("/effort_controller/commands", F64.__msgtype__, typestore=ts)
            if commands
            else None
        )
        for k in range(rec.samples):
            ns = int(round(rec.t[k] * 1e9)) + epoch_s * 1_000_000_000
            js = JS(
                header=Header(stamp=Time(sec=ns // 10**9, nanosec=ns % 10**9), frame_id=""),
                name=["hub", "tip"],
                position=np.array([rec.theta_c[k], rec.theta_t[k]]),
                velocity=np.array([], dtype=float),
                effort=np.array([rec.u[k - 1] if k else 0.0, 0.0] if effort else [], dtype=float),
            )
            msgs = [(ns + 50_000, cj, ts.serialize_cdr(js, JS.__msgtype__))]
            if cc is not None and k not in skip:
                cmd = F64(layout=Layout(dim=[], data_offset=0), data=np.array([rec.u[k]]))
                late = swap_every and k % swap_every == 0
                msgs.append(
                    (
                        ns + (20_000 if late else 100_000),
                        cc,
                        ts.serialize_cdr(cmd, F64.__msgtype__),
                    )
                )
            for t, c, raw in sorted(msgs, key=lambda m: m[0]):
                w.write(c, t, raw)


def test_bag_pairs_commands_by_count_whatever_the_arrival_order(nominal, tmp_path):
    from flexlink_control.io.recordings import load_recording

    rec, _, _ = nominal
    short = Recording(rec.t[:3000], rec.u[:3000], rec.theta_c[:3000], rec.theta_t[:3000])
    _write_bag(tmp_path / "b", short, swap_every=7)
    got, info = load_recording(tmp_path / "b")
    assert info["pairing"] == "by count" and info["used"] == 3000
    np.testing.assert_array_equal(got.u, short.u)
    np.testing.assert_allclose(got.t - got.t[0], short.t, atol=1e-9)


def test_bag_with_missing_commands_pairs_by_arrival_and_holds(nominal, tmp_path):
    from flexlink_control.io.recordings import load_recording

    rec, _, _ = nominal
    short = Recording(rec.t[:500], rec.u[:500], rec.theta_c[:500], rec.theta_t[:500])
    _write_bag(tmp_path / "b", short, skip=(10, 11))
    got, info = load_recording(tmp_path / "b")
    assert info["pairing"] == "by arrival" and info["unanswered"] == 2
    assert got.u[10] == got.u[11] == short.u[9] and got.u[12] == short.u[12]


def test_bag_with_measured_effort_uses_it(nominal, tmp_path):
    from flexlink_control.io.recordings import load_recording

    rec, _, _ = nominal
    short = Recording(rec.t[:400], rec.u[:400], rec.theta_c[:400], rec.theta_t[:400])
    _write_bag(tmp_path / "b", short, effort=True, skip=(5, 6, 7))  # commands do not matter
    got, info = load_recording(tmp_path / "b")
    assert info["pairing"].startswith("measured")
    assert got.samples == 399  # the last measurement's torque is not known yet
    np.testing.assert_array_equal(got.u, short.u[:399])


def test_bag_without_commands_or_effort_is_refused(nominal, tmp_path):
    rec, _, _ = nominal
    short = Recording(rec.t[:100], rec.u[:100], rec.theta_c[:100], rec.theta_t[:100])
    _write_bag(tmp_path / "b", short, commands=False)
    r = _cli(str(tmp_path / "b"), "--modes", "3", "--length", "1", "--out", "x.yaml")
    assert r.returncode == 2 and "carries no hub effort" in r.stderr, r.stderr
    assert "/effort_controller/commands" in r.stderr and "Traceback" not in r.stderr


def test_bag_of_joint_states_with_effort_alone_is_identified(nominal, tmp_path):
    """The driver's effort in /joint_states, the torque source docs/your-arm.md calls the best:
    no command topic needed (issue 37)."""
    from flexlink_control.io.recordings import load_recording

    rec, _, _ = nominal
    short = Recording(rec.t[:400], rec.u[:400], rec.theta_c[:400], rec.theta_t[:400])
    _write_bag(tmp_path / "b", short, commands=False, effort=True)
    got, info = load_recording(tmp_path / "b")
    assert info["pairing"].startswith("measured") and info["commands"] == 0
    np.testing.assert_array_equal(got.u, short.u[:399])


def _with_gaps(rec: Recording, drop):
    """The recording's columns without the samples ``drop`` (not a Recording: it refuses)."""
    from types import SimpleNamespace

    keep = np.setdiff1d(np.arange(rec.samples), np.asarray(drop))
    return SimpleNamespace(
        t=rec.t[keep],
        u=rec.u[keep],
        theta_c=rec.theta_c[keep],
        theta_t=rec.theta_t[keep],
        samples=keep.size,
    )


def test_a_recording_with_gaps_is_refused_with_or_without_uniform(nominal, tmp_path):
    """Lost samples (issue 37: a recorder that kept 17237 of 24520): never fitted across,
    --uniform or not; the refusal names the gaps and the longest stretch without one, which
    --span then identifies."""
    rec, _, _ = nominal
    short = Recording(rec.t[:6000], rec.u[:6000], rec.theta_c[:6000], rec.theta_t[:6000])
    lost = [*range(1000, 1003), 4500]
    keep = np.setdiff1d(np.arange(6000), lost)
    for uniform in (False, True):
        with pytest.raises(IdentificationError) as e:
            Recording(
                short.t[keep],
                short.u[keep],
                short.theta_c[keep],
                short.theta_t[keep],
                uniform=uniform,
            )
        msg = str(e.value)
        assert "2 gap(s) in the stamps, 4 samples missing" in msg, msg
        assert "the largest 4 ms at t = 0.999 s" in msg, msg
        assert "--span 1.003:4.499" in msg, msg
    # through a bag and the CLI: one line, exit 2, the recorder's count named when it has one
    _write_bag(tmp_path / "b", _with_gaps(short, lost))
    meta = tmp_path / "b" / "metadata.yaml"
    import yaml

    doc = yaml.safe_load(meta.read_text())
    doc["rosbag2_bagfile_information"]["custom_data"] = {
        "flexlink/losses": '{"lost": {"/joint_states": 4}, "stored": {"/joint_states": 5996}}'
    }
    meta.write_text(yaml.safe_dump(doc))
    for extra in ((), ("--uniform",)):
        r = _cli(str(tmp_path / "b"), "--modes", "2", "--length", "1", "--out", "x.yaml", *extra)
        assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
        assert "the recorder lost 4 of 6000 /joint_states messages" in r.stderr, r.stderr
        assert len(r.stderr.strip().splitlines()) == 1, r.stderr
    from flexlink_control.io.recordings import load_recording

    got, info = load_recording(tmp_path / "b", span=(1.003, 4.499))
    assert got.samples == 3497 and info["span"] == [1.003, 4.499]
    np.testing.assert_allclose(got.t[0], 1.003, atol=1e-9)  # the times as in the bag
    np.testing.assert_array_equal(got.theta_t, short.theta_t[1003:4500])
    with pytest.raises(IdentificationError, match="holds 0 samples"):
        load_recording(tmp_path / "b", span=(9.0, 10.0))


def test_a_late_torque_is_estimated_and_does_not_bias_the_model():
    """The plant applies each torque 0.55 samples late (a command that arrives in the middle of
    its period, as in real time): the delay is found and the targets still hold."""
    truth = compute_modes(ARM, 5)
    plant = Plant(truth, DT, x0=np.zeros(12), noise_std=(1e-5, 1e-5), seed=3, delay=0.55)
    cfg = ExcitationConfig(duration=10.0, hold_before=0.0, hold_after=0.0)
    idn = identify(record_excitation(Excitation(cfg, DT), plant), 3, ARM.length)
    assert abs(idn.extra["delay_samples"] - 0.55) < 0.02
    assert np.all(_rel(idn.omega, truth.omega[:3]) < 0.005)
    assert np.all(_rel(idn.phi_tip, truth.phi_tip[:3]) < 0.03)
    assert np.all(_rel(idn.zeta, 0.02) < 0.2)


def test_plant_reports_the_torque_averaged_over_the_period():
    plant = Plant(compute_modes(ARM, 2), DT, x0=np.zeros(6))
    plant.step(0.2)
    assert plant.torque == 0.2
    plant.step(9.0)
    assert plant.torque == plant.u_max  # after saturation
    rt = Plant(compute_modes(ARM, 2), DT, x0=np.zeros(6))  # real time: commands as they arrive
    rt.advance([(0.0, 0.2)])
    rt.advance([(0.25, 0.4)])  # 0.2 for a quarter of the period, then 0.4
    assert rt.torque == pytest.approx(0.25 * 0.2 + 0.75 * 0.4)


def test_identification_figures_and_the_measured_response(nominal, tmp_path):
    """identify --plots: the measured frequency response (Welch, from the recorded torque) is
    the truth's where the coherence is high (within 5 % in magnitude), the fitted model's too;
    both figures are written."""
    from flexlink_control.io.plotting import empirical_frf, identification_figures, model_frf

    rec, truth, idn = nominal
    f, H, coh = empirical_frf(rec.u, rec.theta_t, rec.dt, 4096)
    ok = (coh > 0.99) & (f > 0.5) & (f < 0.8 * idn.band_hz[1])
    assert ok.sum() > 50
    tr = model_frf(state_space(replace(truth, zeta=0.02)), f[ok], rec.dt)[1]
    fit = model_frf(state_space(idn.modal()), f[ok], rec.dt)[1]
    assert np.median(np.abs(np.abs(H[ok]) / np.abs(tr) - 1.0)) < 0.05
    assert np.median(np.abs(np.abs(fit) / np.abs(tr) - 1.0)) < 0.05
    paths = identification_figures(rec, idn, tmp_path / "plots")
    assert [p.name for p in paths] == ["frf.png", "residuals.png"]
    assert all(p.stat().st_size > 10_000 for p in paths)
    assert idn.residuals["theta_c"].shape == (rec.samples,)


def test_the_measured_phase_is_drawn_on_the_models_branch():
    """frf.png's hub phase was 360 degrees off (issue 37): the measured phase is the model's
    plus its wrapped deviation, so the two curves sit on one branch whatever unwrap does."""
    from flexlink_control.io.plotting import measured_phase

    f = np.linspace(0.1, 10.0, 200)
    # the model starts at -177 deg, the first measured point 5 deg below: -182, wrapped +178
    M = np.exp(-1j * (np.pi - 0.05 + 0.5 * (f - 0.1)))
    noise = np.exp(1j * np.deg2rad(np.where(np.arange(200) % 2, 5.0, -5.0)))
    H = M * noise
    ph_m, ph_h = measured_phase(H, M)
    np.testing.assert_allclose(ph_h - ph_m, np.where(np.arange(200) % 2, 5.0, -5.0), atol=1e-9)
    # what a separate unwrap of the noisy measurement does: a 360-degree offset
    sep = np.degrees(np.unwrap(np.angle(H)))
    assert np.max(np.abs(sep - ph_h)) > 300


def test_sensor_noise_is_measured_and_carried_into_the_configs(nominal):
    """The fit's residuals measure the sensors' noise: 1e-5 rad white noise on both angles (the
    record above) comes out within 10 %; arm_configs puts it in verify.sensor_noise (what
    flexlink tune weighs) and in plant_sim's noise_std."""
    from flexlink_control.io.recordings import arm_configs
    from flexlink_control.sim.loader import plant_params

    _, _, idn = nominal
    hub, tip = idn.sensor_noise()
    assert hub == pytest.approx(1e-5, rel=0.1) and tip == pytest.approx(1e-5, rel=0.1)
    c, p = arm_configs(idn, controller_params(), plant_params())
    assert c["verify.sensor_noise"] == [hub, tip] and p["noise_std"] == [hub, tip]
    assert ControllerConfig.from_params(c).verify.sensor_noise == (hub, tip)
    # no hub friction on this arm: none found beyond its standard error, none written
    fr = idn.extra["hub_friction"]
    assert fr["coulomb_N_m"] < 3 * fr["coulomb_stderr"] + 1e-6, fr
    assert p.get("friction.coulomb", 0.0) == 0.0 and c.get("control.dither_amplitude", 0.0) == 0.0
    # only what the table model uses (issue 37: rho 0.5, EI 1.0 beside source: table)
    for q in (c, p):
        assert q["model.source"] == "table"
        assert not {"model.rho", "model.EI", "model.J0", "model.m_p", "model.J_p"} & set(q)
    # a deflection sensor: the tip angle was theta_c + alpha, alpha's own noise what is left
    d = idn.sensor_noise("deflection")
    r = idn.residuals
    from flexlink_control.tools.identify import white_noise_std

    assert d[0] == hub and d[1] == pytest.approx(white_noise_std(r["theta_t"] - r["theta_c"]))
    assert d[1] == pytest.approx(math.sqrt(2) * 1e-5, rel=0.15)  # both angles' noise in alpha


def test_bag_stamps_at_the_epoch_keep_their_nanoseconds(nominal, tmp_path):
    """A driver stamps with the wall clock: 1.8e9 s since 1970. As float seconds those stamps are
    resolved to 2.4e-7 s, which made 1 ms steps 0.999936 / 1.000192 ms and the median step of a
    uniform record 6.4e-5 short (every identified frequency 0.0064 % high, 133 of its standard
    errors on the practice arm). Loaded from integer nanoseconds, the period is exact."""
    from flexlink_control.io.recordings import load_recording

    rec, _, _ = nominal
    short = Recording(rec.t[:3000], rec.u[:3000], rec.theta_c[:3000], rec.theta_t[:3000])
    _write_bag(tmp_path / "b", short, epoch_s=1_797_772_510)
    for uniform in (False, True):
        got, _ = load_recording(tmp_path / "b", uniform=uniform)
        assert got.dt == pytest.approx(1e-3, rel=1e-12), (uniform, got.dt)
        np.testing.assert_allclose(np.diff(got.t), 1e-3, rtol=1e-9)
        assert got.t[0] == 0.0


@pytest.mark.slow  # six fits: about 40 s
def test_standard_errors_are_right_at_their_stated_rate():
    """A Monte Carlo of fits: six 6 s records (noise 1e-5 rad, each its own seed), stamped in
    software (each 0..0.3 ms late, exponential: the samples uniform, --uniform), so that the
    period comes from the stamps with its standard error. Over the 78 estimates (frequencies,
    damping, phi'(0), phi(l), J), at least 85 % of the actual errors lie within 1.96 of the
    stated standard errors and 95 % within 3 (the normal rates are 95 % and 99.7 %). Measured
    here: 92 % and 97 % (39 estimates of three 8 s fits)."""
    zs = []
    for seed in range(6):
        rec, truth = _record(duration=6.0, seed=seed + 10)
        rng = np.random.default_rng(seed)
        t = rec.t + rng.exponential(1e-4, rec.t.size)
        rec = Recording(t, rec.u, rec.theta_c, rec.theta_t, uniform=True)
        assert 0 < rec.dt_stderr < 1e-8 and rec.dt == pytest.approx(DT, rel=1e-5)
        idn = identify(rec, 3, ARM.length)
        for k, tv in [
            ("omega", truth.omega[:3]),
            ("zeta", np.full(3, ARM.zeta)),
            ("phi_prime_0", truth.phi_prime_0[:3]),
            ("phi_tip", truth.phi_tip[:3]),
            ("J", truth.J),
        ]:
            err = np.atleast_1d(getattr(idn, k)) - np.atleast_1d(tv)
            zs.append(err / np.atleast_1d(idn.stderr[k]))
    z = np.abs(np.concatenate(zs))
    assert z.size == 78
    assert np.mean(z < 1.96) >= 0.85 and np.mean(z < 3.0) >= 0.95, np.sort(z)[-10:]


def test_jittered_stamps_are_not_gaps_and_lost_samples_among_them_are():
    """Software stamps 0..1 ms late (exponential, mean 0.1 ms: steps up to 1.9 periods) are no
    gap; three samples lost among them are one gap of 3."""
    from flexlink_control.tools.identify import find_gaps

    rng = np.random.default_rng(3)
    t = np.arange(20000) * DT + rng.exponential(1e-4, 20000)
    assert np.max(np.diff(t)) > GAP_STEPS_SEEN * DT and find_gaps(t).count == 0
    g = find_gaps(np.delete(t, [7000, 7001, 7002]))
    assert g.count == 1 and g.missing.tolist() == [3] and g.at.tolist() == [6999]


GAP_STEPS_SEEN = 1.5  # steps this long occur in the jittered record above


def test_sensor_noise_apart_from_misfit_on_an_arm_with_friction_and_an_encoder():
    """Issue 37: on an arm with hub friction and a 0.77 mrad encoder the residuals' rms gave
    verify.sensor_noise about 40 x the truth (friction left in them), and the noise-aware tune
    used it. The white part of the residuals, and at least the encoder's step / sqrt(12) for a
    quantised channel: within 2 x of the truth (the encoder's step / sqrt(12) and the white
    noise together); the step itself is recognised."""
    from flexlink_control.sim.plant import Friction
    from flexlink_control.tools.identify import quantum, white_noise_std

    q = 0.77e-3
    truth = compute_modes(ARM, 5)
    plant = Plant(
        truth,
        DT,
        x0=np.zeros(12),
        noise_std=(1e-5, 1e-5),
        quantization=(q, q),
        friction=Friction(coulomb=0.02, stiction=0.03),
        seed=4,
    )
    cfg = ExcitationConfig(duration=20.0, hold_before=0.0, hold_after=0.0)
    rec = record_excitation(Excitation(cfg, DT), plant)
    assert quantum(rec.theta_c) == pytest.approx(q, rel=1e-6)
    idn = identify(rec, 2, ARM.length)
    sigma = math.hypot(q / math.sqrt(12.0), 1e-5)
    hub, tip = idn.sensor_noise()
    assert sigma / 2 <= hub <= 2 * sigma and sigma / 2 <= tip <= 2 * sigma, (hub, tip, sigma)
    # the misfit the rms counted as noise: far above it here
    assert idn.rms_residual["theta_c"] > 2 * hub or idn.rms_residual["theta_t"] > 2 * tip
    # Issue 37's damping target (within 20 %): the hub friction fitted with the modes. Without
    # it the first mode's zeta came out 1.94 x the truth (the stick-slip read as damping).
    np.testing.assert_allclose(idn.zeta, [ARM.zeta, ARM.zeta], rtol=0.2)
    fr = idn.extra["hub_friction"]
    assert fr["coulomb_N_m"] == pytest.approx(0.02, rel=0.1), fr
    assert fr["viscous_N_m_s_per_rad"] < 1e-3, fr
    # carried into the arm's files: plant_sim sticks as the arm does, fo_smc dithers
    from flexlink_control.io.recordings import arm_configs
    from flexlink_control.sim.loader import plant_params

    c, p = arm_configs(idn, controller_params(), plant_params())
    assert p["quantization"] == pytest.approx([q, q], rel=1e-6)
    # the noise beyond the encoder's step: the step's own error is plant_sim's quantisation
    for n, m in zip(p["noise_std"], (hub, tip), strict=True):
        assert n == pytest.approx(math.sqrt(max(m * m - q * q / 12.0, 0.0)))
        assert n < m and c["verify.sensor_noise"] == [hub, tip]
    assert p["friction.coulomb"] == pytest.approx(0.02, rel=0.1)
    assert c["control.dither_amplitude"] == pytest.approx(2.5 * p["friction.coulomb"], rel=0.01)
    assert c["control.friction_compensation"] == p["friction.coulomb"]
    blind = identify(rec, 2, ARM.length, friction=False)
    assert blind.zeta[0] > 1.5 * ARM.zeta, blind.zeta
    # white noise alone: the second difference gives its std; a slow misfit barely adds
    rng = np.random.default_rng(0)
    t = np.arange(20000) * DT
    e = rng.normal(0.0, 1e-4, t.size)
    assert white_noise_std(e) == pytest.approx(1e-4, rel=0.03)
    assert white_noise_std(e + 0.01 * np.sin(2 * np.pi * t)) == pytest.approx(1e-4, rel=0.03)
    assert quantum(e) == 0.0


def test_a_mode_the_fit_dropped_is_named_in_the_refusal():
    """Issue 37: --modes 3 was refused with "excite higher frequencies" although the data
    showed the third mode. A mode the fit dropped is named with its frequency and hub residue,
    and why: undetermined (excite harder) or negative (no mode of this arm)."""
    truth = compute_modes(ARM, 5)
    plant = Plant(truth, DT, x0=np.zeros(12), noise_std=(3e-4, 3e-4), seed=1)
    cfg = ExcitationConfig(
        duration=20.0, hold_before=0.0, hold_after=0.0, amplitude=0.05, f_high=20.0
    )
    rec = record_excitation(Excitation(cfg, DT), plant)
    with pytest.raises(IdentificationError) as e:
        identify(rec, 3, ARM.length)
    msg = str(e.value)
    assert "found 2 of 3 modes" in msg and "the fit also had " in msg, msg
    assert "Hz (hub residue " in msg and "excite that band harder" in msg, msg


def test_white_residuals_keep_the_white_noise_errors(nominal):
    """White sensor noise: the residuals are white (lag-1 autocorrelation near 0), the robust
    standard errors are the usual ones (within 2x, no warning)."""
    _, _, idn = nominal
    w = idn.extra["residual_whiteness"]
    assert abs(w["lag1"]["theta_c"]) < 0.2 and abs(w["lag1"]["theta_t"]) < 0.2, w
    assert w["inflation"] < 2.0, w


def test_a_drift_the_model_lacks_is_said_and_widens_the_error_bars():
    """A slow drift on both readings that no model of the arm explains (5 mrad at 0.13 Hz, a
    sensor's offset wandering): the residuals keep it (lag-1 autocorrelation near 1), identify
    says so in a WARNING line, and the standard errors are the correlation-robust ones, several
    times the white-noise ones (issue 43: a fit with a +-20 mrad drift in its residuals was
    accepted without a word, its error bars those of white residuals)."""
    rec, truth = _record(duration=12.0)
    drift = 5e-3 * np.sin(2 * np.pi * 0.13 * rec.t + 0.4)
    rec = Recording(rec.t, rec.u, rec.theta_c + drift, rec.theta_t + drift)
    said = []
    idn = identify(rec, 3, ARM.length, progress=said.append)
    w = idn.extra["residual_whiteness"]
    assert w["lag1"]["theta_c"] > 0.9 and w["lag1"]["theta_t"] > 0.9, w
    assert w["inflation"] > 2.0 and w["lags"] > 10, w
    assert any(s.startswith("WARNING: the residuals are not white") for s in said), said


def test_the_model_is_validated_on_a_recording_it_was_not_fitted_to(nominal):
    """validate(): the model of the nominal 20 s chirp driven by a multisine recorded with other
    noise (its own offsets and initial state fitted, nothing else) explains it as well as its
    own record (rms within VALIDATION_RMS_RATIO of the fit's); a model fitted to a chirp that
    stopped at 12 Hz (two modes, asked for two) leaves the multisine's 20, 39 and 65 Hz modes
    unexplained and says so (``worse``)."""
    from flexlink_control.tools.identify.validation import VALIDATION_RMS_RATIO, validate

    _, _, idn = nominal
    other, _ = _record(seed=7, duration=10.0, waveform="multisine")
    v = validate(idn, other)
    assert v["samples"] == other.samples and not v["worse"], v
    assert all(r < VALIDATION_RMS_RATIO for r in v["rms_ratio"].values()), v
    assert v["vaf_percent"]["theta_c"] > 99.9 and v["vaf_percent"]["theta_t"] > 99.9, v
    low, _ = _record(duration=20.0, f_high=12.0)
    narrow = identify(low, 2, ARM.length, extra_modes=0)
    w = validate(narrow, other)
    assert w["worse"], w
    with pytest.raises(IdentificationError, match="period"):
        validate(idn, replace(other, t=other.t * 2.0))


def test_residuals_that_the_torque_predicts_are_said(nominal):
    """Ljung's residual test: the 3-mode model of the nominal record leaves residuals that the
    torque of the 200 samples before does not predict (every lag within the 1 % bound for the
    largest of them); asked for 2 modes with none above fitted, the third mode's response is
    left in the residuals, correlated with the torque beyond the bound, and said."""
    rec, _, idn = nominal
    xc = idn.extra["residual_input_correlation"]
    assert xc["lags"] == 200
    assert xc["theta_c"]["ratio"] < 1.0 and xc["theta_t"]["ratio"] < 1.0, xc
    said = []
    two = identify(rec, 2, ARM.length, extra_modes=0, progress=said.append)
    xc2 = two.extra["residual_input_correlation"]
    assert xc2["theta_c"]["ratio"] > 2.0 and xc2["theta_t"]["ratio"] > 2.0, xc2
    assert any("residuals correlate with the torque" in s for s in said), said

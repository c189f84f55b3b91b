"""The pages' command blocks run as written (scripts/docs_check.py): the harness itself, fast,
and every page in order, in the slow tier (real-time nodes, a tune, the demo)."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import pytest

from rosutil import ROOT, new_domain_id, realtime_capable, ros_env

sys.path.insert(0, str(ROOT / "scripts"))
import docs_check  # noqa: E402


def _page(tmp_path, text):
    p = tmp_path / "page.md"
    p.write_text(text)
    return p


def test_blocks_directives_and_roles(tmp_path):
    page = _page(
        tmp_path,
        "intro\n\n```bash\nflexlink design   # verify\nflexlink tune a.yaml \\\n"
        "    --out b.yaml\n```\n\n<!-- docs-check: skip: needs a cluster -->\n```bash\n"
        "dask scheduler\n```\n\n<!-- docs-check: for 4 s -->\n```bash\n"
        "flexlink record --out run\nros2 run flexlink_control fo_smc --ros-args -p x:=1\n"
        "ros2 run flexlink_control excite\n```\n\n```yaml\nnot: run\n```\n",
    )
    b = docs_check.blocks(page, "page.md")
    assert [x.line for x in b] == [3, 10, 15]  # the opening fences
    assert b[0].commands == [
        (4, "flexlink design"),
        (5, "flexlink tune a.yaml      --out b.yaml"),
    ]
    assert b[1].skip == "needs a cluster" and b[2].run_for == 4.0
    roles = [docs_check.is_daemon(c) for _, c in b[2].commands]
    assert roles == [True, True, False]  # excite ends by itself
    assert docs_check.with_tune_budget(b[0].commands[1][1], 40).endswith("--time-budget 40")
    assert docs_check.with_tune_budget("flexlink tune a --time-budget 9", 40).endswith("9")
    assert docs_check._strip_comment("echo '# kept' # dropped") == "echo '# kept' "


def test_unknown_directive_is_refused(tmp_path):
    page = _page(tmp_path, "<!-- docs-check: sometimes -->\n```bash\nls\n```\n")
    with pytest.raises(SystemExit, match="unknown docs-check directive"):
        docs_check.blocks(page, "page.md")


def test_a_broken_command_fails_the_check_naming_page_and_line(tmp_path):
    """A page whose second block names a file the first did not write: the check stops there,
    naming the page, the line and the command's output; later blocks do not run."""
    work = tmp_path / "work"
    (work / "docs").mkdir(parents=True)
    (work / ".docs-check-bin").mkdir()
    (work / "docs" / "p.md").write_text(
        "```bash\nflexlink modal --rho 0.5 --length 1 --EI 1 --modes 2 > modes.json\n```\n\n"
        "```bash\nflexlink design missing.yaml\n```\n\n```bash\ntouch never\n```\n"
    )
    rep = docs_check.check(["docs/p.md"], work, budget=5)
    assert [c for _, _, c, _ in rep.ran] == [
        "flexlink modal --rho 0.5 --length 1 --EI 1 --modes 2 > modes.json",
        "flexlink design missing.yaml",
    ]
    (f,) = rep.failures
    assert (f.page, f.line, f.why) == ("docs/p.md", 6, "exit 2")
    assert "missing.yaml" in f.log and not (work / "never").exists()


def test_a_line_that_does_not_end_fails_the_check_within_its_bound(tmp_path):
    """A foreground line of a block marked ``within N s`` that is still running after N s is
    stopped and fails the check, naming the bound (a node that should end by itself and hangs
    held a page's run for 32 minutes)."""
    work = tmp_path / "work"
    (work / "docs").mkdir(parents=True)
    (work / ".docs-check-bin").mkdir()
    (work / "docs" / "p.md").write_text(
        "<!-- docs-check: within 1 s -->\n```bash\nsleep 30\n```\n\n```bash\ntouch never\n```\n"
    )
    b = docs_check.blocks(work / "docs" / "p.md", "docs/p.md")
    assert b[0].within == 1.0 and b[1].within is None
    rep = docs_check.check(["docs/p.md"], work, budget=5, timeout=600)
    (f,) = rep.failures
    assert (f.line, f.why) == (3, "did not end within 1 s")
    assert rep.ran[0][3] < 15 and not (work / "never").exists()


#: what a real-time node says when this machine does not hold its loop (the nodes' refusal)
NOT_HELD = "the loop is not held"


@pytest.mark.ros
@pytest.mark.slow  # every page: the demo, the whole path of docs/your-arm.md with a tune, ...
def test_every_page_runs_as_written(tmp_path):
    """README.md and docs/*.md in order, each command as written (flexlink tune with its
    defaults: this is also the end-to-end check of identify -> tune -> design -> robustness ->
    run on the practice arm). Then what the path must have produced: the identified arm's sensor
    noise in its design file, a design whose command noise is at most 0.06 N m per mrad of sensor
    noise (issue 27; the noise-blind default gave 2.91 on an unseen arm) that settles offline on
    the practice arm's truth within 2 T_rigid + 2 T_1, and a report of the run that lists the
    parameters that ran.

    The page records its arm in real time (plant_sim and the excite node at 1 kHz): on a
    machine that cannot hold 1 kHz now the recording loses samples and the identification
    fails as it would for a user there, so the check is skipped, naming the lateness: before the
    run when a sleeper wakes late, or after it when a node refused because its loop was not held
    (the message round trip, which the sleeper does not measure)."""
    realtime_capable()
    work = tmp_path / "work"
    env = ros_env(new_domain_id())
    r = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "docs_check.py"), "--work", str(work)]
        + ["--tune-budget", "60"],  # the tuned design settled as with 170 s (1.571 s both)
        capture_output=True,
        text=True,
        env=env,
        timeout=1500,
    )
    out = r.stdout + r.stderr
    if r.returncode != 0 and NOT_HELD in out:
        # the sleeper above woke in time, but a node's loop was not held during the run (the
        # machine's message round trip beyond a period): a node refused as it does for a user
        # there; the check is skipped, naming the page's line and the refusal
        failed = next((ln for ln in out.splitlines() if ln.strip().startswith("FAILED")), "")
        refusal = next(ln for ln in out.splitlines() if NOT_HELD in ln)
        pytest.skip(f"{failed.strip()}: {refusal.strip()[:300]}")
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    assert "0 failed" in r.stdout
    from flexlink_control.core.params import load_params_file
    from flexlink_control.sim.loader import Setup, plant_params
    from flexlink_control.sim.simulate import metrics

    arm = work / "my_arm"
    p = load_params_file(arm / "fo_smc.yaml", "fo_smc")
    assert p["verify.sensor_noise"] == pytest.approx([1e-5, 1e-5], rel=0.15)
    d = subprocess.run(
        [sys.executable, "-m", "flexlink_control.cli", "design", str(arm / "fo_smc.yaml")]
        + ["--json"],
        capture_output=True,
        text=True,
    )
    noise = json.loads(d.stdout)["noise_to_torque_h2"]["torque_std_at_1mrad"]
    assert noise <= 0.06, noise
    plant = ROOT / "config" / "practice_arm" / "plant_sim.yaml"
    s = Setup.from_files(
        arm / "fo_smc.yaml",
        plant,
        scenario="regulation",
        plant_overrides={"initial_state": [math.pi / 8], "noise_std": [0.0, 0.0]},
    )
    m = metrics(s.run(6.0))
    md = s.plant.modal
    bound = 2 * 2 * math.sqrt(math.pi / 8 * md.J / 0.5) + 2 * 2 * math.pi / md.omega[0]
    assert m["settling_time_1mrad"] <= bound, (m["settling_time_1mrad"], bound)
    rep = json.loads((arm / "report" / "metrics.json").read_text())
    assert rep["parameters"]["controller"].startswith("recorded from /fo_smc")
    html = (arm / "report" / "report.html").read_text()
    assert "recorded from /fo_smc" in html and "0.9" in html  # the practice arm's length
    assert plant_params(plant)["model.length"] == 0.9

"""The loop's timing offline: the command channel, timing faults, the no-burst rule."""

from __future__ import annotations

import numpy as np
import pytest

from flexlink_control.core.errors import ConfigError
from flexlink_control.core.parameters.config import TimingFaults
from flexlink_control.sim.loader import Setup
from flexlink_control.sim.plant import CommandChannel
from flexlink_control.sim.simulate import metrics, run_closed_loop, run_closed_loop_timed

NONE = TimingFaults()


def _setup(mode="regulation", **plant):
    return Setup.from_files(scenario=mode, plant_overrides=plant)


def test_channel_on_time_acts_after_the_delay_and_holds():
    ch = CommandChannel(1, NONE)
    acting = []
    for k, u in enumerate([0.1, 0.2, 0.3]):
        ch.send(k, u)
        acting.append(ch.at_tick(k))
    assert acting == [0.0, 0.1, 0.2]
    assert ch.at_tick(3) == 0.3 and ch.at_tick(4) == 0.3  # nothing new: held


def test_channel_late_commands_queue_in_order_and_the_newest_wins():
    ch = CommandChannel(1, TimingFaults(late_probability=1.0, late_periods=1))
    for k in range(4):
        ch.send(k, float(k + 1))  # each arrives at k + 2
    assert [ch.at_tick(j) for j in range(6)] == [0.0, 0.0, 1.0, 2.0, 3.0, 4.0]
    assert ch.late == 4
    ch = CommandChannel(0, NONE)
    ch.send(0, 1.0)
    ch.send(0, 2.0)  # two arrived by the tick: the newest acts
    assert ch.at_tick(0) == 2.0


def test_channel_lost_commands_never_act():
    ch = CommandChannel(1, TimingFaults(lost_probability=1.0))
    for k in range(5):
        ch.send(k, 1.0)
    assert ch.at_tick(10) == 0.0 and ch.lost == 5


def test_channel_rates_match_the_probabilities():
    f = TimingFaults(late_probability=0.1, lost_probability=0.05, seed=4)
    ch = CommandChannel(1, f)
    for k in range(20000):
        ch.send(k, 0.0)
    assert abs(ch.late / 20000 - 0.1) < 0.01 and abs(ch.lost / 20000 - 0.05) < 0.007


def test_channel_refuses_a_fractional_delay():
    with pytest.raises(ConfigError, match="whole periods"):
        CommandChannel(0.5, NONE)


@pytest.mark.parametrize("delay", [0, 1, 2])
def test_timed_loop_without_faults_is_the_plants_delayed_loop(delay):
    """No faults and the observer fed its own command: the loop of a plant with ``delay``
    whole periods (Plant.step's queue), to rounding."""
    a = _setup(delay=float(delay))
    ref = run_closed_loop(a.controller, a.plant, a.reference, 2.0)
    b = _setup()
    tr = run_closed_loop_timed(
        b.controller, b.plant, b.reference, 2.0, NONE, delay=delay, effort_feedback=False
    )
    np.testing.assert_allclose(tr.tip_true, ref.tip_true, rtol=0, atol=1e-12)
    np.testing.assert_allclose(tr.sigma, ref.sigma, rtol=0, atol=1e-10)
    assert tr.timing == {
        "late_commands": 0,
        "lost_commands": 0,
        "stalls": 0,
        "withheld_commands": 0,
    }


def test_effort_feedback_without_delay_changes_nothing():
    a, b = _setup("tracking"), _setup("tracking")
    t1 = run_closed_loop_timed(a.controller, a.plant, a.reference, 2.0, NONE, delay=0)
    t2 = run_closed_loop(b.controller, b.plant, b.reference, 2.0)
    np.testing.assert_allclose(t1.tip_true, t2.tip_true, rtol=0, atol=1e-12)


def test_lost_commands_are_held_and_the_observer_follows_the_effort():
    """Half the commands lost: the driver holds the previous one; the observer, fed the
    reported effort, stays on the plant and the move still settles."""
    s = _setup(delay=1.0, **{"faults.lost_probability": 0.5, "faults.seed": 1})
    tr = s.run(4.0)  # faults: the node's loop (effort feedback, delay_periods auto -> 1)
    m = metrics(tr)
    assert tr.timing["lost_commands"] > 1500
    assert m["settling_time_1mrad"] < 1.3 and abs(m["final_tip_error_rad"]) < 1e-4
    # the torque that acted is always one of the commands sent (held), never anything else
    assert np.all(np.abs(tr.u) <= 0.5 + 1e-12)


def test_on_time_commands_make_no_effort_correction():
    """Every command on time under a one-period contract: the reported efforts are what the
    contract says, the observer is never corrected, and the loop is the plant-delay loop that
    verify.require_delay_stable checks (the observer fed its own commands), to rounding. The
    same efforts under delay_periods 0 (what a lockstep plant would mean) do correct it."""
    a, b, c = _setup("tracking", delay=1.0), _setup("tracking"), _setup("tracking")
    ref = run_closed_loop(a.controller, a.plant, a.reference, 3.0)
    b.controller.set_delay_periods(1)
    tr = run_closed_loop_timed(b.controller, b.plant, b.reference, 3.0, NONE, delay=1)
    np.testing.assert_allclose(tr.tip_true, ref.tip_true, rtol=0, atol=1e-12)
    c.controller.set_delay_periods(0)
    other = run_closed_loop_timed(c.controller, c.plant, c.reference, 3.0, NONE, delay=1)
    assert np.max(np.abs(other.tip_true - ref.tip_true)) > 1e-6


def test_node_loop_resolves_the_auto_contract_to_the_plants_delay():
    s = _setup("tracking", delay=1.0)
    assert s.config.control.delay_periods == -1 and s.controller.delay_periods == 0
    tr = s.run(3.0, node_loop=True)
    assert s.controller.delay_periods == 1
    a = _setup("tracking", delay=1.0)
    ref = run_closed_loop(a.controller, a.plant, a.reference, 3.0)
    np.testing.assert_allclose(tr.tip_true, ref.tip_true, rtol=0, atol=1e-12)


def test_a_stall_withholds_the_backlog_and_answers_the_newest():
    s = _setup(delay=1.0, **{"faults.stall_period": 1.0, "faults.stall_duration": 0.03})
    tr = s.run(4.0)
    # stalls at 1, 2, 3 and 4 s, each 30 periods; the last one is at the run's end (t = 4 s)
    assert tr.timing["stalls"] == 4 and tr.timing["withheld_commands"] == 3 * 30
    # during a stall the driver holds the last command: the acted torque is constant there
    k = int(round(1.0 / s.plant.dt))
    assert np.ptp(tr.u[k + 1 : k + 30]) == 0.0
    assert metrics(tr)["settling_time_1mrad"] < 1.2


def test_retract_is_the_step_with_the_torque_that_acted():
    """FOSMC.retract(a) after a step: the observer's update as if it had been fed a, and the
    rate limiter remembers a."""
    c = _setup().controller
    c.reset((0.39, 0.39))
    r = c.step(0.39, 0.391, 0.785)
    eta = c.eta.copy()
    c.retract(0.123)
    np.testing.assert_allclose(c.eta, eta + c._H * (0.123 - r.u_applied), rtol=0, atol=1e-15)
    assert c._fed == 0.123 and c._u_prev == 0.123 and r.u_applied != 0.123


def test_faults_need_a_whole_period_delay():
    s = _setup(delay=0.5, **{"faults.lost_probability": 0.1})
    with pytest.raises(ConfigError, match="whole periods"):
        s.run(0.1)


def test_robustness_runs_the_node_loop_when_the_plant_has_faults():
    """With faults.* in the plant file every sample runs fo_smc's loop through the channel with
    the file's whole-period delay and its own draws: sample i is Setup.run of its plant."""
    from flexlink_control.core.resources import config_path
    from flexlink_control.sim.loader import controller_params, plant_params
    from flexlink_control.sim.montecarlo import PassRule, run_robustness
    from flexlink_control.sim.simulate import settling_time

    c = controller_params(config_path("fo_smc.yaml"))
    p = plant_params(config_path("plant_sim.yaml"))
    p.update({"delay": 1.0, "faults.late_probability": 0.3, "faults.lost_probability": 0.1})
    r = run_robustness(c, p, 3, seed=2, workers=1, rule=PassRule())
    plants = [s["plant"] for s in r["results"]]
    assert all(q["delay"] == 1.0 for q in plants)  # the channel's, not drawn
    assert len({q["faults.seed"] for q in plants}) == 3  # each sample its own draws
    for res in r["results"]:
        s = Setup.from_params(c, dict(p, **res["plant"]), scenario="regulation")
        tr = s.run(PassRule().duration)
        assert tr.timing["late_commands"] > 500
        assert settling_time(tr.t, tr.tip_true - tr.theta_d, 1e-3) == res["settling_time"]
    p["delay"] = 0.5
    with pytest.raises(ConfigError, match="whole periods"):
        run_robustness(c, p, 1, workers=1)

"""Studies on a Dask cluster (--cluster): the same results as the local pool, lost workers re-run,
bad addresses refused in one line."""

from __future__ import annotations

import json
import os
import signal

import pytest

from flexlink_control.cli import main
from flexlink_control.core.errors import ConfigError
from flexlink_control.core.parameters.schema import PLANT_PARAMS
from flexlink_control.core.params import merge_defaults
from flexlink_control.sim.loader import controller_params, plant_params
from flexlink_control.sim.montecarlo import PassRule, _init, _run_one, draw_plants, run_robustness
from flexlink_control.sim.parallel import WorkPool, parse_cluster
from flexlink_control.tools.compare import compare

VOLATILE = ("wall_time_s", "workers", "ran_on")


def _params():
    c = controller_params()
    p = merge_defaults(PLANT_PARAMS, plant_params())
    return c, p


def _same(a: dict) -> str:
    return json.dumps({k: v for k, v in a.items() if k not in VOLATILE}, sort_keys=True)


def test_parse_cluster():
    assert parse_cluster(None) == ("pool", None)
    assert parse_cluster("local:3") == ("local", 3)
    assert parse_cluster("tcp://10.0.0.2:8786") == ("address", "tcp://10.0.0.2:8786")
    for bad in ("local:0", "local:x", "10.0.0.2:8786", "dask"):
        with pytest.raises(ConfigError):
            parse_cluster(bad)


def test_bad_cluster_is_one_line_exit_2(tmp_path, capsys):
    assert main(["robustness", "--samples", "2", "--cluster", "dask", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "--cluster must be local:N" in err
    assert (
        main(
            [
                "robustness",
                "--samples",
                "2",
                "--cluster",
                "tcp://127.0.0.1:1",
                "--out",
                str(tmp_path),
                "--quiet",
            ]
        )
        == 2
    )
    assert "cannot reach the Dask scheduler at tcp://127.0.0.1:1" in capsys.readouterr().err


def test_local_cluster_gives_the_pool_s_results_to_the_last_digit():
    c, p = _params()
    rule = PassRule.for_params(c, p)
    pool = run_robustness(c, p, 10, seed=7, rule=rule, workers=2)
    dask = run_robustness(c, p, 10, seed=7, rule=rule, cluster="local:2")
    assert dask["ran_on"] == "Dask LocalCluster of 2 workers"
    assert _same(dask) == _same(pool)


def test_compare_on_a_local_cluster_is_the_pool_s(tmp_path):
    """The plan of the planned laws travels with the jobs (a worker cannot read the study's
    temporary file on another machine)."""
    c, p = _params()
    laws, scen = ("fo_smc", "fo_smc_planned"), ("regulation", "delay_1")
    a, _ = compare(c, p, laws, scen, workers=2)
    b, _ = compare(c, p, laws, scen, cluster="local:2")
    assert json.dumps(a["controllers"], sort_keys=True) == json.dumps(
        b["controllers"], sort_keys=True
    )
    assert b["controllers"]["fo_smc_planned"]["regulation"]["settling_time_1mrad"] <= 0.85


def test_a_lost_worker_has_its_samples_re_run():
    """A worker killed mid-study (SIGKILL): Dask re-runs its chunks and the study ends with every
    sample, the same as the local pool's."""
    c, p = _params()
    rule = PassRule.for_params(c, p)
    jobs = [(i, o, rule) for i, o in enumerate(draw_plants(p, 24, 11))]
    with WorkPool(workers=2, initializer=_init, initargs=(c, p)) as pool:
        expected = pool.map(_run_one, jobs)
    killed = []
    with WorkPool("local:2", initializer=_init, initargs=(c, p)) as pool:
        pids = list(pool._client.run(os.getpid).values())

        def progress(done, total):
            if not killed and done >= 2:  # the study is under way: one worker dies
                os.kill(pids[0], signal.SIGKILL)
                killed.append(pids[0])

        got = pool.map(_run_one, jobs, chunksize=2, progress=progress)
    assert killed
    assert json.dumps(got, sort_keys=True) == json.dumps(expected, sort_keys=True)


def test_ctrl_c_cancels_and_leaves_no_worker(tmp_path):
    """Ctrl-C in the middle of a study on a LocalCluster: exit 130, its processes gone."""
    import subprocess
    import sys
    import time

    import psutil

    p = subprocess.Popen(
        [sys.executable, "-m", "flexlink_control.cli", "robustness", "--samples", "400"]
        + ["--cluster", "local:2", "--out", str(tmp_path)],
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        t_end = time.monotonic() + 120
        line = ""
        while "samples" not in line and time.monotonic() < t_end:  # the study is under way
            line = p.stderr.readline()
        assert "/ 400 samples" in line, line
        kids = psutil.Process(p.pid).children(recursive=True)
        assert len(kids) >= 2  # the workers (and their nannies' processes)
        p.send_signal(signal.SIGINT)
        assert p.wait(60) == 130
        gone, alive = psutil.wait_procs(kids, timeout=20)
        assert not alive, alive
        assert not (tmp_path / "robustness.json").exists()  # nothing half written
    finally:
        if p.poll() is None:
            p.kill()


from flexlink_control.tools.tuning import SearchOptions  # noqa: E402


def _tune_problem():
    """The shipped arm's tuning problem (the CLI's: design model, functional, truth modes)."""
    from flexlink_control.core.assembly import design_problem
    from flexlink_control.core.design import disturbance_functional
    from flexlink_control.core.parameters.config import ControllerConfig

    cfg = ControllerConfig.coerce(controller_params())
    md, _, _, F = design_problem(cfg)
    nt = cfg.verify.truth_modes
    args = (md, cfg.design_modes, nt, disturbance_functional(F), cfg.dt)
    return args, SearchOptions(maxiter=150)


def test_tuning_restarts_on_a_cluster_are_the_pool_restarts():
    """flexlink tune --cluster: every restart a job seeded from (seed, index); the local pool and
    a LocalCluster of 2 find the same observer to the last digit, and the best of the restarts
    is no worse than restart 0 alone."""
    from dataclasses import replace

    from flexlink_control.tools.tuning import tune_distributed

    args, search = _tune_problem()
    three, one_restart = replace(search, restarts=3, seed=5), replace(search, restarts=1, seed=5)
    out = {}
    for where in (None, "local:2"):
        with WorkPool(where, workers=2) as pool:
            out[where] = tune_distributed(pool, *args, search=three, disturbance=True)
    a, b = out[None], out["local:2"]
    assert a.cost == b.cost
    assert a.observer.N.tobytes() == b.observer.N.tobytes()
    assert a.observer.L.tobytes() == b.observer.L.tobytes()
    with WorkPool(None, workers=1) as pool:
        one = tune_distributed(pool, *args, search=one_restart, disturbance=True)
    assert a.cost <= one.cost
    assert a.evaluations > one.evaluations


def test_tune_cli_on_a_local_cluster(tmp_path, capsys):
    out = tmp_path / "fo_smc.yaml"
    args = ["tune", "--cluster", "local:2", "--restarts", "2", "--time-budget", "20"]
    assert main(args + ["--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert "2 restarts on Dask LocalCluster of 2 workers" in err
    assert "restarts finished: 2/2" in err
    from flexlink_control.core.assembly import build_design

    build_design(controller_params(out))  # what it wrote designs
    assert main(["tune", "--cluster", "local:0", "--out", str(out), "--quiet"]) == 2

#!/usr/bin/env python3
"""docs/performance.md from bench/results/*.json."""

from __future__ import annotations

import json
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
R = HERE / "results"


def load(name):
    p = R / f"{name}.json"
    return json.loads(p.read_text()) if p.exists() else None


def verdict(ok):
    return "met" if ok else "**not met**"


def _section_step(out: list[str]) -> None:
    s = load("step")
    if not s:
        return
    p, b = s["package_step"], s["naive_numpy_step"]
    out += [
        "## 1. Control step (`bench/bench_step.py`)",
        "",
        "| implementation | median | p99 |",
        "|---|---|---|",
        f"| flexlink_control `FOSMC.step` | {p['median_us']:.2f} us | {p['p99_us']:.2f} us |",
        "| straightforward numpy implementation of the same law (baseline) | "
        f"{b['median_us']:.2f} us | {b['p99_us']:.2f} us |",
        "",
        f"{s['speedup_median']:.1f}x faster than the baseline. Target at most 5 us median: "
        f"{verdict(p['median_us'] <= 5.0)}. "
        "How: one 6x6 product [g_hat; N eta + L y] = M [y; eta] into a preallocated buffer, "
        "scalar law in Python floats, no array allocation per sample.",
        "",
    ]


def _section_offline(out: list[str]) -> None:
    o = load("offline")
    if not o:
        return
    out += [
        "## 2. Offline closed loop, 10 s at 1 kHz, 5-mode plant (`bench/bench_offline.py`)",
        "",
        "| implementation | wall time | x real time |",
        "|---|---|---|",
        "| fused loop `run_closed_loop_fast` (plant and observer one product) | "
        f"{o['fast_wall_s']:.3f} s | {o['fast_x_realtime']:.0f}x |",
        "| object loop `run_closed_loop` (what the nodes run; `flexlink simulate`) | "
        f"{o['object_loop_wall_s']:.3f} s | {o['object_loop_x_realtime']:.0f}x |",
        "| baseline: `scipy.integrate.solve_ivp` (RK45, rtol 1e-9) per sample, same "
        f"controller | {o['solve_ivp_wall_s']:.2f} s | {o['solve_ivp_x_realtime']:.1f}x |",
        "",
        f"The fused loop is {o['fast_vs_solve_ivp']:.0f}x faster than the baseline; the tips "
        f"agree to {o['max_tip_diff_fast_vs_solve_ivp']:.1e} rad "
        f"(fused vs object loop: {o['max_tip_diff_fast_vs_object']:.1e} rad). Target at least "
        f"200x real time: {verdict(o['fast_x_realtime'] >= 200)} (fused loop, best of 5).",
        "",
    ]


def _section_loop_cpu(out: list[str]) -> None:
    d = load("loop_cpu")
    if not d:
        return
    m, sm = d["machine"], d["summary"]
    c = sm["cpu"]
    names = []
    for r in d["runs"]:
        if r["name"] not in names:
            names.append(r["name"])

    def cell(name, key):
        v = [100 * r[key] for r in d["runs"] if r["name"] == name and r.get("ok") and key in r]
        return " / ".join(f"{x:.1f} %" for x in v) if v else "-"

    def late(name):
        v = [
            100 * r["plant_stats"]["late_fraction"]
            for r in d["runs"]
            if r["name"] == name and r.get("plant_stats")
        ]
        return " / ".join(f"{x:.2f} %" for x in v) if v else "-"

    prefix = f", every process under `{d['prefix']}`" if d.get("prefix") else ""
    out += [
        "## The loop's cost per sample at 1 kHz (`bench/bench_loop_cpu.py`)",
        "",
        f"Machine: {m['cpu']}, {m['cores']} cores; Python {m['python']}; commit {m['git']}; "
        f"{m['date']}{prefix}. CPU: utime + stime of each process (all its threads) over "
        f"{d['window_s']:g} s of the run, one column per repeat, all in one run.",
        "",
        "| answering node vs plant | answering node's CPU | plant's CPU | late commands |",
        "|---|---|---|---|",
    ]
    for n in names:
        out.append(f"| {n} | {cell(n, 'answer_cpu')} | {cell(n, 'plant_cpu')} | {late(n)} |")
    t = d["targets"]
    out += [
        "",
        f"fo_smc: {100 * c['fo_smc']:.1f} % of a core, **{sm['fo_smc_vs_echo_events']:.2f}x** "
        f"the bare EventsExecutor echo ({100 * c['echo_events']:.1f} %) and "
        f"{sm['fo_smc_vs_echo_waitset']:.2f}x the bare wait-set echo "
        f"({100 * c['echo_waitset']:.1f} %); target at most {t['fo_smc_vs_echo']:g}x: "
        f"{verdict(sm['fo_smc_vs_echo_events'] <= t['fo_smc_vs_echo'])}. plant_sim: "
        f"{100 * c['plant_sim']:.1f} %, **{sm['plant_sim_vs_bare_plant']:.2f}x** the bare 1 kHz "
        f"publisher ({100 * c['bare_plant']:.1f} %); target at most "
        f"{t['plant_sim_vs_bare_plant']:g}x: "
        f"{verdict(sm['plant_sim_vs_bare_plant'] <= t['plant_sim_vs_bare_plant'])}.",
        "",
    ]


def _section_loop_floor(out: list[str]) -> None:
    for name, where in (("loop_floor", "2 cores"), ("loop_floor_onecore", "one core")):
        d = load(name)
        if not d:
            continue
        m, t, ra = d["machine"], d["targets"], d["ratios"]
        pr = d.get("ratios_per_repeat", {})
        prefix = f", every process under `{d['prefix']}`" if d.get("prefix") else ""
        out += [
            f"## fo_smc above the floor, {where} (`bench/bench_loop_floor.py`)",
            "",
            f"Machine: {m['cpu']}, {m['cores']} cores; commit {m['git']}; {m['date']}{prefix}. "
            "Each row one run against plant_sim (realtime, 1 kHz, shipped files), the "
            "answering nodes in turn, repeated; CPU is utime + stime over "
            f"{d['window_s']:g} s, by thread (the middleware's threads as dds); latency "
            "measured by plant_sim from a measurement's publish to its command's arrival.",
            "",
            "| node | repeat | CPU | by thread | latency p50 | p99 | late commands |",
            "|---|---|---|---|---|---|---|",
        ]
        for r in d["runs"]:
            if not r.get("ok") or not r.get("plant_stats"):
                continue
            ps = r["plant_stats"]
            th = r.get("threads", {}).get("answer", {})
            ths = ", ".join(
                f"{k} {100 * v:.1f} %" for k, v in sorted(th.items(), key=lambda x: -x[1]) if v
            )
            out.append(
                f"| {r['name']} | {r['repeat'] + 1} | {100 * r['answer_cpu']:.1f} % | {ths} | "
                f"{ps['latency_p50_us']:.0f} us | {ps['latency_p99_us']:.0f} us | "
                f"{100 * ps['late_fraction']:.2f} % |"
            )

        def rng(k, pr=pr):
            v = pr.get(k, [])
            return f" (repeats {min(v):.2f}-{max(v):.2f}x)" if v else ""

        out += [
            "",
            "fo_smc against the wait-set echo, the median of the repeats' ratios: CPU "
            f"**{ra['cpu']:.2f}x**{rng('cpu')}, target at most {t['cpu']:g}x: "
            f"{verdict(ra['cpu'] <= t['cpu'])}; latency p50 **{ra['p50_us']:.2f}x**"
            f"{rng('p50_us')}, target {t['p50_us']:g}x: {verdict(ra['p50_us'] <= t['p50_us'])}; "
            f"p99 **{ra['p99_us']:.2f}x**{rng('p99_us')}, target {t['p99_us']:g}x: "
            f"{verdict(ra['p99_us'] <= t['p99_us'])}.",
            "",
        ]
        st = d.get("stubbed_law")
        if st:
            out += [
                "fo_smc, law stubbed (`bench/fo_smc_stub_law.py`: the node as shipped, its "
                "guarded law replaced by a Python float expression) against the same echo: CPU "
                f"**{st['cpu']:.2f}x**, latency p50 {st['p50_us']:.2f}x, p99 "
                f"{st['p99_us']:.2f}x: the most a compiled law and guards could take off.",
                "",
            ]


def _section_demo_runs(out: list[str]) -> None:
    rows = [(n, load(n)) for n in ("demo_runs", "demo_runs_busy", "demo_runs_onecore")]
    rows = [(n, d) for n, d in rows if d]
    if not rows:
        return
    m = rows[0][1]["machine"]
    out += [
        "## The README's demo, run after run (`bench/demo_runs.py`)",
        "",
        f"Machine: {m['cpu']}, {m['cores']} cores; commit {m['git']}; {m['date']}. Each run is "
        "`scripts/demo.py` as `make demo` starts it (plant_sim realtime at 1 kHz, fo_smc and "
        "the recorder, separate processes, as root: SCHED_FIFO for the loop threads). Target: "
        "every run settles within the offline loop's time + 0.05 s, no traceback, the bag "
        "complete.",
        "",
        "| setup | runs | settled within target | settling min / median / max | late commands "
        "median / max | withheld answers max | runs with recorder losses | tracebacks |",
        "|---|---|---|---|---|---|---|---|",
    ]
    import statistics

    for _, d in rows:
        rs = d["runs"]
        st = [r["settling_s"] for r in rs if r.get("settling_s") is not None]
        lf = [100 * r["late_fraction"] for r in rs if r.get("late_fraction") is not None]
        wh = [r["withheld"] for r in rs if r.get("withheld") is not None]
        setup = "one busy program beside it" if d.get("busy") else "quiet"
        if d.get("prefix"):
            setup += f", `{d['prefix']}`"
        sts = f"{min(st):.3f} / {statistics.median(st):.3f} / {max(st):.3f} s" if st else "-"
        lfs = f"{statistics.median(lf):.2f} / {max(lf):.2f} %" if lf else "-"
        out.append(
            f"| {setup} | {len(rs)} | {d['within_target']} (offline "
            f"{d['offline_settling_s']:.3f} s) | {sts} | {lfs} | {max(wh) if wh else '-'} | "
            f"{d['runs_with_losses']} | {d['tracebacks']} |"
        )
    out.append("")


#: The friction runs' settings: (results file, options, what they add).
FRICTION_SETTINGS = (
    ("demo_runs_friction", "--friction", ""),
    ("demo_runs_friction_busy", "--friction --busy", ", a CPU-bound program beside every run"),
    (
        "demo_runs_friction_onecore",
        '--friction --prefix "taskset -c 0"',
        ", with every process on one core",
    ),
)


def _section_demo_friction(out: list[str]) -> None:
    for name, options, setting in FRICTION_SETTINGS:
        d = load(name)
        if d:
            _friction_table(out, d, options, setting)


def _friction_table(out: list[str], d: dict, options: str, setting: str) -> None:
    m = d["machine"]
    rs = d["runs"]
    out += [
        f"## Hub friction in real time (`bench/demo_runs.py {options}`, issue 35)",
        "",
        f"Machine: {m['cpu']}, {m['cores']} cores; commit {m['git']}; {m['date']}. The demo's "
        "setup (plant_sim realtime at 1 kHz, fo_smc, the recorder) on the physical link "
        "(config/physical) with "
        + ", ".join(f"`{k}: {v:g}`" for k, v in d["plant"].items())
        + " on the hub, fo_smc with "
        + ", ".join(f"`{k}: {v:g}`" for k, v in d["controller"].items())
        + f", from rest below the target pi/4, the starts in turn{setting}. Target (issue 35): "
        "every run "
        "within 1 mrad by 1.5x the same start's frictionless offline time.",
        "",
        "| run | start below [rad] | settled [s] | offline, with friction [s] | frictionless "
        "offline [s] | within target | late commands | withheld answers |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for i, r in enumerate(rs, 1):
        st = r.get("settling_s")
        lf = r.get("late_fraction")
        out.append(
            f"| {i} | {r['start_below_rad']:g} | {st:.3f} |"
            if st is not None
            else f"| {i} | {r['start_below_rad']:g} | never |"
        )
        out[-1] += (
            f" {r['offline_s']:.3f} | {r['frictionless_offline_s']:.3f} | "
            f"{'yes' if r['within_target'] else '**no**'} | "
            f"{100 * lf:.2f} % | {r.get('withheld')} |"
            if lf is not None
            else f" {r['offline_s']:.3f} | {r['frictionless_offline_s']:.3f} | **no** | - | - |"
        )
    out += ["", f"**{d['within_target']} of {len(rs)}** within the target."]
    held = [i for i, r in enumerate(rs, 1) if r.get("hold_stop")]
    if held:
        failed = [i for i in held if rs[i - 1]["rc"] != 0]
        out.append(
            'fo_smc said "the loop is not held" (more than half of its last 250 answers late or '
            f"withheld) and made its controlled stop in runs {', '.join(map(str, held))}"
            + (
                f"; runs {', '.join(map(str, failed))} had not settled by then (exit status 1), "
                "the others had."
                if failed
                else ", each after it had settled."
            )
        )
    out.append("")


def _section_ros_loop(out: list[str]) -> None:
    rl = load("ros_loop")
    if not rl:
        return
    out += [
        f"## 3. The ROS loop at 1 kHz, {rl['duration_s']:.0f} s per configuration, realtime, "
        "separate processes (`bench/bench_ros_loop.py`)",
        "",
        "Latency: from the plant's measurement publish to its receipt of the answering "
        "command (one clock, in plant_sim). "
        "Late: the answer had not arrived when the next 1 ms tick came.",
        "",
        "| configuration | rate | late commands | latency p50 | p99 | max | p99 / floor | "
        "period jitter (std) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rl["runs"]:
        out.append(
            f"| {r['name']} | {r['measurement_rate_hz']:.1f} Hz | {r['late_commands']} "
            f"({100 * r['late_fraction']:.2f} %) | {r['latency_p50_us']:.0f} us | "
            f"{r['latency_p99_us']:.0f} us | {r['latency_max_us']:.0f} us | "
            f"{r['p99_vs_floor']:.2f} | {r['period_jitter_std_us']:.0f} us |"
        )
    d = next(r for r in rl["runs"] if "default" in r["name"])
    out += [
        "",
        f"Targets: fewer than 0.1 % late commands: {verdict(d['late_fraction'] < 0.001)} "
        f"({100 * d['late_fraction']:.2f} %); "
        f"p99 latency at most 1.1x the echo floor: {verdict(d['p99_vs_floor'] <= 1.1)} "
        f"({d['p99_vs_floor']:.2f}x).",
        "",
        "Why the late-command target is missed: the floor itself (a bare rclpy echo node) "
        "misses it. An rclpy round trip through Fast DDS "
        "on this machine has a median of about 0.5 ms and a tail beyond 1 ms in about 1 % of "
        "the samples, whatever the controller does; "
        "fo_smc adds its step (about 3 us) and its message handling on top. Tried and "
        "measured (10 s runs while developing): "
        "the EventsExecutor (faster, the default until the source lock needed the publisher "
        "GID, which rclpy 9.1.2's EventsExecutor cannot deliver), SCHED_FIFO 50 with one CPU "
        "per process "
        "(p50 down to about 0.3 ms, late fraction unchanged at 0.5-0.9 %), "
        "`RMW_FASTRTPS_PUBLICATION_MODE=SYNCHRONOUS` and "
        "`FASTDDS_BUILTIN_TRANSPORTS=SHM` (no clear change), freezing the garbage collector "
        "(kept: no cost), not publishing ~/signals "
        "(small gain, not worth losing the telemetry), and a hand-written wait-set loop in "
        "place of the executor (bench/echo_waitset.py, "
        "floor only, 10 s against the EventsExecutor floor in the same run: p50 404 vs 424 "
        "us, p99 813 vs 818 us, late 0.74 vs 0.79 %: "
        "no gain worth leaving the supported executor API). Default: SingleThreadedExecutor "
        "(for the source lock; docs/safety.md), reliable keep-last QoS, preallocated "
        "messages, "
        "command published before telemetry. On a PREEMPT_RT kernel with `rt.priority` set, "
        "or with a C++ hardware interface, the tail is "
        "expected to shrink; not measured here.",
        "",
    ]


def _section_lockstep(out: list[str]) -> None:
    ls = load("lockstep")
    if not ls:
        return
    out += [
        "## 4. Lockstep throughput (`bench/bench_lockstep.py`)",
        "",
        "| executor (both nodes) | simulated / wall | round trip p50 |",
        "|---|---|---|",
    ]
    for r in ls["runs"]:
        out.append(f"| {r['executor']} | {r['x_realtime']:.2f}x | {r['latency_p50_us']:.0f} us |")
    ev = next(r for r in ls["runs"] if r["executor"] == "events")
    sg = next(r for r in ls["runs"] if r["executor"] == "single")
    out += [
        "",
        f"Target at least 2x: {verdict(ev['x_realtime'] >= 2.0)} with the EventsExecutor "
        f"({ev['x_realtime']:.2f}x); with fo_smc's default SingleThreadedExecutor (the one "
        "that delivers the publisher GID for the source lock, docs/safety.md) "
        f"{verdict(sg['x_realtime'] >= 2.0)} ({sg['x_realtime']:.2f}x). "
        "Each simulated millisecond is one full round trip through the middleware, so the "
        "ceiling is 1 / (round trip).",
        "",
    ]


def _section_scaling(out: list[str]) -> None:
    sc = load("scaling")
    if not sc:
        return
    out += [
        "## 5. Scaling (`bench/bench_scaling.py`)",
        "",
        "![](figures/scaling.png)",
        "",
        "| simulated modes | states | plant step median | p99 |",
        "|---|---|---|---|",
    ]
    for r in sc["plant_step"]:
        out.append(
            f"| {r['modes']} | {r['states']} | {r['median_us']:.2f} us | {r['p99_us']:.2f} us |"
        )
    out += [
        "",
        "| design modes | observer order | FO-SMC step median | p99 |",
        "|---|---|---|---|",
    ]
    for r in sc["controller_step"]:
        out.append(
            f"| {r['design_modes']} | {r['observer_order']} | {r['median_us']:.2f} us | "
            f"{r['p99_us']:.2f} us |"
        )
    out += [
        "",
        "Both are dominated by the fixed cost of a numpy call, not by the matrix size, up to "
        "20 modes and order 10.",
        "",
    ]


def _section_record(out: list[str]) -> None:
    rc = load("record")
    if not rc:
        return
    out += [
        f"## Recording (`bench/bench_record.py`, {rc['duration_s']:.0f} s realtime at 1 kHz, "
        "`flexlink record`, MCAP)",
        "",
        "| topic | published | in the bag | lost |",
        "|---|---|---|---|",
    ]
    for t, n in rc["published"].items():
        out.append(f"| {t} | {n} | {rc['recorded'].get(t, 0)} | {rc['lost'][t]} |")
    out += ["", f"Bag size {rc['bag_bytes'] / 1e6:.1f} MB.", ""]


def _section_beam(out: list[str]) -> None:
    bm = load("beam")
    if not bm:
        return
    off, on = bm["late_fraction_off"], bm["late_fraction_on"]
    out += [
        f"## Markers on ~/beam (`bench/bench_beam.py`, {bm['duration_s']:.0f} s realtime "
        "runs, plant_sim against fo_smc, markers off and on alternately)",
        "",
        "| ~/beam | late commands per run [%] | mean [%] |",
        "|---|---|---|",
        f"| off | {', '.join(f'{100 * v:.2f}' for v in off)} | {100 * sum(off) / len(off):.2f} |",
        f"| on (30 Hz, reference read from /fo_smc/signals) | "
        f"{', '.join(f'{100 * v:.2f}' for v in on)} | {100 * sum(on) / len(on):.2f} |",
        "",
        "Within the run-to-run spread of the runs without markers: "
        f"{verdict(bm['within_spread_of_off'])}.",
        "",
    ]


def _section_robustness(out: list[str]) -> None:
    for name, title in (
        ("soak", "Soak"),
        ("soak_fault", "Fault: plant_sim killed half-way and restarted"),
    ):
        k = load(name)
        if not k:
            continue
        out += [
            f"## {title} (`bench/soak.py --duration "
            f"{k['duration_s']:.0f}{' --fault' if k['fault'] else ''}`)",
            "",
            f"* measurements {k['measurements']}, control steps {k['controller_steps']}, commands "
            f"received {k['commands']}"
            + (
                f"; measurements not stepped {k['measurements_not_stepped']}, commands lost "
                f"{k['commands_lost']}"
                if not k["fault"]
                else ""
            ),
            f"* late commands {k['late_commands']} ({100 * k['late_fraction']:.2f} %); latency "
            f"p50 {k['latency_p50_us']:.0f} us, p99 {k['latency_p99_us']:.0f} us, max "
            f"{k['latency_max_us']:.0f} us",
            f"* latency p99 by {k['windows'][1]['t_s'] - k['windows'][0]['t_s']:.0f} s window: "
            f"first {k['windows'][0]['p99_us']:.0f} us, last {k['windows'][-1]['p99_us']:.0f} us, "
            ""
            f"largest {max(w['p99_us'] for w in k['windows']):.0f} us"
            if len(k["windows"]) > 1
            else "* (one window)",
            f"* resident memory fo_smc {k['rss_ctrl_first_mib']:.1f} MiB (first quarter) -> "
            f"{k['rss_ctrl_last_mib']:.1f} MiB (last quarter)"
            + (
                f"; plant_sim {k['rss_plant_first_mib']:.1f} -> {k['rss_plant_last_mib']:.1f} MiB"
                if k.get("rss_plant_first_mib")
                else ""
            ),
            f"* watchdog trips {k['watchdog_trips']}, resumed {k['resumed']}; final tip error "
            f"{k['final_tip_error'] * 1e3:.3f} mrad",
            "",
        ]
        if not k["fault"] and k["watchdog_trips"] > 1:
            out += [
                f"Of the {k['watchdog_trips']} watchdog trips, one is the end of the run (the "
                f"plant stops); the other {k['watchdog_trips'] - 1} are "
                "false alarms: gaps of more than 10 ms between measurements (the largest latency "
                "above is "
                f"{k['latency_max_us'] / 1e3:.0f} ms), from either Python process being "
                "descheduled on this shared 2-core machine. Each one "
                "commands the safe torque for a moment; after a gap under `safety.reinit_after` "
                "(0.1 s) the observer continues, after a longer one it "
                "restarts from the rest state; the loop recovered every time and nothing was "
                "lost. "
                "On a machine like this one, raise `safety.watchdog_periods` (20-50); on a "
                "real-time host the default of 10 periods is the "
                "intended setting.",
                "",
            ]


def _section_plan(out: list[str]) -> None:
    pl = load("plan")
    if not pl:
        return
    out += [
        "## Planning (`bench/bench_plan.py`, `flexlink plan`: the paper's move, margin 0.2)",
        "",
        "| arm | model | wall time | LPs | move | x a 1 s offline closed loop (baseline) |",
        "|---|---|---|---|---|---|",
    ]
    ok = True
    for arm, d in pl["arms"].items():
        for name, c in d["cases"].items():
            out.append(
                f"| {arm} | {name} | {c['wall_s']:.2f} s | {c['lp_solves']} | "
                f"{c['horizon_s']:.3f} s | {c['vs_closed_loop_1s']:.0f}x |"
            )
            if not c["robust_scales"]:
                ok &= c["wall_s"] <= (2.0 if c["modes"] == 2 else 10.0)
    out += [
        "",
        f"Targets (issue 23) 2-mode within 2 s, 5-mode within 10 s: {verdict(ok)}.",
        "",
    ]


def _section_cluster(out: list[str]) -> None:
    cl = load("cluster")
    if not cl:
        return
    out += [
        "## A Dask LocalCluster against the local pool (`bench/bench_cluster.py`)",
        "",
        f"`flexlink robustness`'s study, {cl['samples']} samples, {cl['workers']} workers: "
        f"local process pool {cl['pool_s'][0]:.1f} s and {cl['pool_s'][1]:.1f} s (before and "
        f"after), `--cluster local:{cl['workers']}` {cl['cluster_s']:.1f} s (its start-up "
        f"included): {cl['cluster_over_pool']:.3f} x the pool's mean. Target (issue 25) "
        f"at most 1.15 x: {verdict(cl['cluster_over_pool'] <= 1.15)}. Identical results: "
        f"{'yes' if cl['identical_results'] else '**no**'}."
        + (
            " Samples per second by LocalCluster workers: "
            + ", ".join(f"{k}: {v:.1f}" for k, v in cl["samples_per_s"].items())
            + " (this machine has 2 cores: more workers than cores cannot add)."
            if "samples_per_s" in cl
            else ""
        ),
        "",
    ]


def main():
    out = [
        "# Performance",
        "",
        "Measured by `make bench` (`python bench/run_all.py`; add `--soak` for the 10-minute "
        "soak).",
        "Every figure stands next to its baseline from the same run. This is a shared 2-core "
        "machine: absolute",
        "times vary by up to 2x between runs (seen here), ratios much less.",
        "",
    ]
    m = None
    for name in ("step", "offline", "ros_loop", "lockstep", "scaling", "soak", "soak_fault"):
        d = load(name)
        if d and m is None:
            m = d["machine"]
    if m:
        out += [
            f"Machine: {m['cpu']}, {m['cores']} cores; Python {m['python']}, numpy {m['numpy']}, "
            f"scipy {m['scipy']}; commit {m['git']}; {m['date']}.",
            "",
        ]
    for section in (
        _section_step,
        _section_offline,
        _section_loop_cpu,
        _section_loop_floor,
        _section_demo_runs,
        _section_demo_friction,
        _section_ros_loop,
        _section_lockstep,
        _section_scaling,
        _section_record,
        _section_beam,
        _section_robustness,
        _section_plan,
        _section_cluster,
    ):
        section(out)
    path = ROOT / "docs" / "performance.md"
    # sections written by hand (the stress runs' tables and their reading) are kept
    made = {ln for ln in out if ln.startswith("## ")}
    if path.exists():
        kept, keep = [], False
        for ln in path.read_text().splitlines():
            if ln.startswith("## "):
                keep = ln not in made
            if keep:
                kept.append(ln)
        out += kept
    path.write_text("\n".join(out).rstrip("\n") + "\n")
    print("wrote docs/performance.md")


if __name__ == "__main__":
    main()

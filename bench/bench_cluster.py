#!/usr/bin/env python3
"""The robustness study on a Dask LocalCluster against the local process pool, in one run.

    python bench/bench_cluster.py [--samples 1000] [--workers 2]

Runs ``flexlink robustness``'s study (the shipped arm, seed 0) on the local pool of N processes,
then on ``--cluster local:N`` (the cluster's start-up included in its time), once more on the
pool (the pool's time is the mean of the two, to take the machine's drift out), and on
``--cluster local:1`` (samples per second against the number of workers); checks that the
results are identical; writes bench/results/cluster.json. Target (issue 25): the cluster
within 1.15 x the pool's time.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from flexlink_control.core.parameters.schema import PLANT_PARAMS  # noqa: E402
from flexlink_control.core.params import merge_defaults  # noqa: E402
from flexlink_control.sim.loader import controller_params, plant_params  # noqa: E402
from flexlink_control.sim.montecarlo import PassRule, run_robustness  # noqa: E402

from common import save  # noqa: E402

VOLATILE = ("wall_time_s", "workers", "ran_on")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=1000)
    ap.add_argument("--workers", type=int, default=2)
    a = ap.parse_args()
    if a.samples < 1 or a.workers < 1:
        print("bench_cluster: --samples and --workers must be at least 1", file=sys.stderr)
        return 2
    c = controller_params()
    p = merge_defaults(PLANT_PARAMS, plant_params())
    rule = PassRule.for_params(c, p)
    runs = {}
    for name, kw in (
        ("pool_1", {"workers": a.workers}),
        ("cluster", {"cluster": f"local:{a.workers}"}),
        ("pool_2", {"workers": a.workers}),
        ("cluster_1", {"cluster": "local:1"}),  # the scaling: one worker against N
    ):
        t0 = time.perf_counter()
        rep = run_robustness(c, p, a.samples, seed=0, rule=rule, **kw)
        runs[name] = (time.perf_counter() - t0, rep)
        print(f"{name}: {runs[name][0]:.1f} s ({rep['ran_on']})", flush=True)

    def same(r):
        return json.dumps({k: v for k, v in r.items() if k not in VOLATILE}, sort_keys=True)

    identical = same(runs["pool_1"][1]) == same(runs["cluster"][1]) == same(runs["pool_2"][1])
    pool = 0.5 * (runs["pool_1"][0] + runs["pool_2"][0])
    ratio = runs["cluster"][0] / pool
    out = {
        "samples": a.samples,
        "workers": a.workers,
        "pool_s": [runs["pool_1"][0], runs["pool_2"][0]],
        "cluster_s": runs["cluster"][0],
        "cluster_over_pool": ratio,
        "identical_results": identical and same(runs["cluster_1"][1]) == same(runs["cluster"][1]),
        "samples_per_s": {
            "1": a.samples / runs["cluster_1"][0],
            str(a.workers): a.samples / runs["cluster"][0],
        },
        "pass_fraction": runs["cluster"][1]["pass_fraction"],
    }
    save("cluster", out)
    print(
        f"cluster / pool = {ratio:.3f} (target <= 1.15); identical results: {identical}",
        flush=True,
    )
    return 0 if identical else 1


if __name__ == "__main__":
    raise SystemExit(main())

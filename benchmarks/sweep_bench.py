"""Runs per second of the sweep executors: in process, a 2-worker local pool, a 2-worker Dask LocalCluster.

`drake-mm sweep <spec> --bench [--bench-runs N]` (diagrams/sweep_bench.yaml: 16 runs of the
paper example) prints and writes <out>/sweep_bench.json. Each executor gets a fresh table
and the same runs. Two rates are reported: over the whole call (start-up of the pool or
cluster counted) and in the steady state, from the first completed run to the last, so
that start-up and the per-worker imports (done once) do not count against the rate.
"""

import copy
import json
import math
import sys
import time
from pathlib import Path

from drake_mm.io import atomic_io
from drake_mm.sweep.spec import SweepSpec
from drake_mm.sweep.runner import run_sweep

CASES = (("1 worker (in process)", {"workers": 1}), ("2 local workers", {"workers": 2}),
         ("dask LocalCluster, 2 workers", "dask"))


def _timed(spec: SweepSpec, out: Path, how, runs: int | None) -> tuple[int, float, list[float]]:
    """(rows, seconds, completion times) of one executor on a fresh table."""
    atomic_io.remove(out / "results.csv")
    start = time.perf_counter()
    finished = []
    options = dict(plots=False, quiet=True, limit=runs, finish_times=finished)
    if how == "dask":
        from distributed import Client, LocalCluster
        with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                          host="127.0.0.1") as cluster, Client(cluster) as client:
            table = run_sweep(spec, out, client=client, **options)
    else:
        table = run_sweep(spec, out, **options, **how)
    return len(table.get("run_id", [])), time.perf_counter() - start, finished


def bench(spec: SweepSpec, out_root, runs: int | None = None, stream=sys.stderr) -> dict:
    """Runs per second for each of CASES; writes <out_root>/sweep_bench.json and returns it."""
    out_root = Path(out_root)
    spec = copy.deepcopy(spec)
    result = {}
    for k, (name, how) in enumerate(CASES):
        n, elapsed, finished = _timed(spec, out_root / f"bench_{k}", how, runs)
        steady = (len(finished) - 1) / (finished[-1] - finished[0]) if len(finished) > 2 else math.nan
        result[name] = {"runs": n, "seconds": round(elapsed, 2), "runs_per_s": round(n / elapsed, 3),
                        "steady_runs_per_s": round(steady, 3)}
        print(f"bench: {name}: {n} runs in {elapsed:.2f} s = {n / elapsed:.2f} runs/s "
              f"(steady state {steady:.2f} runs/s)", file=stream, flush=True)
    one = result[CASES[0][0]]["steady_runs_per_s"]
    result["scaling_vs_1_worker"] = {name: round(result[name]["steady_runs_per_s"] / one, 3) for name, _ in CASES[1:]}
    print(f"bench: steady-state scaling vs 1 worker: {result['scaling_vs_1_worker']}", file=stream, flush=True)
    out_root.mkdir(parents=True, exist_ok=True)
    atomic_io.write_text(out_root / "sweep_bench.json", json.dumps(result, indent=2))
    return result

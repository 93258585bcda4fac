"""`drake-mm sweep SPEC`: its arguments, and `--bench` (benchmarks/sweep_bench.py, when installed)."""

import json
import sys
from pathlib import Path

import numpy as np

from drake_mm.cli.console import QUIET
from drake_mm.cli.simulate import add_subcommand
from drake_mm.io.resources import diagrams_dir, resolve_bundled_or_path
from drake_mm.sweep.executors import SchedulerLost
from drake_mm.sweep.runner import SweepInterrupted, run_sweep
from drake_mm.sweep.spec import DEFAULT_MAX_RUNS, SweepError, load_sweep

BENCH_MODULE = "drake_mm.benchmarks.sweep_bench"


SUMMARY = "run a grid / Monte Carlo sweep of a scenario (local pool or Dask)"
DESCRIPTION = ("Runs every scenario of a sweep file; results.csv/.npz and plots in --out. Rerunning resumes: "
               "rows already in results.csv are skipped.")


def add_command(sub) -> None:
    p = add_subcommand(sub, "sweep", _cmd_sweep, SUMMARY, DESCRIPTION)
    p.add_argument("spec", help="bundled sweep name (sweep_gains) or path to a sweep .yaml (see "
                                "drake_mm/sweep/spec.py, diagrams/sweep_gains.yaml)")
    p.add_argument("--out", help="output directory (default out/<spec name>)")
    p.add_argument("--workers", type=int, default=1, help="local worker processes (default 1: in process)")
    p.add_argument("--dask", metavar="ADDRESS", help="run on an existing Dask scheduler, e.g. tcp://127.0.0.1:8786")
    p.add_argument("--no-plots", action="store_true", help="skip error_vs_<parameter>.png and heatmap.png")
    p.add_argument("--bench", action="store_true",
                   help="measure runs/s for 1 and 2 local workers and a 2-worker Dask LocalCluster "
                        "(benchmarks/sweep_bench.py: needs drake_mm[bench])")
    p.add_argument("--bench-runs", type=int, default=None, help="runs per executor for --bench (default all)")
    p.add_argument("--max-runs", type=int, default=DEFAULT_MAX_RUNS, metavar="N",
                   help=f"refuse a sweep of more than N runs, counted from the spec (default {DEFAULT_MAX_RUNS})")


def _bench_module():
    """benchmarks/sweep_bench.py, which lives beside the product: there only when installed."""
    try:
        from drake_mm.benchmarks import sweep_bench
    except ImportError as e:
        if e.name not in ("drake_mm.benchmarks", BENCH_MODULE):
            raise
        raise SweepError("--bench", "", f"needs {BENCH_MODULE}, which is not installed; expected the benchmarks "
                         "beside drake_mm: pip install drake_mm[bench] (in a checkout: bash setup.sh)") from None
    return sweep_bench


def bundled_sweep_names() -> list[str]:
    """The sweep files shipped in diagrams/ (sweep_gains, ...), by name."""
    return sorted(p.stem for p in diagrams_dir().glob("sweep_*.yaml"))


def _cmd_sweep(args) -> int:
    # A bundled name as `simulate` takes one, from any directory; a path otherwise.
    path = resolve_bundled_or_path(args.spec, diagrams_dir(), bundled_sweep_names, "sweep", SweepError)
    spec = load_sweep(path)
    out = Path(args.out or f"out/{path.stem}")
    for option, value in (("--workers", args.workers), ("--max-runs", args.max_runs)):
        if value < 1:
            raise SweepError(option, "", f"is {value}; expected at least 1")
    if args.bench:
        print(json.dumps(_bench_module().bench(spec, out, args.bench_runs), indent=2))
        return 0
    try:
        table = run_sweep(spec, out, workers=args.workers, dask_address=args.dask, plots=not args.no_plots,
                          max_runs=args.max_runs, quiet=args.console.verbosity == QUIET)
    except SweepInterrupted as e:
        print(f"sweep: {e}; the rows so far are in {out / 'results.csv'}; rerun the same command to resume "
              "(interrupted runs are run again)", file=sys.stderr)
        return 1
    except SchedulerLost as e:
        print(f"sweep: {e}", file=sys.stderr)
        return 1
    status = table.get("status", np.array([]))
    ok, limited = int(np.sum(status == "ok")), int(np.sum(status == "limit_exceeded"))
    print(f"sweep: {len(status)} rows in {out / 'results.csv'} ({ok} ok, " +
          (f"{limited} limit_exceeded, " if limited else "") +
          f"{len(status) - ok - limited} failed, invalid or error); columns also in results.npz")
    return 0

"""drake-mm sweep: many scenarios from one, run locally or on Dask, one table.

A sweep file (sweep_spec.py) names a base scenario and what to vary by dotted path:
a `grid` (every combination) and `random` draws (`samples` per grid point, from
`seed`). Before anything runs, the number of runs is counted from the spec and
refused above `--max-runs` (default 10000), and the base scenario and one override
of each path are validated (a typo in a path, an index out of range: exit 2). Runs
are then generated one at a time, never all in memory (sweep_runs.py), each
scenario built as YAML merged over the base with load_scenario's validation
(sweep_overrides.py: an invalid value is a row with status "invalid"), and executed
in this process, on a local pool or on Dask (sweep_executors.py).

Rows are appended to <out>/results.csv as runs finish (sweep_table.py), keyed by
run_id, a hash of the run's content. A rerun skips the rows already there and
retries interrupted ones; a sweep whose spec or base files changed since is refused
in that --out (sweep.json holds the fingerprint). A run that raised (a bug, not
physics) is an "error" row naming the exception, its traceback in
<out>/tracebacks/<run_id>.txt. At the
end the table is also written as results.npz and results.parquet, and plotted
(sweep_plots.py).

The sweep's parts stay importable from here: load_sweep, SweepSpec, run_sweep,
load_table, ...
"""

import dataclasses
import itertools
import json
import sys
import time
from pathlib import Path

import numpy as np

from drake_mm import atomic_io, interrupts
from drake_mm.sweep_executors import TRACEBACK, Progress, check_dask_address, connect_dask, execute, run_one
from drake_mm.sweep_overrides import base_scenario, build_override, validate_spec
from drake_mm.sweep_runs import RunSpec, base_fingerprint, expand, iter_runs, scenario_for, spec_fingerprint
from drake_mm.sweep_spec import (DEFAULT_MAX_RUNS, Distribution, SweepError, SweepSpec, check_size, count_runs,
                                 load_sweep)
from drake_mm.sweep_table import Table, columns_for, load_table, read_rows, write_columnar

BENCH_MODULE = "drake_mm.benchmarks.sweep_bench"


class SweepInterrupted(Exception):
    """Ctrl-C or SIGTERM stopped the sweep; the rows so far are kept and a rerun resumes."""


def run_sweep(spec: SweepSpec, out_dir, workers: int = 1, dask_address: str | None = None, client=None,
              plots: bool = True, quiet: bool = False, stream=sys.stderr, limit: int | None = None,
              finish_times: list | None = None, max_runs: int = DEFAULT_MAX_RUNS) -> dict:
    """Runs every run not yet in <out_dir>/results.csv; returns the table (columns).

    The spec is counted (at most `max_runs`) and validated first; the output directory is
    locked; runs are streamed. Interrupted (KeyboardInterrupt, or the CLI's SIGTERM), it
    keeps the rows so far, writes the columnar table and raises SweepInterrupted.

    Args:
        workers: >1 runs on a local process pool (forkserver/spawn); 1 runs in this process.
        dask_address / client: run on an existing Dask distributed scheduler instead.
        limit: run at most this many of the missing runs (for tests of resuming).
        finish_times: if given, receives time.perf_counter() as each run completes (for the
            benchmark of runs per second, benchmarks/sweep_bench.py).

    Raises:
        SweepError: a spec that is too large or invalid, a changed spec in the same out_dir.
        SweepInterrupted: stopped by Ctrl-C or SIGTERM.
    """
    total = check_size(spec, max_runs)
    if dask_address:
        check_dask_address(dask_address)
    validate_spec(spec)
    own_client = connect_dask(dask_address) if dask_address and client is None else None
    try:
        return _run_sweep_in(spec, out_dir, workers, own_client or client, plots, quiet, stream, limit,
                             finish_times, total)
    finally:
        if own_client is not None:
            own_client.close()


def _run_sweep_in(spec, out_dir, workers, client, plots, quiet, stream, limit, finish_times, total) -> dict:
    with atomic_io.OutputDir(out_dir) as out:
        out_dir = out.path
        base = base_fingerprint(spec)
        _check_same_sweep(spec, out_dir, spec_fingerprint(spec, base))
        table = Table(out_dir / "results.csv", columns_for(spec))
        skipped = len(table.done)
        progress = Progress(total, skipped, stream, quiet)
        todo = (r for r in iter_runs(spec, base) if r.run_id not in table.done)
        if limit is not None:
            todo = itertools.islice(todo, limit)
        stopped = []

        def on_row(row):
            if row["status"] == "interrupted":   # in-process: this run was cut short; it is retried on resume
                stopped.append(row)
                raise KeyboardInterrupt
            _write_traceback(out_dir, row)
            table.append(row)
            progress.update(row)
            if finish_times is not None:
                finish_times.append(time.perf_counter())
            if interrupts.requested():   # a signal that arrived while a run was being summarized
                raise KeyboardInterrupt
        try:
            execute(todo, workers, on_row, client)
        except KeyboardInterrupt:
            stopped.append(None)
        finally:
            with interrupts.shielded():
                table.close()
                progress.finish()
        with interrupts.shielded():
            ids = {r.run_id for r in iter_runs(spec, base)}   # this sweep's rows only
            write_columnar(out_dir, ids)
            if plots and not stopped:
                plot_table(out_dir, spec)
            result = load_table(out_dir, ids)
        if stopped:
            raise SweepInterrupted(f"{interrupts.reason()} after {progress.done + skipped} of {total} runs")
        return result


def _write_traceback(out_dir: Path, row: dict) -> None:
    """A run that raised: its traceback beside the table, before its row says where to find it."""
    text = row.pop(TRACEBACK, None)
    if text is not None:
        (out_dir / "tracebacks").mkdir(exist_ok=True)
        atomic_io.write_text(out_dir / "tracebacks" / f"{row['run_id']}.txt", text)


def _check_same_sweep(spec: SweepSpec, out_dir: Path, fingerprint: str) -> None:
    """Refuses a sweep whose rows would mix with another's; records this one's fingerprint."""
    record = out_dir / "sweep.json"
    has_rows = bool(read_rows(out_dir / "results.csv"))
    if has_rows:
        try:
            previous = json.loads(record.read_text()).get("fingerprint")
        except (OSError, ValueError, AttributeError):
            previous = None
        if previous != fingerprint:
            raise SweepError(str(out_dir / "results.csv"), "", "holds rows of another sweep (the spec, its base "
                             "scenario or robot file changed since, or sweep.json is missing); expected the same "
                             "sweep to resume: use another --out, or remove results.csv to start over")
    atomic_io.write_text(record, json.dumps({**dataclasses.asdict(spec), "fingerprint": fingerprint}, indent=2))


def plot_table(out_dir, spec: SweepSpec) -> list[Path]:
    """error_vs_<param>.png for each parameter, and heatmap.png for a 2-D grid (sweep_plots.py)."""
    from drake_mm.sweep_plots import plot_sweep
    return plot_sweep(out_dir, spec, load_table(out_dir))


# ---------------------------------------------------------------- CLI

SUMMARY = "run a grid / Monte Carlo sweep of a scenario (local pool or Dask)"
DESCRIPTION = ("Runs every scenario of a sweep file; results.csv/.npz and plots in --out. Rerunning resumes: "
               "rows already in results.csv are skipped.")


def add_command(sub) -> None:
    from drake_mm.cli_simulate import add_subcommand
    p = add_subcommand(sub, "sweep", _cmd_sweep, SUMMARY, DESCRIPTION)
    p.add_argument("spec", help="sweep .yaml (see drake_mm/sweep_spec.py, diagrams/sweep_gains.yaml)")
    p.add_argument("--out", help="output directory (default out/sweep_<spec name>)")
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


def _cmd_sweep(args) -> int:
    spec = load_sweep(args.spec)
    out = Path(args.out or f"out/sweep_{Path(args.spec).stem}")
    for option, value in (("--workers", args.workers), ("--max-runs", args.max_runs)):
        if value < 1:
            raise SweepError(option, "", f"is {value}; expected at least 1")
    if args.bench:
        print(json.dumps(_bench_module().bench(spec, out, args.bench_runs), indent=2))
        return 0
    try:
        table = run_sweep(spec, out, workers=args.workers, dask_address=args.dask, plots=not args.no_plots,
                          max_runs=args.max_runs)
    except SweepInterrupted as e:
        print(f"sweep: {e}; the rows so far are in {out / 'results.csv'}; rerun the same command to resume "
              "(interrupted runs are run again)", file=sys.stderr)
        return 1
    status = table.get("status", np.array([]))
    print(f"sweep: {len(status)} rows in {out / 'results.csv'} ({int(np.sum(status == 'ok'))} ok, "
          f"{int(np.sum(status != 'ok'))} failed, invalid or error); columns also in results.npz")
    return 0


__all__ = ["SweepSpec", "Distribution", "RunSpec", "SweepError", "SweepInterrupted", "load_sweep", "count_runs",
           "check_size", "validate_spec", "iter_runs", "expand", "base_scenario", "build_override", "scenario_for",
           "run_one", "run_sweep", "load_table", "read_rows", "write_columnar", "plot_table"]

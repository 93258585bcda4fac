"""drake-mm sweep: many scenarios from one, run locally or on Dask, one table.

A sweep file (sweep/spec.py) names a base scenario and what to vary by dotted path:
a `grid` (every combination) and `random` draws (`samples` per grid point, from
`seed`). Before anything runs, the number of runs is counted from the spec and
refused above `--max-runs` (default 10000), and the base scenario and one override
of each path are validated (a typo in a path, an index out of range: exit 2). Runs
are then generated one at a time, never all in memory (sweep/runs.py), each
scenario built as YAML merged over the base with load_scenario's validation
(sweep/overrides.py: an invalid value is a row with status "invalid"), and executed
in this process, on a local pool or on Dask (sweep/executors.py).

Rows are appended to <out>/results.csv as runs finish (sweep/table.py), keyed by
run_id, a hash of the run's content. A rerun skips the rows already there and
retries interrupted ones and those it cannot trust (torn, hand edited into something
malformed or into another run's ids or values, repeated: each named in one line); a
sweep whose spec or base files changed since is refused in that --out (sweep.json
holds the fingerprint). A run that raised (a bug, not
physics) is an "error" row naming the exception, its traceback in
<out>/tracebacks/<run_id>.txt; so is a run whose worker died under it (the sweep goes
on). A lost Dask scheduler ends the sweep with the rows so far kept (SchedulerLost). At the
end the table is also written as results.npz and results.parquet, and plotted
(sweep/plots.py).

The command itself (its arguments, --bench) is drake_mm/cli/sweep.py.
"""

import contextlib
import dataclasses
import itertools
import json
import sys
import time
from pathlib import Path

from drake_mm.io import atomic_io, interrupts
from drake_mm.sweep.executors import (TRACEBACK, Progress, SchedulerLost, check_dask_address, connect_dask, execute,
                                      quiet_once_lost, row_of)
from drake_mm.sweep.overrides import BaseScenarios, validate_spec
from drake_mm.sweep.runs import base_fingerprint, iter_runs, spec_fingerprint
from drake_mm.sweep.spec import DEFAULT_MAX_RUNS, SweepError, SweepSpec, check_size
from drake_mm.sweep.table import Table, columns_for, load_table, read_rows, write_columnar

class SweepInterrupted(Exception):
    """Ctrl-C or SIGTERM stopped the sweep; the rows so far are kept and a rerun resumes."""


def run_sweep(spec: SweepSpec, out_dir, workers: int = 1, dask_address: str | None = None, client=None,
              plots: bool = True, quiet: bool = False, stream=None, limit: int | None = None,
              finish_times: list | None = None, max_runs: int = DEFAULT_MAX_RUNS) -> dict:
    """Runs every run not yet in <out_dir>/results.csv; returns the table (columns).

    The spec is counted (at most `max_runs`) and validated first; the output directory is
    locked; runs are streamed. Interrupted (KeyboardInterrupt, or the CLI's SIGTERM), it
    keeps the rows so far, writes the columnar table and raises SweepInterrupted. A lost Dask
    scheduler likewise, with the plots too, raising SchedulerLost (its message says how many
    rows are kept). A local worker that dies is its run's "error" row; the sweep goes on.

    Args:
        workers: >1 runs on a local process pool (forkserver/spawn); 1 runs in this process.
        dask_address / client: run on an existing Dask distributed scheduler instead.
        stream: where progress and notes go (None: sys.stderr at the time of the call).
        limit: run at most this many of the missing runs (for tests of resuming).
        finish_times: if given, receives time.perf_counter() as each run completes (for the
            benchmark of runs per second, benchmarks/sweep_bench.py).

    Raises:
        SweepError: a spec that is too large or invalid, a changed spec in the same out_dir.
        SweepInterrupted: stopped by Ctrl-C or SIGTERM.
        SchedulerLost: the Dask scheduler went away (killed, unreachable) during the sweep.
    """
    total = check_size(spec, max_runs)
    if dask_address:
        check_dask_address(dask_address)
    bases = BaseScenarios()   # this sweep's: loaded once here, passed to everything that needs the base
    validate_spec(spec, bases)
    own_client = connect_dask(dask_address) if dask_address and client is None else None
    client = own_client or client
    with quiet_once_lost(client) if client is not None else contextlib.nullcontext():
        try:
            return _run_sweep_in(spec, out_dir, workers, client, plots, quiet, stream, limit, finish_times, total,
                                 bases)
        finally:
            if own_client is not None:
                own_client.close()


def _run_sweep_in(spec, out_dir, workers, client, plots, quiet, stream, limit, finish_times, total, bases) -> dict:
    with atomic_io.OutputDir(out_dir) as out:
        out_dir = out.path
        base = base_fingerprint(spec, bases)
        _check_same_sweep(spec, out_dir, spec_fingerprint(spec, base))
        table = Table(out_dir / "results.csv", columns_for(spec), lambda rows: _not_their_runs(rows, spec, base))
        stream = sys.stderr if stream is None else stream
        if not quiet:
            for note in table.notes:   # rows a resume does not trust: run again
                print(f"sweep: {note}", file=stream, flush=True)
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
        lost = False
        try:
            execute(todo, workers, on_row, client, bases)
        except KeyboardInterrupt:
            stopped.append(None)
        except SchedulerLost:
            lost = True
        finally:
            with interrupts.shielded():
                table.close()
                progress.finish()
        with interrupts.shielded():
            ids = {r.run_id for r in iter_runs(spec, base)}   # this sweep's rows only
            write_columnar(out_dir, ids)
            result = load_table(out_dir, ids)
            if plots and not stopped and result:   # (a scheduler lost before any row: nothing to plot)
                plot_table(out_dir, spec)
        if stopped:
            raise SweepInterrupted(f"{interrupts.reason()} after {progress.done + skipped} of {total} runs")
        if lost:
            kept = len(result.get("run_id", ()))
            raise SchedulerLost(f"lost the Dask scheduler after {progress.done + skipped} of {total} runs; "
                                f"{kept} rows are kept in {out_dir / 'results.csv'} (results.npz"
                                f"{' and the plots' if plots else ''} from them); rerun the same command to "
                                "resume (the runs that were in flight run again)")
        return result


def _not_their_runs(rows: list[dict], spec: SweepSpec, base: str) -> dict:
    """{run_id: problem} for the rows whose ids or varied values are not those of their run_id's
    run (a hand edit): the runs are generated again, one at a time, and compared as written."""
    by_id = {r["run_id"]: r for r in rows}
    wrong = {}
    found = 0
    for run in iter_runs(spec, base):
        row = by_id.get(run.run_id)
        if row is None:
            continue
        found += 1
        for column, value in row_of(run).items():
            text = "" if value is None else str(value)   # as csv writes it (a float's repr, a list's JSON)
            if row[column] != text:
                shown = row[column] if len(row[column]) <= 40 else row[column][:40] + "..."
                wrong[run.run_id] = f", column {column}: is {shown!r}; expected {text!r}, its run's"
                break
        if found == len(by_id):
            break
    return wrong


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
    """error_vs_<param>.png for each parameter, and heatmap.png for a 2-D grid (sweep/plots.py)."""
    from drake_mm.sweep.plots import plot_sweep
    return plot_sweep(out_dir, spec, load_table(out_dir))

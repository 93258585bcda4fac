"""Where a sweep's runs execute: in this process, on a local process pool, or on Dask.

Each executor keeps at most two runs per worker in flight, so a sweep of any size is
streamed, and hands each row back as its run ends. A run never raises: a scenario
that does not validate is an "invalid" row, one that the physics or the integrator
gave up on is "failed" (the run's own summary says so), and one that raised is an
"error" row naming the exception, with the traceback carried back (under TRACEBACK)
for the sweep to write beside the table: a bug is not mistaken for a hard run.
"""

import itertools
import json
import multiprocessing
import re
import signal
import sys
import time
import traceback
import warnings

from drake_mm.io.errors import InputError
from drake_mm.sweep.overrides import BaseScenarios
from drake_mm.sweep.runs import RunSpec, scenario_for
from drake_mm.sweep.spec import SweepError
from drake_mm.sweep.table import SUMMARY_COLUMNS

DASK_SCHEMES = ("tcp", "tls", "ucx", "inproc", "ws", "wss")
DASK_CONNECT_TIMEOUT_S = 5
TRACEBACK = "traceback"   # a row's key (not a column) for the traceback of a run that raised
POLL_S = 0.5   # how long an executor waits for a run to end before looking again (Ctrl-C stays prompt)


def run_one(run: RunSpec, bases: BaseScenarios | None = None) -> dict:
    """One row: ids, varied values, status, reason and the summary's numbers. Never raises.

    Args:
        bases: the sweep's loaded bases in this process (a fresh BaseScenarios if None: loads the base).
    """
    from drake_mm.sim.run import run_scenario
    start = time.perf_counter()
    row = {"run_id": run.run_id, "index": run.index, "sample": run.sample, "seed": run.seed}
    row.update({p: _cell(v) for p, v in run.values.items()})
    try:
        scenario = scenario_for(run, bases)
    except InputError as e:   # the run's values do not make a valid scenario
        row.update(status="invalid", reason=str(e))
    except Exception as e:   # a bug in building the override: recorded, the sweep goes on
        _raised(row, run, e)
    else:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                summary = run_scenario(scenario).summary
            row.update(status=summary["status"], reason=summary["reason"])
            row.update({k: summary.get(k) for k in SUMMARY_COLUMNS})
        except Exception as e:   # a build that raised (the run reports its own failures): recorded
            _raised(row, run, e)
    row["run_wall_s"] = time.perf_counter() - start
    return row


def _raised(row: dict, run: RunSpec, error: Exception) -> None:
    """An "error" row naming the exception; its traceback rides along for the sweep to write."""
    row.update(status="error", reason=f"{type(error).__name__}: {' '.join(str(error).split())} "
               f"(traceback in tracebacks/{run.run_id}.txt)")
    row[TRACEBACK] = traceback.format_exc()


def _cell(value):
    """A varied value as results.csv holds it: lists as JSON, scalars as they are."""
    return json.dumps(value) if isinstance(value, list) else value


# A pool or Dask worker's BaseScenarios, made new by `_worker_init` each time a sweep starts
# there: the worker's share of the sweep's bases (a loaded Scenario cannot be sent to it), set
# only in worker processes and read only by `_run_in_worker`.
_worker_bases = None


def _worker_init():
    """Once per worker and sweep: import Drake and drake_mm (robot descriptions are then cached per
    process) and start the worker's BaseScenarios for this sweep."""
    global _worker_bases
    import drake_mm.sim.run  # noqa: F401
    warnings.simplefilter("ignore")
    _worker_bases = BaseScenarios()


def _run_in_worker(run: RunSpec) -> dict:
    """run_one in a pool or Dask worker, with the worker's bases for this sweep."""
    return run_one(run, _worker_bases)


def _pool_worker_init():
    """A local pool worker leaves Ctrl-C to the main process, which ends it (a terminal's Ctrl-C
    reaches the whole process group; a worker must not turn its run into an "interrupted" row)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    _worker_init()


class Progress:
    """One line on stderr, rewritten as runs end: done, resumed, failed, runs/s."""

    def __init__(self, total: int, skipped: int, stream=sys.stderr, quiet=False):
        self.total, self.skipped, self.stream, self.quiet = total, skipped, stream, quiet
        self.done = self.failed = 0
        self.start = time.perf_counter()

    def update(self, row):
        self.done += 1
        self.failed += row["status"] != "ok"
        if not self.quiet:
            rate = self.done / max(time.perf_counter() - self.start, 1e-9)
            print(f"\rsweep: {self.done + self.skipped}/{self.total} done ({self.skipped} resumed), "
                  f"{self.failed} failed, {rate:.2f} runs/s", end="", file=self.stream, flush=True)

    def finish(self):
        if not self.quiet and self.done:
            print(file=self.stream, flush=True)


def check_dask_address(address: str) -> str:
    """'tcp://host:port' (or tls://, ucx://, inproc://, ws://, wss://) or 'host:port'; else SweepError."""
    scheme, sep, rest = address.partition("://")
    if sep:
        if scheme not in DASK_SCHEMES or not rest:
            raise SweepError("--dask", address, f"unknown scheme {scheme!r}; expected e.g. tcp://127.0.0.1:8786 "
                             f"(schemes {list(DASK_SCHEMES)})")
    elif not re.fullmatch(r"[\w.\-\[\]:]+:\d+", address):
        raise SweepError("--dask", address, "is not a scheduler address; expected e.g. tcp://127.0.0.1:8786")
    return address


def connect_dask(address: str):
    from distributed import Client
    check_dask_address(address)
    try:
        return Client(address, timeout=f"{DASK_CONNECT_TIMEOUT_S}s")
    except (OSError, TimeoutError, ValueError) as e:
        raise SweepError("--dask", address, f"cannot reach a Dask scheduler there within "
                         f"{DASK_CONNECT_TIMEOUT_S} s ({' '.join(str(e).split())[:200]}); expected a running "
                         "scheduler (dask scheduler) at that address") from None


def _end_pool(pool) -> None:
    """Ends a ProcessPoolExecutor now: pending runs cancelled, running workers terminated."""
    processes = list(getattr(pool, "_processes", {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in processes:
        if proc.is_alive():
            proc.terminate()
    for proc in processes:
        proc.join(timeout=5)
        if proc.is_alive():
            proc.kill()


def _stream(runs, window: int, submit, wait_some, on_row, inflight: set) -> None:
    """Keeps `window` runs in flight (in `inflight`, for the caller to cancel), calling on_row
    as each ends and submitting the next; wait_some(futures) -> (done, not done)."""
    inflight.update(submit(r) for r in itertools.islice(runs, window))
    while inflight:
        done, _ = wait_some(set(inflight))
        for future in done:
            inflight.discard(future)
            on_row(future.result())
            nxt = next(runs, None)
            if nxt is not None:
                inflight.add(submit(nxt))


def execute(runs, workers: int, on_row, client=None, bases: BaseScenarios | None = None) -> None:
    """Runs `runs` (an iterator), at most 2 per worker in flight, calling on_row as each ends.

    Args:
        workers: >1 runs on a local process pool (forkserver/spawn); 1 runs in this process.
        client: a Dask distributed Client to run on instead.
        bases: the sweep's loaded bases, for the runs in this process (workers start their own).

    Ctrl-C / SIGTERM (KeyboardInterrupt here) stops at once: queued runs are cancelled and
    running ones ended (the local workers terminated), then it propagates.
    """
    runs = iter(runs)
    if client is not None:
        import distributed
        inflight = set()

        def wait_some(futures):
            try:
                return distributed.wait(list(futures), timeout=POLL_S, return_when="FIRST_COMPLETED")
            except TimeoutError:
                return set(), futures
        try:
            client.run(_worker_init)   # imports once per worker, before any run is timed
            window = 2 * max(1, len(client.scheduler_info().get("workers", {})))
            _stream(runs, window, lambda run: client.submit(_run_in_worker, run, pure=False,
                                                            key=f"drake_mm-run-{run.run_id}"),
                    wait_some, on_row, inflight)
        except BaseException:
            client.cancel([f for f in inflight if not f.done()])
            raise
    elif workers > 1:
        from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
        context = multiprocessing.get_context("forkserver" if "forkserver" in
                                              multiprocessing.get_all_start_methods() else "spawn")
        pool = ProcessPoolExecutor(max_workers=workers, mp_context=context, initializer=_pool_worker_init)
        try:
            _stream(runs, 2 * workers, lambda run: pool.submit(_run_in_worker, run),
                    lambda futures: wait(futures, timeout=POLL_S, return_when=FIRST_COMPLETED), on_row, set())
        except BaseException:
            _end_pool(pool)
            raise
        pool.shutdown(wait=True)
    else:
        bases = BaseScenarios() if bases is None else bases
        for r in runs:
            on_row(run_one(r, bases))

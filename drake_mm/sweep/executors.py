"""Where a sweep's runs execute: in this process, on a local process pool, or on Dask.

Runs are streamed (a worker, local or Dask, holds one run per thread at a time), so a sweep
of any size runs in bounded memory, and each row is handed back as its run ends. A run never raises: a scenario
that does not validate is an "invalid" row, one that the physics or the integrator
gave up on is "failed" (the run's own summary says so), and one that raised is an
"error" row naming the exception, with the traceback carried back (under TRACEBACK)
for the sweep to write beside the table: a bug is not mistaken for a hard run. A run whose
worker died under it (kill -9, the OOM killer) is an "error" row saying so, and the sweep
goes on; a lost Dask scheduler stops the sweep with SchedulerLost, the rows so far kept.
"""

import contextlib
import itertools
import json
import logging
import multiprocessing
import re
import signal
import sys
import time
import traceback
import warnings
from concurrent.futures import CancelledError

from drake_mm.io.errors import InputError, one_line_error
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
    row = row_of(run)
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


def row_of(run: RunSpec) -> dict:
    """A row's ids and varied values, before its run says how it went."""
    row = {"run_id": run.run_id, "index": run.index, "sample": run.sample, "seed": run.seed}
    row.update({p: _cell(v) for p, v in run.values.items()})
    return row


def lost_row(run: RunSpec, why: str, wall_s: float | None = None) -> dict:
    """The "error" row of a run whose worker died under it (`why`: what is known of the death)."""
    return {**row_of(run), "status": "error", "run_wall_s": wall_s,
            "reason": f"{why} while running row {run.index}; the sweep went on without it (delete this row "
                      "from results.csv and rerun to run it again)"}


def death_of(exitcode: int | None) -> str:
    """'worker died (signal 9, SIGKILL: e.g. the OOM killer)' from a process's exit code."""
    if exitcode is None:
        return "worker died"
    if exitcode < 0:
        try:
            name = signal.Signals(-exitcode).name
        except ValueError:
            name = "unknown signal"
        hint = ": e.g. the OOM killer or kill -9" if -exitcode == signal.SIGKILL else ""
        return f"worker died (signal {-exitcode}, {name}{hint})"
    return f"worker died (exit code {exitcode})"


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

    def __init__(self, total: int, skipped: int, stream=None, quiet=False):
        # sys.stderr as it is now (a default argument would keep the one of import time)
        self.total, self.skipped, self.quiet = total, skipped, quiet
        self.stream = sys.stderr if stream is None else stream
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


class SchedulerLost(Exception):
    """The Dask scheduler went away mid-sweep: the runs it held are not rows, so a rerun runs them."""


class _Worker:
    """One local worker process and its own pipe: the run it holds is always known."""

    def __init__(self, context):
        self.conn, child = context.Pipe()
        self.process = context.Process(target=_pool_worker_main, args=(child,), name="drake_mm-sweep-worker",
                                       daemon=True)
        self.process.start()
        child.close()
        self.run, self.sent_at = None, 0.0

    def send(self, run: RunSpec) -> bool:
        """Hands `run` to the worker; False if it has died (its pipe closed: BrokenPipeError).

        The run is its own either way: a worker that cannot take it is replaced by the pool, and
        one that dies unreplaced is noticed by its sentinel, which makes the run its error row.
        """
        self.run, self.sent_at = run, time.perf_counter()
        try:
            self.conn.send(run)
        except OSError:
            return False
        return True

    def result(self) -> dict:
        """The row of its run: the worker's own, or an "error" row if the worker died under it."""
        run, self.run = self.run, None
        try:
            if self.conn.poll():   # a worker that sent its row and then died still gave its row
                return self.conn.recv()
        except (EOFError, OSError):
            pass
        self.process.join(timeout=5)
        return lost_row(run, death_of(self.process.exitcode), time.perf_counter() - self.sent_at)

    def end(self) -> None:
        self.conn.close()
        if self.process.is_alive():
            self.process.terminate()


def _pool_worker_main(conn) -> None:
    """A local worker: rows for the runs its pipe sends, until the pipe closes."""
    _pool_worker_init()
    while True:
        try:
            run = conn.recv()
        except (EOFError, OSError):
            return
        conn.send(_run_in_worker(run))


def _run_on_pool(runs, workers: int, on_row) -> None:
    """Runs on `workers` local processes, one run each at a time.

    Each worker has its own pipe (not a shared queue, as ProcessPoolExecutor has, whose one dead
    worker breaks the whole pool and every run in it): a worker that dies (kill -9, the OOM
    killer) loses only the run it held, which becomes an "error" row saying so, and is replaced;
    the other workers' runs go on. The lost run is not retried: a run that exhausts memory would
    kill its next worker too.
    """
    from multiprocessing.connection import wait
    context = multiprocessing.get_context("forkserver" if "forkserver" in
                                          multiprocessing.get_all_start_methods() else "spawn")
    pool = [_Worker(context) for _ in range(workers)]

    def hand(i: int, run: RunSpec | None) -> None:
        """`run` (if any) to pool[i]; a fresh worker takes the place of one that has died."""
        if run is None:
            return
        if not pool[i].process.is_alive() or not pool[i].send(run):
            pool[i].end()
            pool[i] = _Worker(context)
            pool[i].send(run)
    try:
        for i in range(workers):
            hand(i, next(runs, None))
        while any(w.run is not None for w in pool):
            busy = [w for w in pool if w.run is not None]
            ready = set(wait([w.conn for w in busy] + [w.process.sentinel for w in busy], timeout=POLL_S))
            for i, worker in enumerate(pool):
                if worker.run is None or not ready & {worker.conn, worker.process.sentinel}:
                    continue
                row = worker.result()
                hand(i, next(runs, None))
                on_row(row)
    finally:   # normally idle; on Ctrl-C (KeyboardInterrupt from on_row or the wait) running runs end now
        for worker in pool:
            worker.end()
        for worker in pool:
            worker.process.join(timeout=5)
            if worker.process.is_alive():
                worker.process.kill()
                worker.process.join(timeout=5)


def _dask_row(future, run: RunSpec, client) -> dict:
    """The row of a finished Dask future: the run's own, or an "error" row saying why there is none.

    A worker that dies under a run is Dask's to handle: the scheduler runs the task again on
    another worker, up to its `distributed.scheduler.allowed-failures` (3 by default), and then
    gives up with KilledWorker, which is the row's reason here.
    """
    from distributed.scheduler import KilledWorker
    try:
        return future.result()
    except KilledWorker as e:
        allowed = e.allowed_failures
        return lost_row(run, f"Dask worker died (the scheduler gave up after {allowed + 1} "
                             f"worker{'s' if allowed else ''} died running it: its "
                             f"distributed.scheduler.allowed-failures is {allowed})")
    except CancelledError:
        if client.status != "running":
            raise SchedulerLost() from None
        return lost_row(run, "the run was cancelled on the Dask cluster")
    except Exception as e:   # the task did not give a row (e.g. a worker that cannot unpickle it)
        return {**row_of(run), "status": "error", "reason": f"Dask: {type(e).__name__}: {one_line_error(e)}"}


class _WhileConnected(logging.Filter):
    """Passes distributed.client's records only while the client is connected."""

    def __init__(self, client):
        super().__init__()
        self.client = client

    def filter(self, record) -> bool:
        return self.client.status == "running"


@contextlib.contextmanager
def quiet_once_lost(client):
    """distributed.client's log silenced once its scheduler is gone (and while it closes): its
    reconnect attempts log tracebacks that say no more than SchedulerLost's one line."""
    logger, only_connected = logging.getLogger("distributed.client"), _WhileConnected(client)
    logger.addFilter(only_connected)
    try:
        yield
    finally:
        logger.removeFilter(only_connected)


def _run_on_dask(runs, client, on_row) -> None:
    """Runs on a Dask distributed client, one per worker thread in flight.

    Raises:
        SchedulerLost: the client lost its scheduler (killed, its machine gone); the runs in
            flight are lost (the futures cancelled), the rows so far are the caller's to keep.
    """
    import distributed
    inflight = {}   # future -> run

    def submit(run):
        inflight[client.submit(_run_in_worker, run, pure=False, key=f"drake_mm-run-{run.run_id}")] = run
    try:
        client.run(_worker_init)   # imports once per worker, before any run is timed
        # One run per worker thread: a run queued on a worker behind a long one would wait while
        # another worker idles, and would be charged with that worker's death (KilledWorker).
        workers = client.scheduler_info().get("workers", {})
        window = max(1, sum(w.get("nthreads", 1) for w in workers.values()))
        for run in itertools.islice(runs, window):
            submit(run)
        while inflight:
            try:
                done, _ = distributed.wait(list(inflight), timeout=POLL_S, return_when="FIRST_COMPLETED")
            except TimeoutError:
                continue
            except CancelledError:   # FuturesCancelledError: the client's reconnect cancels every future
                if client.status != "running":
                    raise SchedulerLost() from None
                done = [f for f in inflight if f.cancelled()]   # cancelled by another client: rows
            for future in done:
                row = _dask_row(future, inflight.pop(future), client)
                nxt = next(runs, None)
                if nxt is not None:
                    submit(nxt)
                on_row(row)
    except KeyboardInterrupt:
        if client.status == "running":
            client.cancel([f for f in inflight if not f.done()])
        raise
    except OSError:
        # A submit, run or scheduler_info on a client whose scheduler is gone (CommClosedError).
        if client.status == "running":
            raise
        raise SchedulerLost() from None


def execute(runs, workers: int, on_row, client=None, bases: BaseScenarios | None = None) -> None:
    """Runs `runs` (an iterator), calling on_row as each ends.

    Args:
        workers: >1 runs on a local process pool (forkserver/spawn), one run per worker at a
            time; 1 runs in this process.
        client: a Dask distributed Client to run on instead (one run per worker thread in flight).
        bases: the sweep's loaded bases, for the runs in this process (workers start their own).

    A local worker that dies (kill -9, the OOM killer) gives its run an "error" row and is
    replaced; a Dask worker's death is the scheduler's to retry (then an "error" row).
    Ctrl-C / SIGTERM (KeyboardInterrupt here) stops at once: queued runs are cancelled and
    running ones ended (the local workers terminated), then it propagates.

    Raises:
        SchedulerLost: the Dask client lost its scheduler.
    """
    runs = iter(runs)
    if client is not None:
        _run_on_dask(runs, client, on_row)
    elif workers > 1:
        _run_on_pool(runs, workers, on_row)
    else:
        bases = BaseScenarios() if bases is None else bases
        for r in runs:
            on_row(run_one(r, bases))

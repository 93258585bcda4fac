"""Sweeps that lose their workers: a local worker killed under its run (kill -9, as the OOM
killer does), a Dask worker killed while the scheduler lives, and the Dask scheduler itself
killed. Real processes and a real Dask scheduler; each sweep's long run (a 1000 s simulation)
is what keeps a worker busy long enough to be killed, found from outside as a process."""

import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time

import numpy as np
import psutil
import pytest

from drake_mm import sweep
from drake_mm.sweep.runs import iter_runs
from drake_mm.sweep.runner import run_sweep
from drake_mm.sweep.spec import load_sweep

# Row 0 would run for minutes; the rest take a fraction of a second each.
LONG_FIRST = "scenario: paper_5dof\ngrid:\n  duration: [1000.0, 0.1, 0.15, 0.2]\n"


def _sweep_cli(path, out, *options):
    """The sweep command as a process, its stderr collected as it comes (the progress line has no newline)."""
    proc = subprocess.Popen([sys.executable, "-m", "drake_mm.cli", "sweep", str(path), "--out", str(out), *options],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    err = []
    threading.Thread(target=lambda: err.extend(iter(lambda: proc.stderr.read(1), "")), daemon=True).start()
    return proc, err


def _wait_for(condition, what, timeout=180):
    deadline = time.time() + timeout
    while not condition():
        assert time.time() < deadline, f"timed out waiting for {what}"
        time.sleep(0.05)


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM])   # the OOM killer's; a `kill` of the worker
def test_a_killed_local_worker_is_an_error_row_and_the_sweep_goes_on(tmp_path, sig):
    """The worker holding row 0 killed: that row says why, the other worker's run in flight
    finishes, a fresh worker takes the dead one's place, and results.npz and the plots are written."""
    path, out = tmp_path / "sweep.yaml", tmp_path / "out"
    path.write_text(LONG_FIRST)
    proc, err = _sweep_cli(path, out, "--workers", "2")
    try:
        # Row 1 done means the other worker has row 2 in flight; row 0 went to the first worker
        # started (the lowest pid of the forkserver's children), which is still in it.
        _wait_for(lambda: "1/4 done" in "".join(err) or proc.poll() is not None, "the first short row")
        workers = [p for p in psutil.Process(proc.pid).children(recursive=True) if p.ppid() != proc.pid]
        assert len(workers) == 2, workers
        first = min(workers, key=lambda p: p.pid)
        os.kill(first.pid, sig)
        assert proc.wait(timeout=180) == 0, "".join(err)
    finally:
        if proc.poll() is None:
            proc.kill()
    stderr = "".join(err)
    assert "Traceback" not in stderr and "BrokenProcessPool" not in stderr, stderr
    table = sweep.load_table(out)
    assert table["index"].tolist() == [0, 1, 2, 3]
    assert table["status"].tolist() == ["error", "ok", "ok", "ok"], table["reason"]
    assert table["reason"][0].startswith(f"worker died (signal {int(sig)}, {sig.name}") and \
        "while running row 0" in table["reason"][0]
    assert np.load(out / "results.npz")["status"].tolist() == table["status"].tolist()
    assert (out / "error_vs_duration.png").stat().st_size > 1000


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_a_killed_dask_scheduler_is_one_line_and_keeps_the_rows(tmp_path):
    """The scheduler killed while row 2 runs: one line saying 2 rows are kept and that a rerun
    resumes, exit 1, results.npz and the plot from those rows, no FuturesCancelledError."""
    pytest.importorskip("distributed")
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    dask = [sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port", str(port),
            "--no-dashboard"]
    scheduler = subprocess.Popen(dask, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    worker = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", address, "--nthreads", "1",
                               "--no-dashboard", "--death-timeout", "10"], stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL, start_new_session=True)
    path, out = tmp_path / "sweep.yaml", tmp_path / "out"
    path.write_text("scenario: paper_5dof\ngrid:\n  duration: [0.1, 0.2, 1000.0]\n")
    proc = None
    try:
        import distributed
        with distributed.Client(address, timeout="60s") as client:   # retries until the scheduler listens
            client.wait_for_workers(1, timeout=120)
        proc, err = _sweep_cli(path, out, "--dask", address)
        _wait_for(lambda: "2/3 done" in "".join(err) or proc.poll() is not None, "two rows")
        os.kill(scheduler.pid, signal.SIGKILL)
        assert proc.wait(timeout=60) == 1, "".join(err)
    finally:
        if proc is not None and proc.poll() is None:
            proc.kill()
        for p in (scheduler, worker):   # each in its own session: the dask worker's nanny and worker too
            os.killpg(p.pid, signal.SIGKILL)
            p.wait(timeout=30)
    stderr = "".join(err)
    assert "Traceback" not in stderr and "CancelledError" not in stderr, stderr
    # Besides the progress line (its rewrites read as lines here: text mode), one line.
    said = [line for line in stderr.splitlines() if line and not re.fullmatch(r"sweep: \d/3 done .*runs/s", line)]
    assert len(said) == 1, stderr
    last = said[0]
    assert last.startswith("sweep: lost the Dask scheduler after 2 of 3 runs; 2 rows are kept") and \
        "rerun the same command to resume" in last, stderr
    assert np.load(out / "results.npz")["duration"].tolist() == [0.1, 0.2]
    assert (out / "error_vs_duration.png").stat().st_size > 1000


def test_a_killed_dask_worker_is_an_error_row_and_the_sweep_goes_on(tmp_path):
    """A Dask worker process killed under row 0 (the scheduler alive): with allowed-failures 0 the
    scheduler gives up on that run at once, which is its error row; the other rows are run."""
    distributed = pytest.importorskip("distributed")
    import dask
    spec = load_sweep("s", text=LONG_FIRST)
    key = f"drake_mm-run-{next(iter_runs(spec)).run_id}"
    killed = []
    with dask.config.set({"distributed.scheduler.allowed-failures": 0}), \
            distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                     host="127.0.0.1") as cluster, distributed.Client(cluster) as watcher:

        def kill_the_worker_of_row_0():
            deadline = time.time() + 180
            while time.time() < deadline:
                holders = [w for w, keys in watcher.processing().items() if key in keys]
                if holders:
                    time.sleep(1.0)   # into the run, past the task's start
                    pid = watcher.run(os.getpid, workers=holders[:1])[holders[0]]   # the worker process's
                    os.kill(pid, signal.SIGKILL)
                    killed.append(holders[0])
                    return
                time.sleep(0.1)
        killer = threading.Thread(target=kill_the_worker_of_row_0, daemon=True)
        killer.start()
        table = run_sweep(spec, tmp_path, dask_address=cluster.scheduler_address, plots=True, quiet=True)
        killer.join(timeout=10)
    assert killed, (table["status"], table["reason"], table["run_wall_s"])
    assert table["status"].tolist() == ["error", "ok", "ok", "ok"], table["reason"]
    assert table["reason"][0].startswith("Dask worker died") and "while running row 0" in table["reason"][0]
    assert (tmp_path / "results.npz").is_file() and (tmp_path / "error_vs_duration.png").stat().st_size > 1000

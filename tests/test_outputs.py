"""Outputs are written atomically, never through a link, by one run at a
time, checked before simulating, and complete whatever signal or full disk interrupts them."""

import json
import os
import resource
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from conftest import run_cli, written

from drake_mm.io import atomic_io
from drake_mm.cli.app import main

SHORT = ["--scenario_text", "{duration: 0.3}", "--no-meshcat", "--no-replay"]


def test_a_symlinked_summary_is_replaced_not_followed(tmp_path):
    secret = written(tmp_path / "secret.txt", "keep me\n")
    out = tmp_path / "run"
    out.mkdir()
    (out / "summary.json").symlink_to(secret)
    (out / "log.npz").symlink_to(secret)
    assert main(["simulate", "paper_5dof", "--out", str(out), *SHORT]) == 0
    assert secret.read_text() == "keep me\n"
    assert not (out / "summary.json").is_symlink() and not (out / "log.npz").is_symlink()
    assert json.loads((out / "summary.json").read_text())["status"] == "ok"


def _file_size_limit(limit):
    def apply():   # what a full disk does to a write: it fails part-way (EFBIG here, ENOSPC there)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    return apply


def test_a_full_disk_leaves_a_consistent_set_and_one_line(tmp_path):
    out = tmp_path / "run"
    assert main(["simulate", "paper_5dof", "--out", str(out), *SHORT]) == 0
    old_log = (out / "log.npz").read_bytes()
    # Re-run into the same directory where only ~8 kB fit per file: the summary fits, the log does not.
    result = run_cli("simulate", "paper_5dof", "--out", str(out), "--scenario_text", "{duration: 0.4}",
                 "--no-meshcat", "--no-replay", preexec_fn=_file_size_limit(8000))
    assert result.returncode == 1, result.stderr
    assert "Traceback" not in result.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "failed" and "log.npz" in summary["reason"]
    assert summary["sim_time_s"] == 0.4   # the new run's summary, not the old one's
    assert "log.npz" not in summary["files"] and any("log.npz" in e for e in summary["output_errors"])
    # Neither a torn new log nor the old run's log beside the new summary.
    assert not (out / "log.npz").exists() and old_log
    assert not [p.name for p in out.iterdir() if p.name.endswith(".tmp")]


def test_a_first_run_on_a_full_disk_never_leaves_half_a_log(tmp_path):
    out = tmp_path / "first"
    result = run_cli("simulate", "paper_5dof", "--out", str(out), *SHORT, preexec_fn=_file_size_limit(8000))
    assert result.returncode == 1 and "Traceback" not in result.stderr, result.stderr
    assert json.loads((out / "summary.json").read_text())["status"] == "failed"
    assert not (out / "log.npz").exists()


def test_atomic_write_keeps_the_old_file_when_the_write_fails(tmp_path):
    path = tmp_path / "x.txt"
    path.write_text("old")
    with pytest.raises(RuntimeError):
        with atomic_io.atomic_path(path) as tmp:
            tmp.write_text("half")
            raise RuntimeError("disk full")
    assert path.read_text() == "old" and os.listdir(tmp_path) == ["x.txt"]


def test_a_killed_writers_temporary_files_are_cleared_by_the_next_run(tmp_path):
    (tmp_path / ".log.npz.ab12_xyz.tmp").write_bytes(b"half a log")
    (tmp_path / "notes.tmp").write_text("not ours")
    with atomic_io.OutputDir(tmp_path):
        assert sorted(os.listdir(tmp_path)) == [".drake_mm.lock", "notes.tmp"]


def test_a_locked_output_directory_is_refused_up_front(tmp_path):
    out = tmp_path / "shared"
    with atomic_io.OutputDir(out):   # another run holds it
        start = time.perf_counter()
        result = run_cli("simulate", "paper_5dof", "--out", str(out), *SHORT)
        assert result.returncode == 2 and "in use by another drake-mm run" in result.stderr
        assert result.stderr.count("\n") == 1 and time.perf_counter() - start < 30
        assert not (out / "summary.json").exists()
    # Released with its holder: the next run proceeds.
    assert main(["simulate", "paper_5dof", "--out", str(out), *SHORT]) == 0


def test_two_runs_at_once_into_one_directory_never_mix(tmp_path):
    out = tmp_path / "same"
    procs = [subprocess.Popen([sys.executable, "-m", "drake_mm.cli", "simulate", "paper_5dof", "--out", str(out),
                               "--scenario_text", f"{{duration: {d}}}", "--no-meshcat", "--no-replay"],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for d in (0.3, 0.4)]
    codes = sorted(p.wait(timeout=120) for p in procs)
    assert codes in ([0, 0], [0, 2])   # the second waits its turn or is refused, never interleaves
    summary = json.loads((out / "summary.json").read_text())
    log = np.load(out / "log.npz")
    assert log["t"][-1] == summary["sim_time_s"] and len(log["t"]) == summary["log_samples"]


def _start_long_run(out):
    proc = subprocess.Popen([sys.executable, "-m", "drake_mm.cli", "simulate", "paper_5dof", "--scenario_text",
                             "{duration: 1000.0}", "--out", str(out), "--no-meshcat", "--no-replay"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    line = proc.stderr.readline()   # the progress line: the simulation is running
    while line and "t =" not in line:
        line = proc.stderr.readline()
    assert "t =" in line
    return proc


@pytest.mark.parametrize("signals, reason", [([signal.SIGTERM], "SIGTERM"),
                                              ([signal.SIGINT, signal.SIGINT, signal.SIGINT], "Ctrl-C")])
def test_sigterm_and_repeated_ctrl_c_write_everything(tmp_path, signals, reason):
    out = tmp_path / "run"
    proc = _start_long_run(out)
    for sig in signals:   # the later ones land while results are being written
        proc.send_signal(sig)
        time.sleep(0.05)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 1, stderr
    assert "Traceback" not in stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted" and reason in summary["reason"]
    log = np.load(out / "log.npz")
    assert len(log["t"]) == summary["log_samples"] and log["t"][-1] <= summary["sim_time_s"]
    assert summary["final_task_error_norm"] is None   # it never got to the end


@pytest.mark.parametrize("out, problem", [("file", "is not a directory"), ("file/sub", "cannot be created"),
                                          ("/proc", "is not writable")])   # /proc: unwritable even for root
def test_an_unusable_out_is_refused_before_simulating(tmp_path, out, problem):
    (tmp_path / "file").write_text("x")
    out = tmp_path / out
    start = time.perf_counter()
    result = run_cli("simulate", "paper_5dof", "--out", str(out), "--scenario_text", "{duration: 1000.0}",
                 "--no-meshcat", "--no-replay")
    assert result.returncode == 2 and problem in result.stderr and "--out" in result.stderr, result.stderr
    assert result.stderr.count("\n") == 1
    assert time.perf_counter() - start < 30   # not after 1000 s of simulated time


def test_bench_json_under_a_file_is_one_line(tmp_path):
    (tmp_path / "existing_file").write_text("x")
    result = run_cli("bench", "--quick", "--json", str(tmp_path / "existing_file" / "x.json"))
    assert result.returncode == 2 and "--json" in result.stderr and result.stderr.count("\n") == 1, result.stderr


def test_summary_json_never_has_nan_literals(tmp_path):
    from drake_mm.sim import results
    results.write_summary(tmp_path, {"x": float("nan"), "y": [np.float64(2.0), float("-inf")], "n": np.int64(3)})
    text = (tmp_path / "summary.json").read_text()
    assert json.loads(text, parse_constant=lambda c: pytest.fail(c)) == {"x": None, "y": [2.0, None], "n": 3}

"""Sweeps refuse what they cannot do up front (huge, malformed or unreachable), stop promptly
and resume, key rows by content, read YAML as scenarios do, and type their columns."""

import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from drake_mm import sweep
from drake_mm.description.paths import bundled_robot_path
from drake_mm.sweep.spec import SweepError, load_sweep
from drake_mm.sweep.runs import iter_runs
from drake_mm.sweep.runner import run_sweep


def cli(*args, timeout=120):
    return subprocess.run([sys.executable, "-m", "drake_mm.cli", "sweep", *args], capture_output=True, text=True,
                          timeout=timeout)


def _write(tmp_path, text, name="sweep.yaml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def _one_line_exit_2(result, *needles):
    assert result.returncode == 2, result.stderr
    assert result.stderr.count("\n") == 1 and "Traceback" not in result.stderr, result.stderr
    for needle in needles:
        assert needle in result.stderr, result.stderr


@pytest.mark.parametrize("text, needle", [
    ("scenario: paper_5dof\ngrid:\n" + "".join(f"  initial_positions[{i % 5}]: [0, 1, 2, 3, 4, 5, 6, 7]\n"
                                                   for i in range(1)) +
     "".join(f"  controller.K{k}[{i}]: [1, 2, 3, 4, 5, 6, 7, 8]\n" for k in (0, 1) for i in range(3)) +
     "".join(f"  model_mismatch.mass_scale[{i}]: [1, 2, 3, 4, 5, 6, 7, 8]\n" for i in range(3)), "gives 1.074e+09 runs"),
    ("scenario: paper_5dof\nsamples: 1000000000\nrandom:\n  initial_positions[3]: {uniform: [0, 1]}\n",
     "gives 1e+09 runs"),
])
def test_huge_sweeps_are_refused_before_expansion(tmp_path, text, needle):
    start = time.perf_counter()
    result = cli(str(_write(tmp_path, text)), "--out", str(tmp_path / "out"))
    _one_line_exit_2(result, needle, "--max-runs")
    assert time.perf_counter() - start < 20
    assert not (tmp_path / "out" / "results.csv").exists()


def test_alias_bombs_in_seed_or_grid_are_refused(tmp_path):
    bomb = "[&a [1,1,1,1,1,1,1,1,1,1], &b [*a,*a,*a,*a,*a,*a,*a,*a,*a,*a], &c [*b,*b,*b,*b,*b,*b,*b,*b,*b,*b], " \
           "&d [*c,*c,*c,*c,*c,*c,*c,*c,*c,*c], &e [*d,*d,*d,*d,*d,*d,*d,*d,*d,*d], &f [*e,*e,*e,*e,*e,*e,*e,*e,*e,*e]]"
    for text in (f"scenario: paper_5dof\nseed: {bomb}\ngrid: {{duration: [1.0]}}\n",
                 f"scenario: paper_5dof\ngrid: {{controller.K0: {bomb}}}\n"):
        with pytest.raises(SweepError, match="anchors and aliases"):
            load_sweep("bomb.yaml", text=text)


def test_the_run_limit_can_be_raised_and_runs_are_generated_lazily(tmp_path):
    spec = load_sweep("s", text="{scenario: paper_5dof, scenario_text: '{duration: 0.1}', "
                                "grid: {duration: [0.1, 0.2, 0.3]}}")
    with pytest.raises(SweepError, match="gives 3 runs"):
        run_sweep(spec, tmp_path / "a", plots=False, quiet=True, max_runs=2)
    assert len(run_sweep(spec, tmp_path / "b", plots=False, quiet=True, max_runs=3)["run_id"]) == 3
    huge = load_sweep("s", text="{scenario: paper_5dof, samples: 1000000000, random: {duration: {uniform: [1, 2]}}}")
    start = time.perf_counter()
    runs = iter_runs(huge)
    first = [next(runs) for _ in range(3)]   # a generator: nothing beyond what is asked for
    assert [r.index for r in first] == [0, 1, 2] and time.perf_counter() - start < 5


def test_bad_dask_addresses_and_deeply_nested_specs_are_one_line(tmp_path):
    path = _write(tmp_path, "scenario: paper_5dof\ngrid: {duration: [0.1]}\n")
    _one_line_exit_2(cli(str(path), "--out", str(tmp_path / "g"), "--dask", "garbage://x"), "--dask", "scheme")
    start = time.perf_counter()
    _one_line_exit_2(cli(str(path), "--out", str(tmp_path / "t"), "--dask", "tcp://127.0.0.1:1"),
                     "--dask", "cannot reach a Dask scheduler")
    assert time.perf_counter() - start < 25
    deep = _write(tmp_path, "scenario: paper_5dof\ngrid: {duration: " + "[" * 20000 + "]" * 20000 + "}\n", "deep.yaml")
    _one_line_exit_2(cli(str(deep), "--out", str(tmp_path / "d")), "nested too deeply")


@pytest.mark.parametrize("text, needle", [
    ("scenario: paper_5dof\nscenario_text: '{duration: -1.0}'\ngrid:\n  controller.K0[0]: [4.0]\n",
     "scenario: 'paper_5dof' is not a valid scenario"),
    ("scenario: paper_5dof\ngrid: {controller.K9: [4.0, 8.0]}\n", "grid.controller.K9"),
    ("scenario: paper_5dof\ngrid:\n  initial_positions[9]: [0.1]\n", "index out of range"),
    ("scenario: paper_5dof\nrandom:\n  controller.K0[7]: {uniform: [1, 2]}\n", "random.controller.K0[7]"),
])
def test_a_bad_base_path_or_index_exits_2_before_any_run(tmp_path, text, needle):
    out = tmp_path / "out"
    _one_line_exit_2(cli(str(_write(tmp_path, text)), "--out", str(out)), needle)
    assert not (out / "results.csv").exists()


SMALL = "scenario: base.yaml\ngrid:\n  controller.K0[0]: [4.0, 16.0]\n"


def test_rows_are_keyed_by_content_and_a_changed_sweep_is_refused(tmp_path):
    base = tmp_path / "base.yaml"
    base.write_text("robot: paper_5dof\nduration: 0.2\nreference: {goal: [0.5, 0.2, 0.3]}\n")
    path = _write(tmp_path, SMALL)
    ids = [r.run_id for r in iter_runs(load_sweep(path))]
    base.write_text("robot: paper_5dof\nduration: 0.3\nreference: {goal: [0.5, 0.2, 0.3]}\n")      # "after a fix" of the base scenario
    fixed = [r.run_id for r in iter_runs(load_sweep(path))]
    assert len(set(ids)) == 2 and not set(ids) & set(fixed)
    out = tmp_path / "out"
    assert len(run_sweep(load_sweep(path), out, plots=False, quiet=True)["run_id"]) == 2
    base.write_text("robot: paper_5dof\nduration: 0.2\nreference: {goal: [0.5, 0.2, 0.3]}\n")
    _write(tmp_path, SMALL.replace("16.0", "8.0"))              # other values into the same --out
    with pytest.raises(SweepError, match="holds rows of another sweep"):
        run_sweep(load_sweep(path), out, plots=False, quiet=True)
    _write(tmp_path, SMALL)   # the values that ran, over a changed base
    with pytest.raises(SweepError, match="holds rows of another sweep"):
        run_sweep(load_sweep(path), out, plots=False, quiet=True)
    base.write_text("robot: paper_5dof\nduration: 0.3\nreference: {goal: [0.5, 0.2, 0.3]}\n")
    assert run_sweep(load_sweep(path), out, plots=False, quiet=True)["run_id"].tolist() == fixed   # resumes
    (tmp_path / "robot.yaml").write_bytes(bundled_robot_path("paper_5dof").read_bytes() + b"# edited\n")
    base.write_text(f"robot: {tmp_path / 'robot.yaml'}\nduration: 0.3\nreference: {{goal: [0.5, 0.2, 0.3]}}\n")
    with pytest.raises(SweepError, match="holds rows of another sweep"):
        run_sweep(load_sweep(path), out, plots=False, quiet=True)
    assert len(sweep.read_rows(out / "results.csv")) == 2       # untouched


def test_sweep_values_read_as_yaml_1_2_and_one_number_fills_a_list_field(tmp_path):
    spec = load_sweep("s", text="{scenario: paper_5dof, grid: {controller.damped_least_squares.threshold: [1e-6],"
                                " controller.K0: [4, 16]}}")
    assert spec.grid["controller.damped_least_squares.threshold"] == [1e-6]
    runs = list(iter_runs(spec))
    assert [sweep.scenario_for(r).controller.K0 for r in runs] == [[4, 4, 4], [16, 16, 16]]
    assert sweep.scenario_for(runs[0]).controller.damped_least_squares.threshold == 1e-6


def test_result_columns_have_real_types(tmp_path):
    pytest.importorskip("pyarrow")
    import pyarrow.parquet as pq
    spec = load_sweep("s", text="scenario: paper_5dof\nscenario_text: '{duration: 0.2}'\ngrid:\n"
                                "  controller.K1[0]: [8.0, -1.0]\n  model_mismatch.mass_scale[0]: [1.0, 2.0]\n")
    run_sweep(spec, tmp_path, plots=False, quiet=True)
    npz = np.load(tmp_path / "results.npz")
    assert npz["index"].dtype == np.int64 and npz["seed"].dtype == np.int64 and npz["steps"].dtype == np.int64
    assert npz["failure_time_s"].dtype == np.float64 and np.all(np.isnan(npz["failure_time_s"]))
    assert npz["model_mismatch"].dtype == bool and npz["model_mismatch"].tolist() == [False, True, False, False]   # unit scales: no mismatch
    assert npz["model_mismatch_fields"].dtype.kind == "U" and npz["status"].dtype.kind == "U"
    invalid = npz["status"] == "invalid"
    assert invalid.sum() == 2 and np.all(npz["steps"][invalid] == -1) and np.all(npz["steps"][~invalid] > 0)
    assert np.all(np.isnan(npz["final_task_error_norm"][invalid]))
    table = pq.read_table(tmp_path / "results.parquet")
    types = {f.name: str(f.type) for f in table.schema}
    assert types["index"] == types["steps"] == "int64" and types["failure_time_s"] == "double"
    assert types["model_mismatch"] == "bool" and types["model_mismatch_fields"] == "string"
    assert table.column("steps").null_count == 2 and table.column("model_mismatch").null_count == 2


# ---------------------------------------------------------------- signals, as subprocesses

def _descendants(pid: int) -> set[int]:
    children = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                ppid = int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
            children.setdefault(ppid, set()).add(int(entry.name))
    found, todo = set(), [pid]
    while todo:
        for child in children.get(todo.pop(), ()):
            found.add(child)
            todo.append(child)
    return found


def _alive(pids) -> set[int]:
    alive = set()
    for pid in pids:
        try:
            state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if state != "Z":
            alive.add(pid)
    return alive


LONG = "scenario: paper_5dof\nscenario_text: '{duration: 20.0}'\ngrid:\n  controller.K0[0]: [4.0, 8.0, 16.0, 32.0]\n"


def _start(path, out, workers):
    proc = subprocess.Popen([sys.executable, "-m", "drake_mm.cli", "sweep", str(path), "--out", str(out),
                             "--workers", str(workers), "--no-plots"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    text = []
    threading.Thread(target=lambda: text.extend(iter(lambda: proc.stderr.read(1), "")), daemon=True).start()
    deadline = time.time() + 120
    while "1/4 done" not in "".join(text) and time.time() < deadline and proc.poll() is None:
        time.sleep(0.05)
    assert "1/4 done" in "".join(text), "".join(text)
    return proc, text


@pytest.mark.parametrize("workers, sig", [(1, signal.SIGINT), (2, signal.SIGINT), (2, signal.SIGTERM)])
def test_a_signal_stops_the_sweep_promptly_ends_workers_and_resume_retries(tmp_path, workers, sig):
    path, out = _write(tmp_path, LONG), tmp_path / "out"
    proc, text = _start(path, out, workers)
    family = _descendants(proc.pid)
    start = time.perf_counter()
    proc.send_signal(sig)
    proc.wait(timeout=30)
    elapsed = time.perf_counter() - start
    time.sleep(0.5)
    stderr = "".join(text)
    assert proc.returncode == 1 and "Traceback" not in stderr, stderr
    assert "rerun the same command to resume" in stderr
    assert elapsed < 5.0, elapsed                       # not after the remaining runs
    assert not _alive(family), "orphan worker processes"
    rows = sweep.read_rows(out / "results.csv")
    assert 1 <= len(rows) < 4 and all(r["status"] == "ok" for r in rows)
    done = {r["run_id"] for r in rows}
    last = list(iter_runs(load_sweep(path)))[3]
    if workers == 1 and last.run_id not in done:
        # An interrupted row (as older versions wrote them, whole) is retried too, without a word.
        columns = (out / "results.csv").read_text().splitlines()[0].count(",") + 1
        with open(out / "results.csv", "a") as f:
            f.write(",".join([last.run_id, "3", "0", "0", "32.0", "interrupted"] + [""] * (columns - 6)) + "\n")
    result = subprocess.run([sys.executable, "-m", "drake_mm.cli", "sweep", str(path), "--out", str(out),
                             "--no-plots", "--workers", "2"], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0 and "dropped" not in result.stderr, result.stderr
    table = sweep.load_table(out)
    assert len(table["run_id"]) == 4 and set(table["status"]) == {"ok"} and done <= set(table["run_id"])


@pytest.mark.parametrize("text, needle", [
    ("scenario: paper_5dof\nrandom: {duration: {normal: [0.1, -1]}}\n", "std >= 0"),
    ("scenario: paper_5dof\nrandom: {duration: {uniform: [2, 1]}}\n", "low <= high"),
    ("scenario: paper_5dof\nseed: 100000000000000000000000000\nrandom: {duration: {uniform: [1, 2]}}\n", "2**63"),
    ("scenario: !foo paper_5dof\ngrid: {duration: [1]}\n", "tag !foo"),
    ("scenario: paper_5dof\nscenario: paper_5dof\ngrid: {duration: [1]}\n", "given twice"),
    ("scenario: paper_5dof\nsed: 3\ngrid: {duration: [1]}\n", "sed: unknown field; expected one of"),
    ("scenario: paper_5dof\nseed: three\ngrid: {duration: [1]}\n", "seed: is 'three'; expected an integer"),
    ("scenario: paper_5dof\nsamples: 2.5\nrandom: {duration: {uniform: [1, 2]}}\n", "samples: is 2.5"),
    ("scenario: [paper_5dof]\ngrid: {duration: [1]}\n", "scenario: is ['paper_5dof']; expected a string"),
    ("scenario: paper_5dof\nrandom: {duration: {uniform: [a, 2]}}\n", r"random.duration.uniform[0]: is 'a'"),
    ("scenario: paper_5dof\nrandom: {duration: {uniform: [1, 2], normal: [0, 1]}}\n", "expected {uniform"),
    ("scenario: paper_5dof\nrandom: {duration: {uniform: [1, 2, 3]}}\n", "expected two finite numbers"),
    ("scenario: paper_5dof\nrandom: [duration]\n", "random: is ['duration']; expected a mapping"),
    ("scenario: paper_5dof\ngrid: {duration: 1.0}\n", "grid.duration: expected a non-empty list"),
    ("grid: {duration: [1]}\n", "scenario: missing"),
])
def test_odd_sweep_files_are_one_line(tmp_path, text, needle):
    with pytest.raises(SweepError, match=re.escape(needle)):
        load_sweep(_write(tmp_path, text))

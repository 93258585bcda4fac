"""`drake-mm plot` reads run directories a user may have edited, and writes into one: it holds the
directory's lock like simulate, and a malformed log.npz or summary.json is one line naming the file
and the array, checked from the .npy headers before anything is decompressed."""

import io
import json
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

import drake_mm
from drake_mm.cli.app import main
from drake_mm.io.atomic_io import OutputDir
from drake_mm.io.errors import InputError
from drake_mm.viz.plot_data import load_run

N = 50


def _log(**changes) -> dict:
    """The arrays of a small log.npz as drake_mm/sim/log.py writes them (a paper-like run of N samples)."""
    t = np.linspace(0.0, 1.0, N)
    log = {"t": t, "q": np.outer(t, np.arange(5.0)), "v": np.ones((N, 5)), "eta": np.ones((N, 4)),
           "tau": np.ones((N, 4)), "r": np.ones((N, 3)), "r_des": np.ones((N, 3)), "task_error": np.zeros((N, 3)),
           "constraint_residual": np.zeros((N, 1)),
           "q_names": np.array(["d1", "d2", "theta3", "theta4", "theta5"]),
           "eta_names": np.array(["v", "theta3_dot", "theta4_dot", "theta5_dot"]),
           "task_names": np.array(["x_e", "y_e", "psi_e"]), "task_error_names": np.array(["x_e", "y_e", "psi_e"]),
           "q_units": np.array(["m", "m", "rad", "rad", "rad"]), "eta_units": np.array(["m/s", "rad/s", "rad/s",
                                                                                         "rad/s"]),
           "tau_units": np.array(["N", "N·m", "N·m", "N·m"]), "task_units": np.array(["m", "m", "rad"])}
    log.update(changes)
    return {k: v for k, v in log.items() if v is not None}


def _run_dir(tmp_path, name="run", summary=None, **changes) -> Path:
    d = tmp_path / name
    d.mkdir()
    np.savez_compressed(d / "log.npz", **_log(**changes))
    if summary is not None:
        (d / "summary.json").write_text(summary)
    return d


def test_a_well_formed_log_loads_and_plots(tmp_path, capsys):
    d = _run_dir(tmp_path, summary=json.dumps({"status": "ok", "robot": "paper_5dof"}))
    run = load_run(d)
    assert run.log["q"].shape == (N, 5) and run.summary["status"] == "ok"
    assert main(["plot", str(d)]) == 0
    assert (d / "overview.png").exists() and (d / "posture_error.png").exists()


@pytest.mark.parametrize("changes, field, said", [
    ({"q": np.ones(N)}, "q", r"has shape \(50,\); expected 50 rows"),
    ({"q": np.ones((N - 10, 5))}, "q", r"has shape \(40, 5\); expected 50 rows"),
    ({"q": np.ones((N, 5), complex)}, "q", "has dtype complex128; expected real numbers"),
    ({"t": np.array(1.0)}, "t", r"has shape \(\) of float64; expected a 1-D array"),
    ({"t": np.zeros(0)}, "t", r"has shape \(0,\)"),
    ({"task_units": np.array(["m", "m"])}, "task_units", r"has shape \(2,\) of <U1; expected 3 strings, one per "
                                                         "column of task_error"),
    ({"q_names": np.arange(5.0)}, "q_names", "has shape \\(5,\\) of float64; expected 5 strings"),
    ({"wheel_speeds": np.ones((3, 2))}, "wheel_speeds", r"has shape \(3, 2\); expected 50 rows"),
    ({"tau": None}, "tau", "missing"),
])
def test_a_malformed_log_is_one_line_naming_the_array(tmp_path, changes, field, said):
    d = _run_dir(tmp_path, **changes)
    with pytest.raises(InputError, match=f"log.npz: {field}: {said}") as info:
        load_run(d)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("text, said", [
    ("[1, 2, 3]", "is a JSON list; expected the JSON object"),
    ("[" * 100_000 + "]" * 100_000, "is nested too deeply"),
    ('{"status": ', "is not valid JSON"),
    (b"\xff\xfe{}", "is not valid JSON"),
    ("{}" + " " * (2 * 2 ** 20), "is 2.0 MB; expected a run summary (summary.json) of at most 1.0 MB"),
])
def test_a_malformed_summary_is_one_line(tmp_path, capsys, text, said):
    d = _run_dir(tmp_path)
    (d / "summary.json").write_bytes(text if isinstance(text, bytes) else text.encode())
    assert main(["plot", str(d)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "summary.json: " in err and said in err, err


def test_a_log_that_is_not_a_zip_is_not_called_pickled(tmp_path, capsys):
    d = tmp_path / "run"
    d.mkdir()
    (d / "log.npz").write_bytes(b"\x80\x04this was never a zip archive")
    assert main(["plot", str(d)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "is not a .npz archive (a zip of .npy arrays)" in err and "pickle" not in err


def test_a_log_holding_python_objects_is_refused_by_its_header(tmp_path):
    d = tmp_path / "run"
    d.mkdir()
    np.savez(d / "log.npz", **_log(q=np.array([[object()] * 5] * N, dtype=object)))
    with pytest.raises(InputError, match=r"log.npz: q: holds Python objects \(dtype object"):
        load_run(d)


def _npy_header(shape, descr="<f8") -> bytes:
    f = io.BytesIO()
    np.lib.format.write_array_header_1_0(f, {"descr": descr, "fortran_order": False, "shape": shape})
    return f.getvalue()


def test_a_header_promising_more_than_its_member_holds_allocates_nothing(tmp_path):
    """np.load allocated what a header said (25M rows: 1 GB for q alone) before finding the data short."""
    d = tmp_path / "run"
    d.mkdir()
    with zipfile.ZipFile(d / "log.npz", "w", zipfile.ZIP_DEFLATED) as z:
        for key, value in _log().items():
            if key == "q":
                z.writestr("q.npy", _npy_header((25_000_000, 5)) + b"\0" * 800)
            else:
                buffer = io.BytesIO()
                np.lib.format.write_array(buffer, value, allow_pickle=False)
                z.writestr(f"{key}.npy", buffer.getvalue())
    good = _run_dir(tmp_path, "good")
    # The growth of the peak RSS over a good log's load (which imports and compiles whatever loading needs,
    # so a machine whose kernel cache is cold measures the same): 1 GB for q alone before.
    code = ("import resource, sys; from drake_mm.viz.plot_data import load_run\n"
            "load_run(sys.argv[2]); before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss\n"
            "try:\n    load_run(sys.argv[1])\nexcept ValueError as e:\n    print(e)\n"
            "print((resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before) // 1024)")
    out = subprocess.run([sys.executable, "-c", code, str(d), str(good)], capture_output=True, text=True,
                         timeout=300, env={"PYTHONPATH": str(Path(drake_mm.__file__).parents[1]), "PATH": "/usr/bin:/bin"})
    message, growth_mb = out.stdout.strip().splitlines()
    assert "log.npz: q: says shape (25000000, 5) of float64 (1000000000 bytes) but holds 800 bytes" in message
    assert int(growth_mb) < 100, growth_mb


def test_arrays_beyond_the_log_cap_are_refused_before_they_are_decompressed(tmp_path, monkeypatch):
    """A 7 MB log.npz of 25M-row arrays decompressed to GBs; here the cap is lowered instead of the GBs made."""
    rows = 200_000
    d = _run_dir(tmp_path, t=np.zeros(rows), **{k: np.zeros((rows, w)) for k, w in
                                                 (("q", 5), ("v", 5), ("eta", 4), ("tau", 4), ("r", 3), ("r_des", 3),
                                                  ("task_error", 3), ("constraint_residual", 1))})
    assert (d / "log.npz").stat().st_size < 1 * 2 ** 20
    monkeypatch.setenv("DRAKE_MM_MAX_LOG_MB", "16")
    with pytest.raises(InputError, match=r"log.npz: decompresses to 44.3 MB; expected a run log .* of at most 16.0 MB \(set DRAKE_MM_MAX_LOG_MB"):
        load_run(d)
    monkeypatch.setenv("DRAKE_MM_MAX_LOG_MB", "64")
    assert load_run(d).log["q"].shape == (rows, 5)


def test_plot_refuses_a_directory_another_run_holds(tmp_path, capsys):
    """A plot during a running simulate drew the old log into the run's directory (and the new summary
    listed those plots as its own): the directory's lock is held by the run, so the plot is refused."""
    d = _run_dir(tmp_path)
    with OutputDir(d):   # what simulate holds while it runs
        assert main(["plot", str(d)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "is in use by another drake-mm run" in err
        assert not (d / "overview.png").exists()
    assert main(["plot", str(d)]) == 0   # released: the plot runs
    assert (d / "overview.png").exists()


def test_plot_holds_the_lock_of_the_directory_it_writes(tmp_path, capsys, monkeypatch):
    """While plot writes, a simulate into the same directory is refused (the lock, taken before the log is read)."""
    from drake_mm.viz import plots
    d = _run_dir(tmp_path)
    seen = []
    real = plots.write_plots

    def write_plots(target, runs, *args, **kwargs):
        with pytest.raises(InputError, match="is in use by another drake-mm run"):
            OutputDir(target).acquire()
        seen.append(target)
        return real(target, runs, *args, **kwargs)
    monkeypatch.setattr(plots, "write_plots", write_plots)
    assert main(["plot", str(d)]) == 0 and seen == [d]


def test_a_compare_directory_is_not_left_behind_when_a_run_cannot_be_read(tmp_path, capsys):
    a = _run_dir(tmp_path, "a")
    b = _run_dir(tmp_path, "b", q=np.ones(N))
    assert main(["plot", str(a), str(b)]) == 2
    assert not (tmp_path / "compare_a_b").exists()
    assert "b/log.npz: q: has shape (50,)" in capsys.readouterr().err

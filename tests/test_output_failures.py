"""When results cannot be written (a full disk, `ulimit -f`), the terminal says which file could not be
written and what was kept, never "results in D/ ... open replay.html" for files that are not there;
and what a user typed as a path (newlines, escape bytes) is never printed raw to the terminal."""

import json
import os
import resource
import subprocess
import sys
from pathlib import Path

import numpy as np

import drake_mm
from drake_mm.cli.app import main

ENV = dict(os.environ, PYTHONPATH=str(Path(drake_mm.__file__).parents[1]), MPLBACKEND="Agg")


def _limited(max_bytes: int):
    """A preexec_fn: every file this process writes stops at `max_bytes` (EFBIG, as a full disk's ENOSPC)."""
    return lambda: resource.setrlimit(resource.RLIMIT_FSIZE, (max_bytes, max_bytes))


def _simulate(out: Path, max_bytes: int) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "drake_mm.cli", "simulate", "paper_5dof", "--out", str(out),
                           "--no-replay", "--scenario_text", "{duration: 0.5}"], env=ENV, capture_output=True,
                          text=True, timeout=300, preexec_fn=_limited(max_bytes))


def test_a_run_whose_files_do_not_all_fit_says_which_failed_and_what_was_kept(tmp_path):
    out = tmp_path / "run"
    result = _simulate(out, 12_000)   # summary.json (~3 kB) fits; log.npz and most plots do not
    last = result.stderr.strip().splitlines()[-1]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "failed" and summary["output_errors"], summary
    assert "results in" not in last and "open file://" not in last, last
    failed = [e.split(":", 1)[0] for e in summary["output_errors"]]
    assert "log.npz" in failed
    assert last.startswith(f"drake-mm: could not write {', '.join(failed)} in {out}/ (File too large); kept "), last
    kept = last.split("; kept ", 1)[1].split(", ")
    assert "summary.json" in kept and kept == summary["files"]
    assert all((out / name).is_file() for name in kept) and not any((out / name).exists() for name in failed)
    assert not list(out.glob(".*.tmp"))


def test_a_summary_that_cannot_be_written_is_named_and_said_unlisted(tmp_path):
    out = tmp_path / "run"
    result = _simulate(out, 1000)
    assert result.returncode == 1
    last = result.stderr.strip().splitlines()[-1]
    assert last == (f"drake-mm: error: [Errno 27] {out / 'summary.json'} could not be written (File too large); the "
                    f"run's other files may be in {out}/, but no summary lists them"), last
    assert not (out / "summary.json").exists()


def test_a_failed_atomic_write_names_its_file(tmp_path):
    code = ("import sys; from drake_mm.io.atomic_io import write_bytes\n"
            "try:\n    write_bytes(sys.argv[1], b'0' * 100_000)\nexcept OSError as e:\n    print(e)")
    target = tmp_path / "big.bin"
    out = subprocess.run([sys.executable, "-c", code, str(target)], env=ENV, capture_output=True, text=True,
                         timeout=60, preexec_fn=_limited(10_000))
    assert out.stdout.strip() == f"[Errno 27] File too large: '{target}'"
    assert not target.exists() and not list(tmp_path.iterdir())


def test_control_characters_of_a_path_are_escaped_on_the_terminal(tmp_path, capsys):
    d = tmp_path / "run\n\x1b[2Jgone"
    d.mkdir()
    t = np.linspace(0, 1, 5)
    np.savez(d / "log.npz", t=t, **{k: np.ones((5, 3)) for k in ("q", "eta", "tau", "r", "r_des", "task_error")})
    assert main(["plot", str(d)]) == 0
    err = capsys.readouterr().err
    assert "\x1b" not in err and err.count("\n") == 1
    assert "run\\n\\x1b[2Jgone/" in err
    assert main(["plot", str(tmp_path / "no\x1b[31mlog")]) == 2
    err = capsys.readouterr().err
    assert "\x1b" not in err and "no\\x1b[31mlog" in err

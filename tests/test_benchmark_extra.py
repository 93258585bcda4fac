"""The benchmarks stay outside the product: drake_mm's modules never import them, and
`drake-mm bench` without the `bench` extra says what to install (this file needs no extra)."""

import sys
from pathlib import Path

import pytest
from conftest import imported_modules

import drake_mm
from drake_mm.cli.app import BENCH_EXTRA, main

PACKAGE = Path(drake_mm.__file__).parent
# The commands that run a benchmark, each importing it inside the command's function.
BENCH_COMMANDS = {"cli/app.py", "cli/sweep.py"}


def test_only_the_bench_commands_import_the_benchmarks():
    importers = {path.relative_to(PACKAGE).as_posix() for path in PACKAGE.rglob("*.py")
                 if any(m.split(".")[:2] == ["drake_mm", "benchmarks"] or m.split(".")[0] in ("pinocchio", "scipy")
                        for m in imported_modules(path))}
    assert importers <= BENCH_COMMANDS, importers - BENCH_COMMANDS


@pytest.mark.parametrize("missing", ["pinocchio", "scipy"])
def test_bench_without_the_extra_is_one_line_and_exit_2(missing, monkeypatch, capsys, tmp_path):
    monkeypatch.setitem(sys.modules, missing, None)   # as if not installed: find_spec gives None
    assert main(["bench", "--quick", "--json", str(tmp_path / "bench.json")]) == 2
    captured = capsys.readouterr()
    assert captured.err == BENCH_EXTRA + "\n" and captured.out == ""
    assert not (tmp_path / "bench.json").exists()


def test_bench_without_the_benchmarks_installed_says_how(monkeypatch, capsys, tmp_path):
    """A checkout on PYTHONPATH alone (no editable install) reaches drake_mm/ but not benchmarks/."""
    pytest.importorskip("pinocchio")   # else the missing extra is what it says
    pytest.importorskip("scipy")
    monkeypatch.setitem(sys.modules, "drake_mm.benchmarks", None)   # as if not installed
    assert main(["bench", "--quick", "--json", str(tmp_path / "bench.json")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "drake_mm.benchmarks is not installed" in err and "setup.sh" in err

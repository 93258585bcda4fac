"""The same scenario run twice gives the same results, bit for bit (wall-clock fields aside)."""

import json
import subprocess
import sys
import zipfile

import numpy as np
import pytest

from drake_mm.cli.app import main

WALL_CLOCK = {"wall_time_s", "realtime_factor"}
TEXT = "{{duration: 1.0, formulation: {formulation}}}"


def _run(out, formulation, in_process=True):
    argv = ["simulate", "paper_5dof", "--scenario_text", TEXT.format(formulation=formulation), "--out", str(out),
            "--no-meshcat", "--no-replay"]
    if in_process:
        assert main(argv) == 0
    else:
        result = subprocess.run([sys.executable, "-m", "drake_mm.cli", *argv], capture_output=True, text=True)
        assert result.returncode == 0, result.stderr


def _assert_same(a, b):
    sa, sb = (json.loads((d / "summary.json").read_text()) for d in (a, b))
    assert sa.keys() == sb.keys()
    assert WALL_CLOCK <= sa.keys()
    differing = {k: (sa[k], sb[k]) for k in sa if k not in WALL_CLOCK and sa[k] != sb[k]}
    assert not differing, differing
    assert sa["status"] == "ok" and sa["steps"] > 0
    with np.load(a / "log.npz") as la, np.load(b / "log.npz") as lb:
        assert la.files == lb.files and len(la.files) >= 9
        for key in la.files:
            x, y = la[key], lb[key]
            assert x.dtype == y.dtype and x.shape == y.shape, key
            assert x.tobytes() == y.tobytes(), key   # bit for bit (also tells -0.0 from 0.0, NaN payloads)
            assert np.array_equal(x, y), key
    # np.savez_compressed writes every member with the fixed zip date 1980-01-01 and the same zlib
    # settings, so equal arrays give an identical file.
    with zipfile.ZipFile(a / "log.npz") as za, zipfile.ZipFile(b / "log.npz") as zb:
        assert [(i.filename, i.date_time, i.CRC) for i in za.infolist()] == \
            [(i.filename, i.date_time, i.CRC) for i in zb.infolist()]
        for name in za.namelist():
            assert za.read(name) == zb.read(name), name
    assert (a / "log.npz").read_bytes() == (b / "log.npz").read_bytes()


@pytest.fixture(scope="module")
def first_runs(tmp_path_factory):
    """{formulation: the output directory of its first run in this process}, which both tests compare with."""
    runs = {}

    def run(formulation):
        if formulation not in runs:
            runs[formulation] = tmp_path_factory.mktemp(f"first_{formulation}")
            _run(runs[formulation], formulation)
        return runs[formulation]
    return run


@pytest.mark.parametrize("formulation", ["projection", "reduced"])
def test_two_runs_are_identical(tmp_path, formulation, first_runs):
    _run(tmp_path / "b", formulation)
    _assert_same(first_runs(formulation), tmp_path / "b")


def test_a_fresh_process_gives_the_same_results(tmp_path, first_runs):
    """No state carried inside one process (plant caches, warm starts) changes the numbers."""
    _run(tmp_path / "b", "projection", in_process=False)
    _assert_same(first_runs("projection"), tmp_path / "b")

"""results.csv edited by hand (or torn by a kill), then resumed: every row a resume cannot trust
is named in one line (row and column), dropped and run again; each run is one row; the rest
of the table is kept as it was."""

import csv
import io
import shutil

import numpy as np
import pytest

from drake_mm import sweep
from drake_mm.cli.app import main as cli_main
from drake_mm.sweep.runner import run_sweep
from drake_mm.sweep.spec import load_sweep
from drake_mm.sweep import table as sweep_table

SPEC = "scenario: paper_5dof\nscenario_text: '{duration: 0.1}'\ngrid:\n  controller.K0[0]: [4.0, 8.0, 16.0]\n"


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    """A finished 3-run sweep, copied for each test to edit."""
    root = tmp_path_factory.mktemp("swept")
    (root / "sweep.yaml").write_text(SPEC)
    run_sweep(load_sweep(root / "sweep.yaml"), root / "out", plots=False, quiet=True)
    return root


@pytest.fixture
def out(swept, tmp_path):
    shutil.copytree(swept / "out", tmp_path / "out")
    shutil.copy(swept / "sweep.yaml", tmp_path / "sweep.yaml")
    return tmp_path / "out"


def _edit(out, row, column, value):
    """results.csv with one field of data row `row` (1-based) set to `value` (text, or bytes as they are)."""
    path = out / "results.csv"
    with open(path, newline="") as f:
        records = list(csv.reader(f))
    records[row][records[0].index(column)] = "\x00MARK\x00" if isinstance(value, bytes) else value
    text = io.StringIO(newline="")
    csv.writer(text).writerows(records)
    data = text.getvalue().encode()
    path.write_bytes(data.replace(b"\x00MARK\x00", value) if isinstance(value, bytes) else data)


def _resume(out):
    """Resumes the sweep; returns (its table, the lines it said, how many runs it ran)."""
    said, ran = io.StringIO(), []
    table = run_sweep(load_sweep(out.parent / "sweep.yaml"), out, plots=False, stream=said, finish_times=ran)
    return table, [line for line in said.getvalue().splitlines() if line and "done (" not in line], len(ran)


@pytest.mark.parametrize("row, column, value, needle", [
    (2, "index", "two", "row 2 (line 3), column index: is 'two'; expected an integer >= 0"),
    (1, "steps", "many", "row 1 (line 2), column steps: is 'many'; expected an integer >= 0 or empty"),
    (3, "reason", b"\xe9t\xe9", "row 3 (line 4), column reason: has the byte 0xe9, which is not UTF-8"),
    (2, "model_mismatch", "maybe", "row 2 (line 3), column model_mismatch: is 'maybe'; expected True, False or empty"),
    (1, "reason", "x" * 200_000, "row 1 (line 2), column reason: is 200000 characters long; expected at most"),
    (3, "final_task_error_norm", "-1e999", "column final_task_error_norm: is '-1e999'; expected a finite number"),
    (1, "peak_task_error_norm", "nan", "column peak_task_error_norm: is 'nan'; expected a finite number"),
    (2, "status", "done", "row 2 (line 3), column status: is 'done'; expected one of ['ok', "),
    (3, "sample", "-1", "row 3 (line 4), column sample: is '-1'; expected an integer >= 0"),
    (2, "index", "7", "row 2 (line 3), column index: is '7'; expected '1', its run's"),        # well formed, not its run's
    (1, "controller.K0[0]", "4.5", "row 1 (line 2), column controller.K0[0]: is '4.5'; expected '4.0', its run's"),
])
def test_a_malformed_row_is_named_by_row_and_column_and_run_again(out, row, column, value, needle):
    before = sweep.load_table(out)
    _edit(out, row, column, value)
    table, said, ran = _resume(out)
    assert len(said) == 1 and needle in said[0] and said[0].endswith("dropped, its run runs again"), said
    assert ran == 1
    assert table["index"].tolist() == [0, 1, 2] and set(table["status"]) == {"ok"}
    for key in ("run_id", "steps", "model_mismatch", "final_task_error_norm"):
        assert before[key].tolist() == table[key].tolist(), key   # the run again gives the row the run gives
    assert np.load(out / "results.npz")["index"].tolist() == [0, 1, 2]
    assert sweep.read_rows(out / "results.csv") and _resume(out)[1:] == ([], 0)   # trusted from now on


def test_a_repeated_row_is_one_row_and_said_once(out, capsys):
    path = out / "results.csv"
    lines = path.read_bytes().splitlines(keepends=True)
    path.write_bytes(b"".join(lines + [lines[1]]))   # row 1 pasted again at the end
    assert cli_main(["sweep", str(out.parent / "sweep.yaml"), "--out", str(out), "--no-plots"]) == 0
    captured = capsys.readouterr()
    said = [line for line in captured.err.splitlines() if line and "done (" not in line]
    assert said == ["sweep: results.csv row 4 (line 5): repeats row 1's run_id "
                    f"{sweep.read_rows(path)[0]['run_id']}; dropped (row 1 is kept)"], captured.err
    assert "sweep: 3 rows in" in captured.out
    assert len(sweep.load_table(out)["run_id"]) == 3 and len(path.read_bytes().splitlines()) == 4


def test_a_row_torn_at_its_line_break_is_not_trusted(out):
    """A kill during an append leaves a row without its line break; it may even have all its fields
    (here every one, the last ones empty), and it is still run again rather than trusted."""
    path = out / "results.csv"
    data = path.read_bytes()
    assert data.endswith(b",,,\r\n")   # a paper_5dof row ends on the three slip columns, empty
    path.write_bytes(data[:-2])
    table, said, ran = _resume(out)
    assert said == ["sweep: results.csv row 3 (line 4): was cut short (an interrupted write); dropped, its run "
                    "runs again"] and ran == 1
    assert table["index"].tolist() == [0, 1, 2] and path.read_bytes().endswith(b"\r\n")


def test_a_long_reason_is_cut_when_written_so_the_table_stays_readable(tmp_path):
    """The one field of unbounded length is a run's reason (an exception's message): cut to
    REASON_CHARS, its head and its tail (where the traceback is) kept."""
    table = sweep_table.Table(tmp_path / "results.csv", sweep_table.columns_for(load_sweep("s", text=SPEC)))
    reason = "ValueError: " + "y" * 300_000 + " (traceback in tracebacks/0123456789abcdef.txt)"
    table.append({"run_id": "0123456789abcdef", "index": 0, "sample": 0, "seed": 0, "status": "error",
                  "reason": reason})
    table.close()
    (row,) = sweep.read_rows(tmp_path / "results.csv")
    assert len(row["reason"]) <= sweep_table.REASON_CHARS and row["reason"].startswith("ValueError: yyy")
    assert row["reason"].endswith("(traceback in tracebacks/0123456789abcdef.txt)")


def test_a_table_beyond_its_cap_is_one_line_before_it_is_read(out, monkeypatch):
    monkeypatch.setenv("DRAKE_MM_MAX_SWEEP_TABLE_MB", "0.0001")   # 100 bytes: the table is larger
    with pytest.raises(Exception) as caught:
        sweep_table.read_table(out / "results.csv")
    message = str(caught.value)
    assert "results.csv" in message and "DRAKE_MM_MAX_SWEEP_TABLE_MB" in message and "\n" not in message


def test_a_row_that_cannot_be_appended_names_the_table_and_what_is_kept(tmp_path):
    """A full disk (here `ulimit -f`) while a row is appended: the table is named, the rows before kept."""
    import subprocess
    import sys
    code = ("import resource, sys\nfrom pathlib import Path\nfrom drake_mm.sweep.table import Table\n"
            "t = Table(Path(sys.argv[1]), ['run_id', 'status', 'reason'])\n"
            "t.append({'run_id': 'a', 'status': 'ok', 'reason': ''})\n"
            "resource.setrlimit(resource.RLIMIT_FSIZE, (4096, 4096))\n"
            "t.append({'run_id': 'b', 'status': 'failed', 'reason': 'x' * 1500})\n"
            "t.append({'run_id': 'c', 'status': 'failed', 'reason': 'x' * 1500})\n"
            "t.append({'run_id': 'd', 'status': 'failed', 'reason': 'x' * 1500})\n")
    path = tmp_path / "results.csv"
    done = subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True, text=True, timeout=120)
    assert done.returncode != 0
    last = done.stderr.strip().splitlines()[-1]
    assert str(path) in last and "could not append run" in last and "rows before it are kept" in last, last
    kept = [row["run_id"] for row in csv.DictReader(io.StringIO(path.read_text()))]
    # Rows a, b, c whole; d torn at the file size limit (no line break: a resume drops it and runs it again).
    assert kept == ["a", "b", "c", "d"] and not path.read_bytes().endswith(b"\n")

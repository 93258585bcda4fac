"""The sweep's table: results.csv appended as runs finish, and typed columns at the end.

results.csv is the record a rerun resumes from: one row per run, flushed as it ends, so
an interruption loses at most a torn last line (dropped when read). At the end the rows
of this sweep are also written as results.npz (typed columns: integers, floats with NaN
for a missing number, booleans, text; a missing count is -1) and results.parquet (nulls
for missing values) when pyarrow is installed.
"""

import csv
import dataclasses
import io
import math
import os
import re
from pathlib import Path

import numpy as np

from drake_mm.io import atomic_io
from drake_mm.io.file_access import read_capped
from drake_mm.sweep.spec import SweepError, SweepSpec

SUMMARY_COLUMNS = ("final_task_error_norm", "peak_task_error_norm", "max_constraint_residual",
                   "saturation_time_s", "failure_time_s", "sim_time_s", "wall_time_s", "steps",
                   "derivative_evaluations", "model_mismatch", "model_mismatch_fields",
                   # beyond the limits (0 when held), and the QP's ticks that could not hold them all (empty: no QP)
                   "max_position_limit_violation", "max_velocity_limit_violation", "max_torque_limit_violation",
                   "qp_infeasible_ticks",
                   # formulation contact (empty otherwise): the wheels' measured slip
                   "max_lateral_slip_speed", "max_longitudinal_slip_speed", "slip_distance")
ID_COLUMNS = ("run_id", "index", "sample", "seed")
STATUS_COLUMNS = ("status", "reason", "run_wall_s")
TEXT_COLUMNS = ("run_id", "status", "reason", "model_mismatch_fields")
INT_COLUMNS = ("index", "sample", "seed", "steps", "derivative_evaluations", "qp_infeasible_ticks")
BOOL_COLUMNS = ("model_mismatch",)
# The columns of numbers (each finite, or empty where a run has none).
NUMBER_COLUMNS = ("run_wall_s",) + tuple(c for c in SUMMARY_COLUMNS if c not in TEXT_COLUMNS + INT_COLUMNS +
                                         BOOL_COLUMNS)
MISSING_INT = -1   # a count that a run does not have (an invalid row's steps) in results.npz


def columns_for(spec: SweepSpec) -> list[str]:
    return list(ID_COLUMNS) + spec.parameters + list(STATUS_COLUMNS) + list(SUMMARY_COLUMNS)


# The longest field results.csv may hold (the csv module's own limit is 128 KiB); a reason is
# cut to REASON_CHARS when written (the traceback file holds it whole), so only a hand edit is longer.
MAX_FIELD_CHARS = 100_000
REASON_CHARS = 2_000
STATUSES = ("ok", "failed", "limit_exceeded", "invalid", "error", "interrupted")
_RUN_ID = re.compile(r"[0-9a-f]{16}")
_COUNT = re.compile(r"[0-9]+")
REQUIRED = ("run_id", "index", "sample", "seed", "status")


@dataclasses.dataclass
class TableRead:
    """What results.csv holds that a resume can trust, and a line for each row it cannot."""
    header: list[str] | None
    rows: list[dict]
    notes: list[str]   # one line per row not trusted (dropped: its run runs again)
    where: dict = dataclasses.field(default_factory=dict)   # run_id -> "results.csv row N (line L)"


def read_table(csv_path: Path) -> TableRead:
    """The complete, well-formed rows of results.csv, each run once; a note for every other row.

    A row is trusted when it was written whole (the file ends on a line break: a row torn by a
    kill has none), every field is UTF-8 and at most MAX_FIELD_CHARS long, the ids are a run id
    and counts, the status is one of STATUSES and each typed column holds its type (a count, a
    finite number, True/False, or empty where a run may have none). A hand-edited row that is not
    is dropped rather than guessed at: its run runs again, which costs one run and gives the row
    the run really gives. A row repeating an earlier row's run id is dropped too (the first kept).
    """
    if not csv_path.is_file():
        return TableRead(None, [], [])
    data = read_capped(csv_path, "sweep_table")   # a table beyond its cap is one line, not gigabytes read
    # A byte that is not UTF-8 is kept as a lone surrogate, so that the row holding it is named.
    text = data.decode("utf-8", errors="surrogateescape")
    name, rows, notes, seen, placed = csv_path.name, [], [], {}, {}
    limit = csv.field_size_limit()
    csv.field_size_limit(max(limit, len(text) + 1))   # any field is read; too long ones are then named
    try:
        reader = csv.reader(io.StringIO(text, newline=""))
        header = next(reader, None)
        records = [(reader.line_num, r) for r in reader]
    except csv.Error as e:   # e.g. a NUL byte
        raise SweepError(str(csv_path), f"line {reader.line_num}", f"is not CSV ({e}); expected the table a "
                         "sweep wrote: fix that line, or use another --out") from None
    finally:
        csv.field_size_limit(limit)
    if header is None:
        return TableRead(None, [], [])
    torn = not data.endswith(b"\n")
    for number, (line, record) in enumerate(records, start=1):
        if not any(record):
            continue   # a blank line
        where = f"{name} row {number} (line {line})"
        if torn and number == len(records):
            notes.append(f"{where}: was cut short (an interrupted write); dropped, its run runs again")
            continue
        problem = _problem(header, record)
        if problem is None and record[0] in seen:
            problem = f"repeats row {seen[record[0]]}'s run_id {record[0]}; dropped (row {seen[record[0]]} is kept)"
            notes.append(f"{where}: {problem}")
            continue
        if problem is not None:
            notes.append(f"{where}{problem}; dropped, its run runs again")
            continue
        seen[record[0]] = number
        rows.append(dict(zip(header, record)))
        placed[record[0]] = where
    return TableRead(header, rows, notes, placed)


def _problem(header: list[str], record: list[str]) -> str | None:
    """', column C: is V; expected E' for the first field of `record` that is not well formed."""
    if len(record) != len(header):
        return f": has {len(record)} fields; expected {len(header)} (one per column)"
    for column, value in zip(header, record):
        bad = next((c for c in value if "\udc80" <= c <= "\udcff"), None)
        if bad is not None:
            return f", column {column}: has the byte 0x{ord(bad) - 0xdc00:02x}, which is not UTF-8; expected UTF-8 text"
        if len(value) > MAX_FIELD_CHARS:
            return f", column {column}: is {len(value)} characters long; expected at most {MAX_FIELD_CHARS}"
        expected = _expected(column, value)
        if expected is not None:
            shown = value if len(value) <= 40 else value[:40] + "..."
            return f", column {column}: is {shown!r}; expected {expected}"
    return None


def _expected(column: str, value: str) -> str | None:
    """What `column` should hold, if `value` is not that; None if it is."""
    if column in REQUIRED and not value:
        return "a value (it is required)"
    if column == "run_id":
        return None if _RUN_ID.fullmatch(value) else "a run id (16 hexadecimal digits)"
    if column == "status":
        return None if value in STATUSES else f"one of {list(STATUSES)}"
    if not value:
        return None
    if column in INT_COLUMNS:
        return None if _COUNT.fullmatch(value) else "an integer >= 0" + ("" if column in REQUIRED else " or empty")
    if column in BOOL_COLUMNS:
        return None if value in ("True", "False") else "True, False or empty"
    if column in NUMBER_COLUMNS:
        try:
            number = float(value)
        except ValueError:
            number = math.nan
        return None if math.isfinite(number) else "a finite number or empty"
    return None


def read_rows(csv_path: Path) -> list[dict]:
    """The trusted rows already written (read_table's: whole, well formed, each run once)."""
    return read_table(csv_path).rows


class Table:
    """results.csv, appended (and flushed) one row at a time.

    When the table is opened, the rows a resume cannot trust (read_table's notes: torn, hand
    edited into something malformed, repeated) and the rows of interrupted runs are dropped,
    so that a rerun runs them again; the rest is written back atomically, so appends start on
    a fresh line. Each row is then appended with one write, so a kill leaves it whole or torn
    (no line break: dropped when read), never two rows run together.
    """

    def __init__(self, path: Path, columns: list[str], check=None):
        """
        Args:
            check: check(rows) -> {run_id: ", column C: is V; expected W"} for the rows (well formed)
                whose ids or values are not those of their run_id's run (runner.py's); dropped too.
        """
        self.path, self.columns = path, columns
        read = read_table(path)
        if read.header and read.header != columns:
            raise SweepError(str(path), "", f"has columns {read.header}; expected {columns} (another sweep's "
                             "table? use another --out)")
        wrong = check(read.rows) if check is not None and read.rows else {}
        self.notes = read.notes + [f"{read.where[i]}{problem}; dropped, its run runs again"
                                   for i, problem in wrong.items()]
        existing = [r for r in read.rows if r["status"] != "interrupted" and r["run_id"] not in wrong]
        path.parent.mkdir(parents=True, exist_ok=True)
        with atomic_io.atomic_path(path) as tmp, open(tmp, "w", newline="", encoding="utf-8") as f:
            w = csv.DictWriter(f, columns)
            w.writeheader()
            w.writerows(existing)
        self.done = {r["run_id"] for r in existing}
        self._fd = os.open(path, os.O_WRONLY | os.O_APPEND)

    def append(self, row: dict):
        cells = {k: ("" if row.get(k) is None else row.get(k)) for k in self.columns}
        reason = str(cells["reason"])
        if len(reason) > REASON_CHARS:   # its head says what, its tail where the traceback is
            cells["reason"] = f"{reason[:REASON_CHARS - 420]} ... {reason[-400:]}"
        line = io.StringIO(newline="")
        csv.DictWriter(line, self.columns).writerow(cells)
        data = line.getvalue().encode("utf-8")
        try:
            while data:   # one write for a row of any usual size; a short write (full disk) goes on
                data = data[os.write(self._fd, data):]
        except OSError as e:   # ENOSPC, a file size limit: name the table and what is kept
            raise SweepError(str(self.path), "", f"could not append run {row['run_id']}'s row ({e.strerror or e}); "
                             "the rows before it are kept: free space and rerun the same command to resume") from None
        self.done.add(row["run_id"])

    def close(self):
        os.close(self._fd)


def _typed(value: str):
    if value == "":
        return None
    for cast in (int, float):
        try:
            return cast(value)
        except ValueError:
            pass
    if value in ("True", "False"):
        return value == "True"
    return value


def _column_kind(name: str, values: list) -> str:
    """'int', 'float', 'bool' or 'text' for a column of parsed CSV values (None: missing)."""
    if name in TEXT_COLUMNS:
        return "text"
    if name in INT_COLUMNS:
        return "int"
    if name in BOOL_COLUMNS:
        return "bool"
    present = [v for v in values if v is not None]
    if present and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in present):
        return "float"
    if not present and name in SUMMARY_COLUMNS + STATUS_COLUMNS:
        return "float"   # e.g. failure_time_s when every run finished: a number column, all NaN
    return "text"


def _typed_rows(out_dir, run_ids=None) -> tuple[list[str], dict, dict]:
    """(names, {name: parsed values}, {name: kind}), sorted by run index; only `run_ids` if given."""
    rows = read_rows(Path(out_dir) / "results.csv")
    if run_ids is not None:
        rows = [r for r in rows if r["run_id"] in run_ids]
    rows.sort(key=lambda r: int(r["index"]))
    if not rows:
        return [], {}, {}
    names = list(rows[0])
    values, kinds = {}, {}
    for name in names:
        if name in TEXT_COLUMNS:
            values[name] = [r[name] for r in rows]
        else:
            values[name] = [_typed(r[name]) for r in rows]
        kinds[name] = _column_kind(name, values[name])
        if kinds[name] == "text" and name not in TEXT_COLUMNS:
            values[name] = ["" if v is None else r[name] for v, r in zip(values[name], rows)]
    return names, values, kinds


def load_table(out_dir, run_ids=None) -> dict:
    """The sweep's table as typed columns (numpy arrays), sorted by run index.

    Integers (index, sample, seed, steps, derivative_evaluations) are int64 with -1 for a
    missing count, model_mismatch is bool, numbers are float64 with NaN when missing, and
    the rest (run_id, status, reason, list-valued parameters as JSON) is text.
    """
    names, values, kinds = _typed_rows(out_dir, run_ids)
    columns = {}
    for name in names:
        v, kind = values[name], kinds[name]
        if kind == "int":
            columns[name] = np.array([MISSING_INT if x is None else int(x) for x in v], np.int64)
        elif kind == "bool":
            columns[name] = np.array([bool(x) for x in v], bool)
        elif kind == "float":
            columns[name] = np.array([math.nan if x is None else float(x) for x in v], np.float64)
        else:
            columns[name] = np.array(v, dtype=str)
    return columns


def write_columnar(out_dir, run_ids=None) -> list[Path]:
    """results.npz (always) and results.parquet (when pyarrow is installed), written atomically."""
    out_dir = Path(out_dir)
    table = load_table(out_dir, run_ids)
    written = [out_dir / "results.npz"]
    with atomic_io.atomic_path(written[0]) as tmp, open(tmp, "wb") as f:
        np.savez(f, **table)
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:   # the `dask` extra brings pyarrow; without it the .npz is the columnar table
        return written
    names, values, kinds = _typed_rows(out_dir, run_ids)
    types = {"int": pa.int64(), "float": pa.float64(), "bool": pa.bool_(), "text": pa.string()}
    arrays = {}
    for name in names:   # parquet has nulls: a missing value is null, not a sentinel
        v = values[name]
        if kinds[name] == "float":
            v = [None if x is None else float(x) for x in v]
        arrays[name] = pa.array(v, type=types[kinds[name]])
    with atomic_io.atomic_path(out_dir / "results.parquet") as tmp:
        pq.write_table(pa.table(arrays), str(tmp))
    return written + [out_dir / "results.parquet"]

"""The sweep's table: results.csv appended as runs finish, and typed columns at the end.

results.csv is the record a rerun resumes from: one row per run, flushed as it ends, so
an interruption loses at most a torn last line (dropped when read). At the end the rows
of this sweep are also written as results.npz (typed columns: integers, floats with NaN
for a missing number, booleans, text; a missing count is -1) and results.parquet (nulls
for missing values) when pyarrow is installed.
"""

import csv
import math
from pathlib import Path

import numpy as np

from drake_mm.io import atomic_io
from drake_mm.sweep.spec import SweepError, SweepSpec

SUMMARY_COLUMNS = ("final_task_error_norm", "peak_task_error_norm", "max_constraint_residual",
                   "saturation_time_s", "max_position_limit_violation", "failure_time_s", "sim_time_s", "wall_time_s", "steps",
                   "derivative_evaluations", "model_mismatch", "model_mismatch_fields",
                   # formulation contact (empty otherwise): the wheels' measured slip
                   "max_lateral_slip_speed", "max_longitudinal_slip_speed", "slip_distance")
ID_COLUMNS = ("run_id", "index", "sample", "seed")
STATUS_COLUMNS = ("status", "reason", "run_wall_s")
TEXT_COLUMNS = ("run_id", "status", "reason", "model_mismatch_fields")
INT_COLUMNS = ("index", "sample", "seed", "steps", "derivative_evaluations")
BOOL_COLUMNS = ("model_mismatch",)
MISSING_INT = -1   # a count that a run does not have (an invalid row's steps) in results.npz


def columns_for(spec: SweepSpec) -> list[str]:
    return list(ID_COLUMNS) + spec.parameters + list(STATUS_COLUMNS) + list(SUMMARY_COLUMNS)


def read_rows(csv_path: Path) -> list[dict]:
    """The rows already written (a torn last line from an interruption is dropped)."""
    if not csv_path.is_file():
        return []
    with open(csv_path, newline="") as f:
        reader = csv.reader(f)
        header = next(reader, None)
        if header is None:
            return []
        return [dict(zip(header, r)) for r in reader if len(r) == len(header) and r[0]]


class Table:
    """results.csv, appended (and flushed) one row at a time.

    Rows of interrupted runs are dropped when the table is opened, so that a rerun
    retries them; so is a torn last line.
    """

    def __init__(self, path: Path, columns: list[str]):
        self.path, self.columns = path, columns
        existing = [r for r in read_rows(path) if r.get("status") != "interrupted"]
        if path.is_file():
            with open(path, newline="") as f:
                header = next(csv.reader(f), None)
            if header and header != columns:
                raise SweepError(str(path), "", f"has columns {header}; expected {columns} (another sweep's "
                                 "table? use another --out)")
        # Rewritten (atomically) without a torn last line, so appends start on a fresh line.
        path.parent.mkdir(parents=True, exist_ok=True)
        with atomic_io.atomic_path(path) as tmp, open(tmp, "w", newline="") as f:
            w = csv.DictWriter(f, columns)
            w.writeheader()
            w.writerows(existing)
        self.done = {r["run_id"] for r in existing}
        self._file = open(path, "a", newline="")
        self._writer = csv.DictWriter(self._file, columns, extrasaction="ignore")

    def append(self, row: dict):
        self._writer.writerow({k: ("" if row.get(k) is None else row.get(k)) for k in self.columns})
        self._file.flush()
        self.done.add(row["run_id"])

    def close(self):
        self._file.close()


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

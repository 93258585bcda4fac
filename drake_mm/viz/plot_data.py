"""A run's log as the plots read it: its columns by name and unit, and the loading of a run
directory (`drake-mm plot` redraws from log.npz alone)."""

from dataclasses import dataclass
from pathlib import Path

import numpy as np


@dataclass
class RunData:
    """One run to plot: a label, its log arrays (log.npz's keys) and its summary (may be empty)."""
    label: str
    log: dict
    summary: dict

    def names(self, key: str, width: int) -> list[str]:
        names = self.log.get(key)
        return [str(n) for n in names] if names is not None and len(names) == width else \
            [f"{key[:-6]}[{k}]" for k in range(width)]

    def units(self, key: str, width: int) -> list[str]:
        units = self.log.get(key)
        return [str(u) for u in units] if units is not None and len(units) == width else [""] * width

    def column(self, key: str, names_key: str, name: str):
        """The column `name` of log[key] (its names in log[names_key]), None if the run has none."""
        data = self.log.get(key)
        if data is None or data.ndim != 2:
            return None
        names = self.names(names_key, data.shape[1])
        return data[:, names.index(name)] if name in names else None


def run_units(robot) -> dict:
    """Unit arrays for log.npz (q_units, eta_units, tau_units, task_units): q by joint type, η as
    q's rate (the base's forward speed v in m/s), τ as the force or torque along η."""
    joints = robot.handles.joints
    q_units = []
    for joint in joints:
        kind = joint.type_name()
        q_units += ["m", "m", "rad"] if kind == "planar" else ["m" if kind == "prismatic" else "rad"] * \
            joint.num_positions()
    by_name = dict(zip(robot.position_names, q_units))
    eta_units = []
    for name in robot.velocity_names:
        if name == "v":
            eta_units.append("m/s")
        elif name.endswith("_dot") and name[:-4] in by_name:
            eta_units.append(f"{by_name[name[:-4]]}/s")
        else:
            eta_units.append("")   # a custom constraint's η mixes coordinates
    tau_units = [{"m/s": "N", "rad/s": "N·m"}.get(u, "") for u in eta_units]
    return {"q_units": q_units, "eta_units": eta_units, "tau_units": tau_units, "task_units": robot.task_units}


# The log's time series (drake_mm/sim/log.py): one row per sample of t, a column per coordinate.
_REQUIRED_SERIES = ("q", "eta", "tau", "r", "r_des", "task_error")
_OPTIONAL_SERIES = ("v", "rdot_des", "constraint_residual", "wheel_speeds", "wheel_torques")
# Each names or units array: one entry per column of its series.
_LABELS_OF = {"q_names": "q", "eta_names": "eta", "task_names": "r", "task_error_names": "task_error",
              "q_units": "q", "eta_units": "eta", "tau_units": "tau", "task_units": "task_error"}
_RERUN = "; rerun the scenario to write it again"


def _check_log(path: Path, headers: dict) -> None:
    """The log's shapes and types, from its .npy headers (nothing decompressed yet), or an InputError
    naming the array: what the plots index must be there and agree, or they raise mid-figure."""
    from drake_mm.io.errors import InputError

    missing = [k for k in ("t", *_REQUIRED_SERIES) if k not in headers]
    if missing:
        raise InputError(path, ", ".join(missing), "missing; rerun the scenario to write a complete log")
    t = headers["t"]
    if len(t.shape) != 1 or t.dtype.kind not in "fi" or t.shape[0] == 0:
        raise InputError(path, "t", f"has shape {t.shape} of {t.dtype}; expected a 1-D array of at least one real "
                         f"sample time{_RERUN}")
    rows = t.shape[0]
    for key in (*_REQUIRED_SERIES, *(k for k in _OPTIONAL_SERIES if k in headers)):
        h = headers[key]
        if h.dtype.kind not in "fiub":
            raise InputError(path, key, f"has dtype {h.dtype}; expected real numbers{_RERUN}")
        if len(h.shape) != 2 or h.shape[0] != rows:
            raise InputError(path, key, f"has shape {h.shape}; expected {rows} rows (one per sample of t) and a "
                             f"column per coordinate{_RERUN}")
    for key, h in headers.items():
        if key.endswith(("_names", "_units")):
            series = _LABELS_OF.get(key)
            width = headers[series].shape[1] if series in headers else None
            if h.dtype.kind not in "US" or len(h.shape) != 1 or (width is not None and h.shape[0] != width):
                raise InputError(path, key, f"has shape {h.shape} of {h.dtype}; expected {width or 'some'} "
                                 f"strings{f', one per column of {series}' if width else ''}{_RERUN}")
        elif h.dtype.kind not in "fiubUS":
            raise InputError(path, key, f"has dtype {h.dtype}; expected real numbers or text{_RERUN}")


def _read_summary(path: Path) -> dict:
    """summary.json as a mapping ({} when there is none), or an InputError saying what it is instead."""
    import json

    from drake_mm.io.errors import InputError
    from drake_mm.io.file_access import read_capped
    if not path.exists() and not path.is_symlink():
        return {}
    data = read_capped(path, "summary")
    try:
        summary = json.loads(data.decode("utf-8"))
    except RecursionError:
        raise InputError(path, "", "is nested too deeply; expected the flat JSON object `drake-mm simulate` "
                         "writes") from None
    except ValueError as e:   # not UTF-8, not JSON
        raise InputError(path, "", f"is not valid JSON ({' '.join(str(e).split())[:200]}); expected the JSON "
                         "object `drake-mm simulate` writes (rerun the scenario, or remove it)") from None
    if not isinstance(summary, dict):
        raise InputError(path, "", f"is a JSON {type(summary).__name__}; expected the JSON object `drake-mm "
                         "simulate` writes (rerun the scenario, or remove it)")
    return summary


def load_run(out_dir) -> RunData:
    """The log.npz (and summary.json, if there) of a run directory, checked before it is read:
    the log's shapes and types from its .npy headers first (drake_mm/io/npz_read.py).

    Raises:
        InputError naming the directory when it has no log.npz, or the file and the array (or the
        summary) that is not what `drake-mm simulate` writes.
    """
    from drake_mm.io.errors import InputError, printable
    from drake_mm.io.npz_read import npz_headers, read_npz
    out_dir = Path(out_dir)
    path = out_dir / "log.npz"
    if not path.exists():
        raise InputError(out_dir, "", "no log.npz here; expected an output directory of `drake-mm simulate`")
    _check_log(path, npz_headers(path, "log", _RERUN))
    log = read_npz(path, "log", _RERUN)
    # The label is drawn and printed: a directory name's control characters escaped (no missing glyphs).
    return RunData(printable(out_dir.resolve().name), log, _read_summary(out_dir / "summary.json"))


def _union(runs, key, names_key, units_key):
    """The column names (in first-seen order) and units of `key` over all runs."""
    names, units = [], {}
    for run in runs:
        width = run.log[key].shape[1] if key in run.log and run.log[key].ndim == 2 else 0
        for n, u in zip(run.names(names_key, width), run.units(units_key, width)):
            if n not in units:
                names.append(n)
                units[n] = u
    return names, units


def unit_groups(runs, key, names_key, units_key) -> list[tuple[str, list[str]]]:
    """The columns of `key` over all runs, grouped by unit (first-seen order): one axes per unit."""
    names, units = _union(runs, key, names_key, units_key)
    groups = {}
    for n in names:
        groups.setdefault(units[n], []).append(n)
    return list(groups.items())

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


def load_run(out_dir) -> RunData:
    """The log.npz (and summary.json, if there) of a run directory.

    Raises:
        InputError naming the directory when it has no readable log.npz.
    """
    import json

    from drake_mm.io.errors import InputError
    out_dir = Path(out_dir)
    path = out_dir / "log.npz"
    if not path.is_file():
        raise InputError(out_dir, "", "no log.npz here; expected an output directory of `drake-mm simulate`")
    try:
        with np.load(path, allow_pickle=False) as f:
            log = {k: f[k] for k in f.files}
    except (OSError, ValueError) as e:
        raise InputError(path, "", f"not a readable log ({e}); rerun the scenario to write it again") from None
    missing = [k for k in ("t", "q", "eta", "tau", "r", "r_des", "task_error") if k not in log]
    if missing:
        raise InputError(path, ", ".join(missing), "missing; rerun the scenario to write a complete log")
    summary = {}
    if (out_dir / "summary.json").is_file():
        try:
            summary = json.loads((out_dir / "summary.json").read_text())
        except ValueError:
            summary = {}
    return RunData(out_dir.resolve().name, log, summary)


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

"""The plots of a run, from its log.npz alone: written by every run, redrawn and overlaid by
`drake-mm plot OUT_DIR [OUT_DIR ...]`.

| file | what |
|---|---|
| `overview.png` | one page: the plane view, ‖r̃‖ on a log axis, η and τ |
| `task.png` | per task row: r against r_d, the reference rate ṙ_d, the error r̃ (Figure 2) |
| `plane.png` | the floor seen from above: base path with heading arrows, end-effector path, reference |
| `actuators.png` | η and τ per actuator, with their limits |
| `joints.png` | q and q̇ per coordinate |
| `wheels.png` | wheel speeds and torques (a differential drive with wheel_radius and axle_track) |
| `constraint.png` | \\|Aᵀq̇\\| per wheel constraint on a log axis (none for an omnidirectional base) |

Several runs are overlaid column by column, matched by name (q_names, eta_names,
task_names), so robots with different arms or tasks can be compared; each run's
label is its directory name. Matplotlib is used through `Figure` and the Agg
canvas directly: importing this module never selects a backend for anyone else.
"""

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

DPI = 110
PLOT_FILES = ("overview.png", "task.png", "plane.png", "actuators.png", "joints.png", "wheels.png",
              "constraint.png")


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

    from drake_mm.errors import InputError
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


def save_png(fig: Figure, path: Path) -> Path:
    """Writes `fig` to `path` atomically (atomic_io: a temporary name beside it, then a rename that
    replaces a symbolic link rather than writing through it)."""
    from drake_mm import atomic_io
    path = Path(path)
    FigureCanvasAgg(fig)
    with atomic_io.atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=DPI, format="png")
    return path


# ------------------------------------------------------------------ helpers


def _label(name, unit):
    return f"{name} [{unit}]" if unit else name


def _title(runs: list[RunData], what: str) -> str:
    if len(runs) == 1:
        s = runs[0].summary
        bits = [s.get("robot"), s.get("formulation"), s.get("status")]
        extra = ", ".join(str(b) for b in bits if b)
        return f"{what}: {runs[0].label}" + (f" ({extra})" if extra else "")
    return f"{what}: " + " vs ".join(r.label for r in runs)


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


def _column(run, key, names_key, name):
    data = run.log.get(key)
    if data is None or data.ndim != 2:
        return None
    names = run.names(names_key, data.shape[1])
    return data[:, names.index(name)] if name in names else None


def _color(k):
    return f"C{k % 10}"


def _grid(rows, cols, title, row_height=2.2, width=None):
    # A fixed layout: constrained/tight layout would double the time every run spends on plots.
    fig = Figure(figsize=(width or 4.4 * cols + 0.8, row_height * rows + 0.9))   # inches
    axes = np.atleast_2d(fig.subplots(rows, cols, sharex=True, squeeze=False))
    w, h = width or 4.4 * cols + 0.8, row_height * rows + 0.9
    fig.subplots_adjust(left=0.8 / w, right=0.98, bottom=0.5 / h, top=1 - 0.55 / h, wspace=0.32, hspace=0.12)
    fig.suptitle(title)
    for ax in axes.flat:
        ax.grid(True, alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    return fig, axes


def _groups(runs, key, names_key, units_key) -> list[tuple[str, list[str]]]:
    """The columns of `key` over all runs, grouped by unit (first-seen order): one axes per unit."""
    names, units = _union(runs, key, names_key, units_key)
    groups = {}
    for n in names:
        groups.setdefault(units[n], []).append(n)
    return list(groups.items())


def _style(runs, k, j):
    """Line colour and style of run k's j-th column in its axes: colour by column for one run,
    by run (style by column) for several."""
    if len(runs) == 1:
        return {"color": _color(j), "ls": "-"}
    return {"color": _color(k), "ls": ("-", "--", ":", "-.")[j % 4]}


def _name(runs, run, name):
    return name if len(runs) == 1 else f"{run.label}: {name}"


def _legend(ax, **kwargs):
    if ax.get_legend_handles_labels()[0]:   # (an empty legend only warns)
        ax.legend(**kwargs)


def _limits(ax, limits, k, color):
    if limits is not None and k < len(limits) and np.isfinite(limits[k]):
        for sign in (1, -1):
            ax.axhline(sign * limits[k], color=color, ls=":", lw=1.0)


def _positive(x):
    """|x| with zeros masked (a log axis cannot show them)."""
    a = np.abs(np.asarray(x, float))
    return np.where(a > 0, a, np.nan)


# ------------------------------------------------------------------ figures


def task_figure(runs: list[RunData]) -> Figure:
    """Per unit (m, rad): r (solid) and r_d (dashed, thin), ṙ_d, and r̃ = r_d − r (as Figure 2)."""
    groups = _groups(runs, "r", "task_names", "task_units")
    fig, axes = _grid(len(groups), 3, _title(runs, "Task r vs r_d (dashed), reference rate ṙ_d, error r̃"))
    for i, (unit, names) in enumerate(groups):
        for j, name in enumerate(names):
            for k, run in enumerate(runs):
                r = _column(run, "r", "task_names", name)
                if r is None:
                    continue
                t, style = run.log["t"], _style(runs, k, j)
                axes[i, 0].plot(t, r, label=_name(runs, run, name), **style)
                axes[i, 0].plot(t, _column(run, "r_des", "task_names", name), lw=0.9, alpha=0.9,
                                **{**style, "ls": "--", "color": style["color"]})
                rdot = _column(run, "rdot_des", "task_names", name)
                if rdot is not None:
                    axes[i, 1].plot(t, rdot, label=_name(runs, run, name), **style)
                # r̃ by row position: its names may differ from r's (a pose's axis·angle rows).
                row = run.names("task_names", run.log["r"].shape[1]).index(name)
                e_name = run.names("task_error_names", run.log["task_error"].shape[1])[row]
                axes[i, 2].plot(t, run.log["task_error"][:, row], label=_name(runs, run, e_name), **style)
        axes[i, 0].set_ylabel(_label("r, r_d", unit))
        axes[i, 1].set_ylabel(_label("ṙ_d", f"{unit}/s" if unit else ""))
        axes[i, 2].set_ylabel(_label("r̃ = r_d − r", unit))
        axes[i, 2].axhline(0.0, color="0.6", lw=0.8)
        for ax in axes[i]:
            _legend(ax, fontsize=7, loc="best")
    return fig


def _heading_arrows(ax, q, color, count=12):
    if len(q) < 2:
        return
    idx = np.unique(np.linspace(0, len(q) - 1, count).round().astype(int))
    span = max(np.ptp(q[:, 0]), np.ptp(q[:, 1]), 0.2)
    ax.quiver(q[idx, 0], q[idx, 1], np.cos(q[idx, 2]), np.sin(q[idx, 2]), color=color, angles="xy",
              scale_units="xy", scale=1.0 / (0.08 * span), width=0.004, alpha=0.8)


def plane_axes(ax, runs: list[RunData]) -> None:
    """The floor from above: base path (x, y = q's first two rows) with heading arrows (q's third),
    end-effector path (r's x_e, y_e) and the reference (r_d), start and goal."""
    single = len(runs) == 1
    for k, run in enumerate(runs):
        q, r, rd = run.log["q"], run.log["r"], run.log["r_des"]
        if len(q) == 0:
            continue
        c = _color(k)
        base_c, ee_c = ("C0", "C1") if single else (c, c)
        prefix = "" if single else f"{run.label}: "
        ax.plot(q[:, 0], q[:, 1], color=base_c, lw=2.0, alpha=0.8, label=f"{prefix}base (x, y)")
        _heading_arrows(ax, q, base_c)
        ax.plot(r[:, 0], r[:, 1], color=ee_c, lw=1.5, ls="-" if single else "-.", label=f"{prefix}end effector")
        ax.plot(rd[:, 0], rd[:, 1], color="C2" if single else c, ls="--", lw=1.0, label=f"{prefix}reference r_d")
        ax.plot(q[0, 0], q[0, 1], "o", color=base_c, ms=5)
        ax.plot(rd[-1, 0], rd[-1, 1], "*", color="C2" if single else c, ms=11, label=f"{prefix}goal" if k == 0
                else None)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(True, alpha=0.3)
    _legend(ax, fontsize=7, loc="best")


def plane_figure(runs: list[RunData]) -> Figure:
    fig = Figure(figsize=(7, 6))
    fig.subplots_adjust(left=0.1, right=0.97, bottom=0.09, top=0.93)
    ax = fig.subplots()
    plane_axes(ax, runs)
    ax.set_title(_title(runs, "Plane view (arrows: heading)"))
    return fig


def _series_figure(runs, specs, title):
    """Columns of series, one axes per unit: specs = [(key, names_key, units_key, limits_key, what)]."""
    columns = [(key, names_key, limits_key, what, _groups(runs, key, names_key, units_key))
               for key, names_key, units_key, limits_key, what in specs]
    rows = max(len(c[4]) for c in columns)
    fig, axes = _grid(max(rows, 1), len(columns), title)
    for c, (key, names_key, limits_key, what, groups) in enumerate(columns):
        for i, (unit, names) in enumerate(groups):
            ax = axes[i, c]
            for j, name in enumerate(names):
                for k, run in enumerate(runs):
                    x = _column(run, key, names_key, name)
                    if x is None:
                        continue
                    style = _style(runs, k, j)
                    ax.plot(run.log["t"], x, label=_name(runs, run, name), **style)
                    limits = run.log.get(limits_key) if limits_key else None
                    if limits is not None:
                        _limits(ax, limits, run.names(names_key, run.log[key].shape[1]).index(name), style["color"])
            ax.set_ylabel(_label(what, unit))
            _legend(ax, fontsize=7, loc="best", ncol=2 if len(names) * len(runs) > 4 else 1)
        for i in range(len(groups), rows):
            axes[i, c].set_visible(False)
    return fig


def actuators_figure(runs: list[RunData]) -> Figure:
    """η and τ per actuator, dotted at ± their limits where the description gives them."""
    return _series_figure(runs, [("eta", "eta_names", "eta_units", "eta_limits", "η"),
                                 ("tau", "eta_names", "tau_units", "tau_limits", "τ")],
                          _title(runs, "Actuators: velocities η, actuation τ (dotted: ± limits)"))


def joints_figure(runs: list[RunData]) -> Figure:
    """q and q̇ per coordinate."""
    # q̇'s names and units are q's with "_dot" and "/s".
    runs = [RunData(r.label, {"v_names": np.array([f"{n}_dot" for n in r.names("q_names", r.log["q"].shape[1])]),
                              "v_units": np.array([f"{u}/s" if u else "" for u in
                                                   r.units("q_units", r.log["q"].shape[1])]), **r.log}, r.summary)
            for r in runs]
    return _series_figure(runs, [("q", "q_names", "q_units", None, "q"), ("v", "v_names", "v_units", None, "q̇")],
                          _title(runs, "Configuration q and its rate q̇"))


def wheels_figure(runs: list[RunData]) -> Figure | None:
    """Wheel speeds and torques of the runs that have them (None if none has)."""
    wheel = {"wheel_names": np.array(["left", "right"]), "wheel_speed_units": np.array(["rad/s", "rad/s"]),
             "wheel_torque_units": np.array(["N·m", "N·m"])}
    have = [RunData(r.label, {**wheel, **r.log}, r.summary) for r in runs if "wheel_speeds" in r.log]
    if not have:
        return None
    return _series_figure(have, [("wheel_speeds", "wheel_names", "wheel_speed_units", None, "wheel speed"),
                                 ("wheel_torques", "wheel_names", "wheel_torque_units", None, "wheel torque")],
                          _title(have, "Wheels (left, right)"))


def constraint_axes(ax, runs: list[RunData]) -> bool:
    """|Aᵀq̇| per constraint on a log axis; False if no run has a constraint."""
    drawn = False
    for k, run in enumerate(runs):
        res = run.log.get("constraint_residual")
        if res is None or res.ndim != 2 or res.shape[1] == 0:
            continue
        for j in range(res.shape[1]):
            y = _positive(res[:, j])
            label = run.label if res.shape[1] == 1 else f"{run.label}: row {j}"
            if np.all(np.isnan(y)):
                ax.plot([], [], color=_color(k), label=f"{label}: 0 at every sample")
            else:
                ax.semilogy(run.log["t"], y, color=_color(k), ls=("-", "--", ":")[j % 3], label=label)
        drawn = True
    ax.set_xlabel("t [s]")
    ax.set_ylabel("|Aᵀq̇| [m/s]")
    ax.grid(True, which="both", alpha=0.3)
    if drawn:
        _legend(ax, fontsize=7, loc="best")
    return drawn


def constraint_figure(runs: list[RunData]) -> Figure | None:
    fig = Figure(figsize=(7, 3.6))
    fig.subplots_adjust(left=0.12, right=0.97, bottom=0.14, top=0.88)
    ax = fig.subplots()
    if not constraint_axes(ax, runs):
        return None
    ax.set_title(_title(runs, "Wheel constraint residual (rolling without slip)"))
    return fig


def _error_norms(run):
    """(‖r̃ position rows‖, ‖r̃ angle rows‖) by the rows' units."""
    e = run.log["task_error"]
    units = run.units("task_units", e.shape[1])
    pos = [k for k, u in enumerate(units) if u == "m"]
    ang = [k for k, u in enumerate(units) if u == "rad"]
    if not pos and not ang:
        pos = list(range(e.shape[1]))
    return np.linalg.norm(e[:, pos], axis=1) if pos else None, np.linalg.norm(e[:, ang], axis=1) if ang else None


def overview_figure(runs: list[RunData]) -> Figure:
    """One page: the plane view, the task error's size on a log axis, η and τ."""
    fig = Figure(figsize=(13, 8))
    grid = fig.add_gridspec(3, 2, width_ratios=[1.1, 1.0], left=0.06, right=0.98, bottom=0.07, top=0.93,
                            wspace=0.18, hspace=0.22)
    plane_axes(fig.add_subplot(grid[:, 0]), runs)
    err, eta, tau = (fig.add_subplot(grid[i, 1]) for i in range(3))
    for k, run in enumerate(runs):
        t, c = run.log["t"], _color(k)
        pos, ang = _error_norms(run)
        prefix = "" if len(runs) == 1 else f"{run.label}: "
        if pos is not None:
            err.semilogy(t, _positive(pos), color=c, label=f"{prefix}‖r̃‖ position [m]")
        if ang is not None:
            err.semilogy(t, _positive(ang), color=c, ls="--", label=f"{prefix}‖r̃‖ angle [rad]")
        names = run.names("eta_names", run.log["eta"].shape[1])
        for j, name in enumerate(names):
            style = _style(runs, k, j)
            label = name if len(runs) == 1 else (run.label if j == 0 else None)   # overlays: one entry per run
            eta.plot(t, run.log["eta"][:, j], label=label, **style)
            tau.plot(t, run.log["tau"][:, j], label=label, **style)
    err.set_ylabel("task error size")
    eta.set_ylabel("η [m/s | rad/s]")
    tau.set_ylabel("τ [N | N·m]")
    eta.tick_params(labelbottom=False)
    err.tick_params(labelbottom=False)
    tau.set_xlabel("t [s]")
    for ax in (err, eta, tau):
        ax.grid(True, which="both", alpha=0.3)
        _legend(ax, fontsize=7, loc="best", ncol=2)
    fig.suptitle(_title(runs, "Overview"))
    return fig


FIGURES = {"overview.png": overview_figure, "task.png": task_figure, "plane.png": plane_figure,
           "actuators.png": actuators_figure, "joints.png": joints_figure, "wheels.png": wheels_figure,
           "constraint.png": constraint_figure}


def _applies(name: str, runs: list[RunData]) -> bool:
    if name == "wheels.png":
        return any("wheel_speeds" in r.log for r in runs)
    if name == "constraint.png":
        return any(r.log.get("constraint_residual", np.zeros((0, 0))).ndim == 2
                   and r.log["constraint_residual"].shape[1] > 0 for r in runs)
    return True


def figure_writers(out_dir, runs: list[RunData], save=save_png) -> dict:
    """{file name: a callable writing that figure of `runs` into `out_dir` and returning its path},
    for the figures that apply (wheels.png and constraint.png only where some run has them).

    Args:
        save: `save(fig, path)` writes one PNG (default: save_png, atomic).
    """
    out_dir = Path(out_dir)

    def writer(name, make):
        def write():
            with np.errstate(all="ignore"):   # a failed run's last row may be non-finite: a gap
                return save(make(runs), out_dir / name)
        return write
    return {name: writer(name, make) for name, make in FIGURES.items() if _applies(name, runs)}


def write_plots(out_dir, runs: list[RunData], save=save_png) -> list[Path]:
    """Draws every figure of `runs` (one run, or several overlaid) into `out_dir`; returns the paths."""
    Path(out_dir).mkdir(parents=True, exist_ok=True)
    return [write() for write in figure_writers(out_dir, runs, save).values()]


def _cmd_plot(args) -> int:
    import sys
    runs = [load_run(d) for d in args.out_dirs]
    labels = [r.label for r in runs]
    if len(set(labels)) < len(labels):   # same directory names: tell them apart by their paths
        for run, d in zip(runs, args.out_dirs):
            run.label = str(Path(d))
    if args.out:
        target = Path(args.out)
    elif len(runs) == 1:
        target = Path(args.out_dirs[0])
    else:
        target = Path(args.out_dirs[0]).resolve().parent / ("compare_" + "_".join(r.label for r in runs)[:80])
    from drake_mm import atomic_io
    atomic_io.check_output_dir(target, "--out")
    written = write_plots(target, runs)
    if len(runs) == 1:
        from drake_mm import results
        log = runs[0].log
        if "task_error_names" in log and "task_units" in log:
            written.append(results.plot_posture_error(
                target, log["t"], log["task_error"], [str(n) for n in log["task_error_names"]],
                [str(u) for u in log["task_units"]], f"Posture error, {runs[0].label}"))
    print(f"drake-mm: {len(written)} plots in {target}/ ({', '.join(p.name for p in written)})", file=sys.stderr)
    return 0


def add_command(sub) -> None:
    p = sub.add_parser("plot", help="redraw a run's plots, or overlay several runs",
                       description="Redraw the plots of a run directory (log.npz) in place, or overlay several "
                                   "runs (labelled by their directory names) to compare formulations, gains or "
                                   "robots: " + ", ".join(PLOT_FILES) + ".")
    p.add_argument("out_dirs", nargs="+", metavar="OUT_DIR", help="output directories of `drake-mm simulate`")
    p.add_argument("--out", help="where the plots go (default: the run's directory; for several runs "
                                 "compare_<names>/ beside the first)")
    p.set_defaults(func=_cmd_plot)

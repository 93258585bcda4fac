"""The figures of one run or several overlaid, matched column by column by name (q_names,
eta_names, task_names), so robots with different arms or tasks can be compared; each run's
label is its directory name. Each function returns a Matplotlib `Figure` on no backend
(plots.save_png draws it with Agg): nothing global is selected.
"""

import numpy as np
from matplotlib.figure import Figure

from drake_mm.viz.plot_data import RunData, unit_groups


def _label(name, unit):
    return f"{name} [{unit}]" if unit else name


def _title(runs: list[RunData], what: str) -> str:
    if len(runs) == 1:
        s = runs[0].summary
        bits = [s.get("robot"), s.get("formulation"), s.get("status")]
        extra = ", ".join(str(b) for b in bits if b)
        return f"{what}: {runs[0].label}" + (f" ({extra})" if extra else "")
    return f"{what}: " + " vs ".join(r.label for r in runs)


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


def _limit_values(run, limits_key, k) -> tuple[list[float], str]:
    """The finite limits of run's k-th column and their line style: a (lower, upper) pair of log keys
    (q_lower, q_upper: dashed) or one key of symmetric ± limits (eta_limits, tau_limits: dotted)."""
    if not limits_key:
        return [], ""
    if isinstance(limits_key, tuple):
        arrays, style = [run.log.get(key) for key in limits_key], "--"
    else:
        limits = run.log.get(limits_key)
        arrays, style = ([None] if limits is None else [-np.asarray(limits, float), limits]), ":"
    values = [float(a[k]) for a in arrays if a is not None and a.ndim == 1 and k < len(a) and np.isfinite(a[k])]
    return values, style


def _fit_to_data(ax, data: list, limits: list[float]) -> None:
    """y range: the data's, widened to take in the limits within one data span of it. A limit far beyond
    the data (TIAGo's torso: 2000 N against a τ of 200) would squash the curves to a line; it is held there."""
    finite = np.concatenate([np.asarray(x, float)[np.isfinite(x)] for x in data]) if data else np.zeros(0)
    if finite.size == 0 or not limits:
        return
    lo, hi = float(finite.min()), float(finite.max())
    span = max(hi - lo, 1e-3 * max(abs(lo), abs(hi)), 1e-9)
    lo = min([lo] + [v for v in limits if lo - span <= v])
    hi = max([hi] + [v for v in limits if v <= hi + span])
    pad = 0.05 * (hi - lo)
    ax.set_ylim(lo - pad, hi + pad)


def _positive(x):
    """|x| with zeros masked (a log axis cannot show them)."""
    a = np.abs(np.asarray(x, float))
    return np.where(a > 0, a, np.nan)



# ------------------------------------------------------------------ figures


def task_figure(runs: list[RunData]) -> Figure:
    """Per unit (m, rad): r (solid) and r_d (dashed, thin), ṙ_d, and r̃ = r_d − r (as Figure 2)."""
    groups = unit_groups(runs, "r", "task_names", "task_units")
    fig, axes = _grid(len(groups), 3, _title(runs, "Task r vs r_d (dashed), reference rate ṙ_d, error r̃"))
    for i, (unit, names) in enumerate(groups):
        for j, name in enumerate(names):
            for k, run in enumerate(runs):
                r = run.column("r", "task_names", name)
                if r is None:
                    continue
                t, style = run.log["t"], _style(runs, k, j)
                axes[i, 0].plot(t, r, label=_name(runs, run, name), **style)
                axes[i, 0].plot(t, run.column("r_des", "task_names", name), lw=0.9, alpha=0.9,
                                **{**style, "ls": "--", "color": style["color"]})
                rdot = run.column("rdot_des", "task_names", name)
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


def _frame_label(name: str) -> str:
    """The task frame a row of r (or r̃) belongs to: `label` of `label.x_e`; "" for a one-frame task's `x_e`."""
    return name.split(".")[0] if "." in name else ""


def _frame_columns(run) -> list[tuple[str, int, int]]:
    """(label, column of x, column of y) of each task frame in r: `x_e`, `y_e` for one frame,
    `label.x_e`, `label.y_e` per frame for several (the first two columns when r has no names)."""
    names = run.names("task_names", run.log["r"].shape[1])
    frames = [(_frame_label(name), k, names.index(name[:-len("x_e")] + "y_e")) for k, name in enumerate(names)
              if name.endswith(".x_e") and name[:-len("x_e")] + "y_e" in names]
    return frames or [("", 0, 1)]


def plane_axes(ax, runs: list[RunData]) -> None:
    """The floor from above: base path (x, y = q's first two rows) with heading arrows (q's third),
    each task frame's end-effector path (r's x_e, y_e) and reference (r_d), start and goal."""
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
        ax.plot(q[0, 0], q[0, 1], "o", color=base_c, ms=5)
        for j, (frame, x, y) in enumerate(_frame_columns(run)):
            which = f" ({frame})" if frame else ""
            # Several frames: one colour each in a single run, one line style each in an overlay.
            color, ref_color = (f"C{1 + 2 * j}", "C2") if single else (c, c)
            ls = ("-" if single else "-.") if j == 0 else ":"
            ax.plot(r[:, x], r[:, y], color=color, lw=1.5, ls=ls, label=f"{prefix}end effector{which}")
            ax.plot(rd[:, x], rd[:, y], color=ref_color, ls="--", lw=1.0, label=f"{prefix}reference r_d{which}")
            ax.plot(rd[-1, x], rd[-1, y], "*", color=ref_color, ms=11,
                    label=f"{prefix}goal" if k == 0 and j == 0 else None)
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
    """Columns of series, one axes per unit: specs = [(key, names_key, units_key, limits_key, what)], limits_key
    None, a log key of ± limits or a (lower, upper) pair of log keys (see _limit_values)."""
    columns = [(key, names_key, limits_key, what, unit_groups(runs, key, names_key, units_key))
               for key, names_key, units_key, limits_key, what in specs]
    rows = max(len(c[4]) for c in columns)
    fig, axes = _grid(max(rows, 1), len(columns), title)
    for c, (key, names_key, limits_key, what, groups) in enumerate(columns):
        for i, (unit, names) in enumerate(groups):
            ax, data, drawn = axes[i, c], [], []
            for j, name in enumerate(names):
                for k, run in enumerate(runs):
                    x = run.column(key, names_key, name)
                    if x is None:
                        continue
                    style = _style(runs, k, j)
                    ax.plot(run.log["t"], x, label=_name(runs, run, name), **style)
                    data.append(x)
                    values, ls = _limit_values(run, limits_key, run.names(names_key, run.log[key].shape[1]).index(name))
                    for value in values:
                        ax.axhline(value, color=style["color"], ls=ls, lw=1.0)
                    drawn += values
            _fit_to_data(ax, data, drawn)
            ax.set_ylabel(_label(what, unit))
            _legend(ax, fontsize=7, loc="best", ncol=2 if len(names) * len(runs) > 4 else 1)
        for i in range(len(groups), rows):
            axes[i, c].set_visible(False)
    return fig


def actuators_figure(runs: list[RunData]) -> Figure:
    """η and τ per actuator, dotted at ± their limits where the description (or its robot file) gives them."""
    return _series_figure(runs, [("eta", "eta_names", "eta_units", "eta_limits", "η"),
                                 ("tau", "eta_names", "tau_units", "tau_limits", "τ")],
                          _title(runs, "Actuators: velocities η, actuation τ (dotted: ± limits, where near)"))


def joints_figure(runs: list[RunData]) -> Figure:
    """q and q̇ per coordinate, q dashed at its position limits where they are finite."""
    # q̇'s names and units are q's with "_dot" and "/s".
    runs = [RunData(r.label, {"v_names": np.array([f"{n}_dot" for n in r.names("q_names", r.log["q"].shape[1])]),
                              "v_units": np.array([f"{u}/s" if u else "" for u in
                                                   r.units("q_units", r.log["q"].shape[1])]), **r.log}, r.summary)
            for r in runs]
    return _series_figure(runs, [("q", "q_names", "q_units", ("q_lower", "q_upper"), "q"),
                                 ("v", "v_names", "v_units", None, "q̇")],
                          _title(runs, "Configuration q (dashed: its limits, where near) and its rate q̇"))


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
    """[(frame label, ‖r̃ position rows‖, ‖r̃ angle rows‖)] by the rows' units, one entry per task frame
    (its rows named `label.…`; one entry with label "" for a one-frame task)."""
    e = run.log["task_error"]
    units = run.units("task_units", e.shape[1])
    names = run.names("task_error_names", e.shape[1])
    labels = list(dict.fromkeys(_frame_label(name) for name in names))
    norms = []
    for label in labels:
        mine = [k for k, name in enumerate(names) if _frame_label(name) == label]
        pos = [k for k in mine if units[k] == "m"]
        ang = [k for k in mine if units[k] == "rad"]
        if not pos and not ang:
            pos = mine
        norms.append((label, np.linalg.norm(e[:, pos], axis=1) if pos else None,
                      np.linalg.norm(e[:, ang], axis=1) if ang else None))
    return norms


def overview_figure(runs: list[RunData]) -> Figure:
    """One page: the plane view, the task error's size on a log axis, η and τ."""
    fig = Figure(figsize=(13, 8))
    grid = fig.add_gridspec(3, 2, width_ratios=[1.1, 1.0], left=0.06, right=0.98, bottom=0.07, top=0.93,
                            wspace=0.18, hspace=0.22)
    plane_axes(fig.add_subplot(grid[:, 0]), runs)
    err, eta, tau = (fig.add_subplot(grid[i, 1]) for i in range(3))
    for k, run in enumerate(runs):
        t, c = run.log["t"], _color(k)
        prefix = "" if len(runs) == 1 else f"{run.label}: "
        for j, (frame, pos, ang) in enumerate(_error_norms(run)):
            # Several task frames: a colour each in a single run; in an overlay the run's colour, thinner after the first.
            color, lw = (f"C{j}" if frame and len(runs) == 1 else c), (1.5 if j == 0 or len(runs) == 1 else 0.8)
            which = f" ({frame})" if frame else ""
            if pos is not None:
                err.semilogy(t, _positive(pos), color=color, lw=lw, label=f"{prefix}‖r̃‖ position [m]{which}")
            if ang is not None:
                err.semilogy(t, _positive(ang), color=color, lw=lw, ls="--", label=f"{prefix}‖r̃‖ angle [rad]{which}")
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

"""Sweep plots that read across decades: error_vs_<parameter>.png and heatmap.png.

- The error axis is logarithmic when the errors span more than a decade (a sweep's
  errors easily run from 1e-7 to 1e-2; a linear axis shows all but the largest as zero),
  and so is a positive numeric parameter that spans one.
- Each point is coloured by the other parameter (the first one that is not on the
  x axis): a legend for a few values, a colour bar for many (random draws).
- A run without an error to show (failed, error, invalid, interrupted, ...) is a marker of its
  own on the top edge of the axes, one kind per status, counted in the legend: never at
  y = 0, where it would read as no error at all. A run that ended `limit_exceeded` ran to its
  end: its errors are drawn like an ok run's, crossed out in the status's colour.
- limit_violation_vs_<parameter>.png, when a run went beyond a joint's position limits: how far
  (`max_position_limit_violation`) against each parameter, coloured like the error plot.
- A text parameter (or a list that is not a number) is a category axis, with the runs of
  a category spread a little so that they do not hide each other.
- heatmap.png, for a grid over two parameters: the geometric mean (errors span decades)
  of the completed runs' (ok or limit_exceeded) peak error in each cell, over its random draws;
  cells whose runs all failed are hatched, and a cell names how many of its runs failed or
  exceeded a limit.
"""

import json
import math
from pathlib import Path

import numpy as np
from matplotlib import colormaps
from matplotlib.cm import ScalarMappable
from matplotlib.colors import LogNorm, Normalize
from matplotlib.figure import Figure
from matplotlib.ticker import NullFormatter
from matplotlib.transforms import blended_transform_factory

from drake_mm.viz.plots import save_png

METRICS = (("final_task_error_norm", "o", "final error"), ("peak_task_error_norm", "^", "peak error"))
VIOLATION = (("max_position_limit_violation", "o", "beyond a position limit"),)
STATUS_MARKERS = {"failed": ("x", "tab:red"), "error": ("X", "k"), "invalid": ("D", "0.45"),
                  "interrupted": ("s", "tab:orange"), "limit_exceeded": ("P", "tab:purple")}
MAX_LEGEND_VALUES = 8   # more values of the colouring parameter get a colour bar
# Runs that ran to their end and have errors to draw (a limit_exceeded run's numbers are all there).
COMPLETED = ("ok", "limit_exceeded")


def spans_decades(values, ratio: float = 10.0) -> bool:
    """Positive, finite values whose largest is at least `ratio` times their smallest."""
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    return len(v) > 1 and bool(np.all(v > 0)) and v.max() >= ratio * v.min()


def axis_values(column) -> tuple[np.ndarray, list[str] | None]:
    """(x, category labels): numbers as they are, a list-valued parameter by its first entry
    when it is a number; otherwise category indices 0, 1, ... and their labels."""
    column = np.asarray(column)
    if column.dtype.kind in "fiu":
        return column.astype(float), None
    try:
        return np.array([json.loads(v)[0] if v.startswith("[") else float(v) for v in column], float), None
    except (ValueError, TypeError, IndexError, KeyError):
        labels = list(dict.fromkeys(str(v) for v in column))
        return np.array([labels.index(str(v)) for v in column], float), labels


def _safe(name: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in name)


def _jitter(x, categories, seed=0):
    """Category positions spread by up to ±0.15 (deterministic), numbers unchanged."""
    if categories is None:
        return x
    return x + np.random.default_rng(seed).uniform(-0.15, 0.15, len(x))


def error_figure(table: dict, param: str, color_by: str | None, metrics=METRICS,
                 ylabel: str = "task error norm [m, rad]", what: str = "Task error") -> Figure:
    """The task error of every run against `param`, coloured by `color_by` (or other `metrics`:
    (column, marker, name) each)."""
    fig = Figure(figsize=(8.6, 4.2))
    fig.subplots_adjust(left=0.1, right=0.66, bottom=0.14, top=0.86)
    ax = fig.subplots()
    status = np.asarray(table["status"], str)
    ok = np.isin(status, COMPLETED)
    x, categories = axis_values(table[param])
    xs = _jitter(x, categories)
    values = np.concatenate([np.asarray(table[m], float)[ok] for m, _, _ in metrics])
    shown = ok & np.isfinite(np.asarray(table[metrics[0][0]], float))

    # The colouring: discrete values get a legend, many get a colour bar.
    colors, legend_groups, mappable = np.full(len(x), "C0", dtype=object), [], None
    if color_by is not None:
        c, c_categories = axis_values(table[color_by])
        distinct = list(dict.fromkeys(c[ok].tolist()))
        if len(distinct) <= MAX_LEGEND_VALUES:
            for k, value in enumerate(distinct):
                label = c_categories[int(value)] if c_categories else f"{value:g}"
                colors[c == value] = f"C{k % 10}"
                legend_groups.append((f"{color_by} = {label}", f"C{k % 10}"))
        else:
            norm = LogNorm() if spans_decades(c[ok]) else Normalize()
            norm.autoscale(c[ok])
            cmap = colormaps["viridis"]
            colors = np.empty(len(c), dtype=object)
            colors[:] = [tuple(cmap(norm(v))) for v in c]
            mappable = ScalarMappable(norm=norm, cmap=cmap)
    for metric, marker, name in metrics:
        y = np.asarray(table[metric], float)
        filled = marker == "o"
        pick = np.nonzero(shown & np.isfinite(y))[0]
        if len(pick):
            ax.scatter(xs[pick], y[pick], marker=marker, s=28 if filled else 22, linewidths=1.0,
                       facecolors=list(colors[pick]) if filled else "none", edgecolors=list(colors[pick]))
        ax.scatter([], [], marker=marker, c="0.3" if filled else "none", edgecolors="0.3", label=name)
        over = shown & np.isfinite(y) & (status == "limit_exceeded")
        if filled and over.any():   # crossed out: it ran, but beyond a limit
            ax.scatter(xs[over], y[over], marker="x", s=44, color=STATUS_MARKERS["limit_exceeded"][1], zorder=4,
                       label=f"limit_exceeded ({over.sum()}): its errors, crossed out")
    for label, color in legend_groups:
        ax.scatter([], [], marker="s", c=color, label=label)
    # Runs without an error: their own markers on the top edge (x in data, y in axes coordinates).
    top = blended_transform_factory(ax.transData, ax.transAxes)
    for state in sorted(set(status[~ok])):
        marker, color = STATUS_MARKERS.get(state, ("*", "k"))
        pick = status == state
        ax.scatter(xs[pick], np.full(pick.sum(), 1.0), transform=top, marker=marker, color=color, s=40,
                   clip_on=False, zorder=5, label=f"{state} ({pick.sum()}): no error, on the top edge")
    if spans_decades(values):
        ax.set_yscale("log")
    if categories is None and spans_decades(x, 30.0):
        ax.set_xscale("log")
        ax.xaxis.set_minor_formatter(NullFormatter())   # (minor labels collide)
    if categories is not None:
        ax.set_xticks(range(len(categories)), categories, fontsize=7, rotation=20 if len(categories) > 4 else 0)
    if mappable is not None:
        fig.colorbar(mappable, ax=ax, label=color_by, location="left", pad=0.12)
    entry = np.asarray(table[param])
    first = entry.dtype.kind not in "fiu" and categories is None and str(entry[0]).startswith("[")
    ax.set_xlabel(param + (" (first entry)" if first else ""))
    ax.set_ylabel(ylabel)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0), framealpha=0.85)
    ax.set_title(f"{what} vs {param}" + (f", coloured by {color_by}" if color_by else ""), fontsize=10, pad=14)
    return fig


def _cell_key(column: np.ndarray, value):
    """A grid value as `column` (load_table's) holds it: a number in a number column, else the
    text results.csv wrote (lists as JSON); None when it cannot be there."""
    if column.dtype.kind in "fiu":
        return float(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else None
    if column.dtype.kind == "b":
        return bool(value) if isinstance(value, bool) else None
    return json.dumps(value) if isinstance(value, list) else "" if value is None else str(value)


def heatmap_values(table: dict, pa: str, va: list, pb: str, vb: list, metric: str = "peak_task_error_norm"):
    """(geometric mean of `metric` over the completed runs of each cell, runs per cell, failed runs
    per cell (no error to count), limit_exceeded runs per cell (counted in the mean))."""
    col_a, col_b = np.asarray(table[pa]), np.asarray(table[pb])
    keys_a, keys_b = [_cell_key(col_a, v) for v in va], [_cell_key(col_b, v) for v in vb]
    logs = [[[] for _ in vb] for _ in va]
    runs, failed, over = (np.zeros((len(va), len(vb)), int) for _ in range(3))
    status = np.asarray(table["status"], str)
    y = np.asarray(table[metric], float)
    for i in range(len(status)):
        a, b = col_a[i].item(), col_b[i].item()
        if a not in keys_a or b not in keys_b:
            continue
        ia, ib = keys_a.index(a), keys_b.index(b)
        runs[ia, ib] += 1
        if status[i] in COMPLETED and np.isfinite(y[i]) and y[i] > 0:
            logs[ia][ib].append(math.log(y[i]))
            over[ia, ib] += status[i] == "limit_exceeded"
        else:
            failed[ia, ib] += 1
    mean = np.array([[math.exp(np.mean(c)) if c else math.nan for c in row] for row in logs])
    return mean, runs, failed, over


def heatmap_figure(table: dict, pa: str, va: list, pb: str, vb: list) -> Figure:
    mean, runs, failed, over = heatmap_values(table, pa, va, pb, vb)
    fig = Figure(figsize=(6.4, 4.8))
    fig.subplots_adjust(left=0.2, right=0.86, bottom=0.14, top=0.87)
    ax = fig.subplots()
    finite = mean[np.isfinite(mean)]
    norm = LogNorm(finite.min(), finite.max()) if spans_decades(finite, 3.0) else None
    im = ax.imshow(np.ma.masked_invalid(mean), origin="lower", aspect="auto", cmap="viridis", norm=norm)
    draws = int(runs.max()) if runs.size else 1
    for ia in range(len(va)):
        for ib in range(len(vb)):
            if not np.isfinite(mean[ia, ib]):
                ax.add_patch(_hatched(ib, ia))
                ax.text(ib, ia, "all failed" if runs[ia, ib] else "no runs", ha="center", va="center", fontsize=7)
                continue
            text = f"{mean[ia, ib]:.1e}" + (f"\n{failed[ia, ib]}/{runs[ia, ib]} failed" if failed[ia, ib] else "") + (
                f"\n{over[ia, ib]}/{runs[ia, ib]} beyond a limit" if over[ia, ib] else "")
            ax.text(ib, ia, text, ha="center", va="center", fontsize=7, color="w")
    ax.set_xticks(range(len(vb)), [str(v) for v in vb], fontsize=7)
    ax.set_yticks(range(len(va)), [str(v) for v in va], fontsize=7)
    ax.set_xlabel(pb)
    ax.set_ylabel(pa)
    average = f"geometric mean of {draws} draws per cell" if draws > 1 else "one run per cell"
    fig.colorbar(im, ax=ax, label="peak task error norm")
    ax.set_title(f"Peak task error over {pa} × {pb}\n({average}; hatched: every run failed)", fontsize=9)
    return fig


def _hatched(x, y):
    from matplotlib.patches import Rectangle
    return Rectangle((x - 0.5, y - 0.5), 1, 1, fill=False, hatch="xx", edgecolor="tab:red", lw=0)


def plot_sweep(out_dir, spec, table: dict, save=save_png) -> list[Path]:
    """error_vs_<parameter>.png for every parameter, heatmap.png for a grid over two.

    Args:
        spec: the SweepSpec (its parameters, and the grid's values for the heat map).
        table: load_table's columns (sweep/table.py).
        save: `save(fig, path)` writes one PNG (default: plots.save_png, atomic).
    """
    out_dir = Path(out_dir)
    if not table or not len(table.get("status", [])):
        return []
    params = [p for p in spec.parameters if p in table]
    paths = []
    with np.errstate(all="ignore"):
        for p in params:
            others = [o for o in params if o != p]
            paths.append(save(error_figure(table, p, others[0] if others else None),
                              out_dir / f"error_vs_{_safe(p)}.png"))
            violation = np.asarray(table.get(VIOLATION[0][0], []), float)
            if np.nanmax(violation, initial=0.0) > 0:
                paths.append(save(error_figure(table, p, others[0] if others else None, VIOLATION,
                                               "max. position limit violation [m, rad]", "Limit violation"),
                                  out_dir / f"limit_violation_vs_{_safe(p)}.png"))
        if len(spec.grid) == 2:
            (pa, va), (pb, vb) = spec.grid.items()
            paths.append(save(heatmap_figure(table, pa, list(va), pb, list(vb)), out_dir / "heatmap.png"))
    return paths

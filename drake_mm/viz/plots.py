"""The plots of a run, from its log.npz alone: written by every run, redrawn and overlaid by
`drake-mm plot OUT_DIR [OUT_DIR ...]` (cli/plot).

| file | what |
|---|---|
| `overview.png` | one page: the plane view, ‖r̃‖ on a log axis, η and τ |
| `task.png` | per task row: r against r_d, the reference rate ṙ_d, the error r̃ (Figure 2) |
| `plane.png` | the floor seen from above: base path with heading arrows, end-effector path, reference |
| `actuators.png` | η and τ per actuator, with their limits |
| `joints.png` | q and q̇ per coordinate |
| `wheels.png` | wheel speeds and torques (a differential drive with wheel_radius and axle_track) |
| `constraint.png` | \\|Aᵀq̇\\| per wheel constraint on a log axis (none for an omnidirectional base) |

and, for one run, `posture_error.png` (the paper's Figure 2: r̃ per row) and, formulation
contact, `wheel_slip.png`. The figures are plot_figures'; Matplotlib is used through `Figure`
and the Agg canvas directly: importing this module never selects a backend for anyone else.
"""

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from drake_mm.io import atomic_io
from drake_mm.viz.plot_data import RunData
from drake_mm.viz.plot_figures import actuators_figure, constraint_figure, joints_figure, overview_figure, plane_figure, task_figure, wheels_figure

DPI = 110
PLOT_FILES = ("overview.png", "task.png", "plane.png", "actuators.png", "joints.png", "wheels.png",
              "constraint.png")


def save_png(fig: Figure, path: Path) -> Path:
    """Writes `fig` to `path` atomically (atomic_io: a temporary name beside it, then a rename that
    replaces a symbolic link rather than writing through it)."""
    path = Path(path)
    FigureCanvasAgg(fig)
    with atomic_io.atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=DPI, format="png")
    return path


FIGURES = {"overview.png": overview_figure, "task.png": task_figure, "plane.png": plane_figure,
           "actuators.png": actuators_figure, "joints.png": joints_figure, "wheels.png": wheels_figure,
           "constraint.png": constraint_figure}


def _applies(name: str, runs: list[RunData]) -> bool:
    if name == "wheels.png":
        return any("wheel_speeds" in r.log for r in runs)
    if name == "constraint.png":
        residuals = [r.log.get("constraint_residual", np.zeros((0, 0))) for r in runs]   # a log may have none
        return any(res.ndim == 2 and res.shape[1] > 0 for res in residuals)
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


def _stacked(rows: int, height: float, title: str, draw) -> Figure:
    """`rows` axes above each other sharing t, each drawn by draw(k, ax) with a zero line and a grid."""
    fig = Figure(figsize=(7, height))
    axes = np.atleast_1d(fig.subplots(rows, 1, sharex=True))
    for k, ax in enumerate(axes):
        draw(k, ax)
        ax.axhline(0.0, color="0.6", lw=0.8)
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def plot_posture_error(out_dir: Path, t, error, names, units, title: str) -> Path:
    """The paper's Figure 2: each task-error component r̃ = r_d − r over time."""
    def draw(k, ax):
        ax.plot(t, error[:, k] if len(t) else [], color="C0")
        ax.set_ylabel(f"{names[k]} error [{units[k]}]")
    return save_png(_stacked(len(names), 1.9 * len(names) + 0.6, title, draw), Path(out_dir) / "posture_error.png")


def plot_wheel_slip(out_dir: Path, t, lateral, longitudinal, title: str) -> Path:
    """Formulation contact: each wheel's contact-point slip velocity, across and along its rolling."""
    def draw(row, ax):
        values = (lateral, longitudinal)[row]
        for k, side in enumerate(("left", "right")):
            ax.plot(t, values[:, k] if len(t) else [], color=f"C{k}", label=f"{side} wheel")
        ax.set_ylabel(f"{('lateral', 'longitudinal')[row]} slip [m/s]")
        if row == 0:
            ax.legend(fontsize=8)
    return save_png(_stacked(2, 4.4, title, draw), Path(out_dir) / "wheel_slip.png")

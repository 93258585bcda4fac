"""What a run leaves behind: summary.json, log.npz, posture_error.png, replay.html.

Each file is written atomically (drake_mm.atomic_io): a temporary name in the
output directory, then a rename, so a full disk or an interruption never leaves
half a file, and a symbolic link at the final name is replaced, not followed.
"""

import json
from pathlib import Path

import numpy as np

from drake_mm import atomic_io

SUMMARY = "summary.json"


def _json_safe(value):
    """Non-finite numbers as null (JSON has no NaN), numpy scalars as Python ones."""
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not np.isfinite(value):
        return None
    return value


def summary_json(summary: dict) -> str:
    """The summary as strict JSON: never a NaN literal, which most JSON readers reject."""
    return json.dumps(_json_safe(summary), indent=2, sort_keys=True, allow_nan=False) + "\n"


def write_summary(out_dir: Path, summary: dict) -> Path:
    return atomic_io.write_text(Path(out_dir) / SUMMARY, summary_json(summary))


def write_log(out_dir: Path, log: dict) -> Path:
    path = Path(out_dir) / "log.npz"
    with atomic_io.atomic_path(path) as tmp, open(tmp, "wb") as f:   # a file object: numpy adds no suffix
        np.savez_compressed(f, **log)
    return path


def _figure(rows: int, height: float):
    """A Matplotlib Figure on no backend (plots.save_png draws it with Agg): nothing global is selected."""
    from matplotlib.figure import Figure
    fig = Figure(figsize=(7, height))
    return fig, np.atleast_1d(fig.subplots(rows, 1, sharex=True))


def plot_posture_error(out_dir: Path, t, error, names, units, title: str) -> Path:
    """The paper's Figure 2: each task-error component r̃ = r_d − r over time."""
    from drake_mm.plots import save_png

    fig, axes = _figure(len(names), 1.9 * len(names) + 0.6)
    for k, ax in enumerate(axes):
        ax.plot(t, error[:, k] if len(t) else [], color="C0")
        ax.axhline(0.0, color="0.6", lw=0.8)
        ax.set_ylabel(f"{names[k]} error [{units[k]}]")
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(title)
    fig.tight_layout()
    return save_png(fig, Path(out_dir) / "posture_error.png")


def plot_wheel_slip(out_dir: Path, t, lateral, longitudinal, title: str) -> Path:
    """Formulation contact: each wheel's contact-point slip velocity, across and along its rolling."""
    from drake_mm.plots import save_png

    fig, axes = _figure(2, 4.4)
    for ax, values, what in zip(axes, (lateral, longitudinal), ("lateral", "longitudinal")):
        for k, side in enumerate(("left", "right")):
            ax.plot(t, values[:, k] if len(t) else [], color=f"C{k}", label=f"{side} wheel")
        ax.axhline(0.0, color="0.6", lw=0.8)
        ax.set_ylabel(f"{what} slip [m/s]")
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(title)
    fig.tight_layout()
    return save_png(fig, Path(out_dir) / "wheel_slip.png")


def write_replay(out_dir: Path, meshcat) -> Path:
    return atomic_io.write_text(Path(out_dir) / "replay.html", meshcat.StaticHtml())

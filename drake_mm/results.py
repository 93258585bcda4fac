"""What a run leaves behind: summary.json, log.npz, posture_error.png, replay.html."""

import json
from pathlib import Path

import numpy as np


def write_summary(out_dir: Path, summary: dict) -> Path:
    path = out_dir / "summary.json"
    path.write_text(json.dumps(summary, indent=2, sort_keys=True) + "\n")
    return path


def write_log(out_dir: Path, log: dict) -> Path:
    path = out_dir / "log.npz"
    np.savez_compressed(path, **log)
    return path


def plot_posture_error(out_dir: Path, t, error, names, units, title: str) -> Path:
    """The paper's Figure 2: each task-error component r̃ = r_d − r over time."""
    import matplotlib
    matplotlib.use("Agg")   # files only; never needs a display
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(names), 1, sharex=True, figsize=(7, 1.9 * len(names) + 0.6))
    for k, ax in enumerate(np.atleast_1d(axes)):
        ax.plot(t, error[:, k] if len(t) else [], color="C0")
        ax.axhline(0.0, color="0.6", lw=0.8)
        ax.set_ylabel(f"{names[k]} error [{units[k]}]")
        ax.grid(True, alpha=0.3)
    np.atleast_1d(axes)[-1].set_xlabel("t [s]")
    fig.suptitle(title)
    fig.tight_layout()
    path = out_dir / "posture_error.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_replay(out_dir: Path, meshcat) -> Path:
    path = out_dir / "replay.html"
    path.write_text(meshcat.StaticHtml())
    return path

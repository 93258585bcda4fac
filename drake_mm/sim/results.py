"""The data files a run leaves behind: summary.json, log.npz, replay.html (the plots: viz/plots.py).

Each file is written atomically (drake_mm.io.atomic_io): a temporary name in the
output directory, then a rename, so a full disk or an interruption never leaves
half a file, and a symbolic link at the final name is replaced, not followed.
"""

import json
from pathlib import Path

import numpy as np

from drake_mm.io import atomic_io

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


def write_replay(out_dir: Path, meshcat) -> Path:
    return atomic_io.write_text(Path(out_dir) / "replay.html", meshcat.StaticHtml())

"""Sampling a per-step trajectory at other times: the replay's frames and a log's resampling.

A run is recorded once per integrator step; the replay draws it at a frame rate and a
positive `log_period` saves it at a sample period. Both interpolate q by cubic Hermite
with the logged q̇, exact at the steps.
"""

import math

import numpy as np


def sample_times(t0: float, t_end: float, period: float) -> np.ndarray:
    """t0, t0 + P, ... ≤ t_end, and t_end itself (the final state is always kept)."""
    count = int(math.floor((t_end - t0) / period + 1e-9)) + 1
    times = t0 + period * np.arange(count)
    if t_end - times[-1] > 1e-9 * max(1.0, abs(t_end)):
        times = np.append(times, t_end)
    return times


def distinct_times(t) -> np.ndarray:
    """Mask keeping the first of samples at (numerically) the same time, e.g. a step cut
    short by an event at its end, so interpolation never divides by a zero interval."""
    t = np.asarray(t)
    return np.concatenate([[True], np.diff(t) > 1e-12 * np.maximum(1.0, np.abs(t[1:]))])


def hermite_basis(s):
    """The cubic Hermite basis (h00, h10, h01, h11) at local times s ∈ [0, 1]."""
    return 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2


def hermite(t, x, xdot, times) -> np.ndarray:
    """Cubic Hermite interpolation of the rows x (with derivatives xdot) at `times`."""
    k = np.clip(np.searchsorted(t, times, side="right") - 1, 0, len(t) - 2)
    h = (t[k + 1] - t[k])[:, None]
    h00, h10, h01, h11 = hermite_basis(((times - t[k]) / h[:, 0])[:, None])
    return h00 * x[k] + h10 * h * xdot[k] + h01 * x[k + 1] + h11 * h * xdot[k + 1]

"""The default gains of the task-error dynamics ë + K1 ė + K0 e = 0, defined once.

K0 = 16 (1/s²) and K1 = 8 (1/s) per task coordinate make s² + 8 s + 16 = (s + 4)²: the
error decays critically damped, with a double pole at −4 1/s (on the paper's line the
error from a velocity mismatch ė0 is ė0 t e^{−4t}, peaking at |ė0|/(4e) when t = 1/4 s).
Every controller, task and scenario default takes these numbers from here.
"""

DEFAULT_K0 = 16.0   # 1/s², stiffness of each task coordinate's error dynamics
DEFAULT_K1 = 8.0    # 1/s, damping: 2 √K0, critically damped
DEFAULT_NULL_SPACE_DAMPING = 10.0   # 1/s, on η in the null space of B; 0 lets null-space motion drift


def default_gains(size: int) -> dict[str, list[float]]:
    """{"K0": [16.0] * size, "K1": [8.0] * size}: the defaults for `size` task coordinates
    (e.g. a controller config for a robot whose task has 6 rows)."""
    return {"K0": [DEFAULT_K0] * size, "K1": [DEFAULT_K1] * size}


__all__ = ["DEFAULT_K0", "DEFAULT_K1", "DEFAULT_NULL_SPACE_DAMPING", "default_gains"]

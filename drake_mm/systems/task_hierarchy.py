"""Each task's gains in a hierarchy, with their defaults.

The hierarchy's one check, `check_priority_tasks`, is the scenario layer's
(drake_mm/scenario/validation.py): the loader (which names the file and the field) and the
task-priority controller (built from code) both call it, so a hierarchy is accepted or
refused the same way whichever way it came in.
"""

import numpy as np

from drake_mm.scenario.controller_config import per_coordinate
from drake_mm.scenario.controller_defaults import DEFAULT_K0, DEFAULT_K1


def task_gains(task) -> tuple[np.ndarray, np.ndarray]:
    """(K0, K1) of one task, one per index: the task's own (a number: that value for each), else
    the defaults (16, 8)."""
    k = len(task.indices)
    K0 = per_coordinate(DEFAULT_K0 if task.K0 is None else task.K0, k)
    K1 = per_coordinate(DEFAULT_K1 if task.K1 is None else task.K1, k)
    return K0, K1


__all__ = ["task_gains"]

"""A task hierarchy's one check, and each task's gains with their defaults.

Both the scenario loader (which names the file and the field) and the task-priority
controller (built from code) check a list of PriorityTask with `check_priority_tasks`,
so a hierarchy is accepted or refused the same way whichever way it came in.
"""

import numpy as np

from drake_mm.systems.controller_defaults import DEFAULT_K0, DEFAULT_K1
from drake_mm.systems.controllers import TASK_SOURCES
from drake_mm.io.errors import InputError
from drake_mm.io.typed_yaml import require_finite


def check_priority_tasks(tasks, n: int, p: int, source: str = "<tasks>", field: str = "controller.priority") -> None:
    """Checks named levels over rows of r (source "task") or coordinates of q ("configuration").

    Each task needs a unique, non-empty name (a configuration task's input port is named
    after it), a known source, distinct indices in range (0..p−1 for rows of the task
    vector r, 0..n−1 for coordinates of q), and, where given, one positive finite gain
    and one finite target per index. An empty list is valid (no hierarchy).

    Raises:
        InputError(source, "<field>[i].<name|source|indices|K0|K1|target>", problem).
    """
    names = set()
    for i, task in enumerate(tasks):
        f = f"{field}[{i}]"
        if not task.name or task.name in names:
            raise InputError(source, f"{f}.name", f"expected a unique, non-empty name, got {task.name!r}")
        names.add(task.name)
        if task.source not in TASK_SOURCES:
            raise InputError(source, f"{f}.source", f"unknown source {task.source!r}; expected one of "
                             f"{list(TASK_SOURCES)}")
        bound = p if task.source == "task" else n
        what = "rows of the task vector r" if task.source == "task" else "coordinates of q"
        indices = list(task.indices)
        if not indices or len(set(indices)) != len(indices) or min(indices) < 0 or max(indices) >= bound:
            raise InputError(source, f"{f}.indices", f"expected distinct {what} in 0..{bound - 1}, got {indices}")
        for gains in ("K0", "K1"):
            if getattr(task, gains) is not None:
                require_finite(getattr(task, gains), source, f"{f}.{gains}", size=len(indices), positive=True)
        if task.target is not None:
            require_finite(task.target, source, f"{f}.target", size=len(indices))


def task_gains(task) -> tuple[np.ndarray, np.ndarray]:
    """(K0, K1) of one task, one per index: the task's own, else the defaults (16, 8)."""
    k = len(task.indices)
    K0 = np.full(k, DEFAULT_K0) if task.K0 is None else np.asarray(task.K0, float)
    K1 = np.full(k, DEFAULT_K1) if task.K1 is None else np.asarray(task.K1, float)
    return K0, K1


__all__ = ["check_priority_tasks", "task_gains"]

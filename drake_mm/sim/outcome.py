"""How a run ends, decided in one place for every runner (run.run_closed_loop, teleop).

* "interrupted": Ctrl-C or (under the CLI, drake_mm.io.interrupts) SIGTERM.
* "failed": the physics or the integrator gave up. Drake reports that as RuntimeError (a
  step below the minimum step size, the error control giving up, or RunMonitor's
  EventStatus.Failed for a non-finite state); a mass matrix that turns singular raises
  numpy's LinAlgError. The run's results are written and the run ends normally.
* "error": anything else, e.g. a TypeError in a LeafSystem. That is a bug, not physics: the
  results computed so far are written all the same, and the exception is raised again so
  that nobody takes it for a diverging robot.

Both "failed" and "error" keep the full traceback (`traceback.txt` beside the results), since
the first line of a Drake message rarely says which system raised.
"""

from __future__ import annotations

import contextlib
import dataclasses
import traceback as traceback_module
from pathlib import Path

import numpy as np

from drake_mm.io import atomic_io, interrupts
from drake_mm.io.errors import one_line

RUN_FAILURES = (RuntimeError, np.linalg.LinAlgError)
TRACEBACK = "traceback.txt"


@dataclasses.dataclass
class RunOutcome:
    status: str = "ok"                     # ok | interrupted | failed | error (teleop adds stopped)
    reason: str = ""
    error: BaseException | None = None     # what ended a failed or erroneous run
    traceback: str = ""                    # its full traceback, for traceback.txt

    @property
    def exception(self) -> str | None:
        """The type name of `error` (the summary's "exception"), None if the run raised nothing."""
        return None if self.error is None else type(self.error).__name__

    def record(self, status: str, reason: str, error: BaseException) -> None:
        """Records `error` as the end of the run; a traceback recorded before (a failed run whose
        log then could not be gathered) stays first in `traceback`."""
        self.status, self.reason, self.error = status, reason, error
        self.traceback += ("\n" if self.traceback else "") + "".join(traceback_module.format_exception(error))

    def raise_if_bug(self) -> None:
        """Raises `error` again (its traceback kept) when the run ended in a bug."""
        if self.status == "error":
            raise self.error


def _first_line(error: BaseException) -> str:
    text = str(error).strip()
    return text.splitlines()[0] if text else type(error).__name__


@contextlib.contextmanager
def guarded(outcome: RunOutcome | None = None):
    """Runs the block (the simulator's AdvanceTo) and records how it ended in the RunOutcome it yields.

    A bug is recorded, not raised here: the caller writes the results first, then calls
    `outcome.raise_if_bug()`.
    """
    outcome = RunOutcome() if outcome is None else outcome
    try:
        yield outcome
    except KeyboardInterrupt:
        outcome.status, outcome.reason = "interrupted", interrupts.reason()
    except RUN_FAILURES as e:
        reason = f"a mass matrix became singular ({e})" if isinstance(e, np.linalg.LinAlgError) else _first_line(e)
        outcome.record("failed", reason, e)
    except Exception as e:   # a bug: kept for the caller to raise once the results are safe
        outcome.record("error", bug_reason(e), e)
    if outcome.status != "interrupted" and interrupts.requested():
        # A signal that arrived while shielded, or whose KeyboardInterrupt was raised inside a Python
        # callback of the C++ simulator (a LeafSystem, the monitor) and came back as another error.
        outcome.status, outcome.reason = "interrupted", interrupts.reason()


def bug_reason(error: BaseException) -> str:
    return f"{type(error).__name__} (a bug, not the physics): {one_line(_first_line(error))}"


def write_traceback(out_dir: Path, outcome: RunOutcome) -> Path | None:
    """`out_dir`/traceback.txt (atomically) for a run that raised, and the path on the exception
    (`traceback_path`); else removes an earlier run's copy and returns None."""
    path = Path(out_dir) / TRACEBACK
    if not outcome.traceback:
        atomic_io.remove(path)
        return None
    atomic_io.write_text(path, outcome.traceback)
    outcome.error.drake_mm_traceback = path
    return path


def traceback_path(error: BaseException) -> Path | None:
    """Where write_traceback saved `error`'s traceback, if it did (for the CLI's one-line message)."""
    return getattr(error, "drake_mm_traceback", None)

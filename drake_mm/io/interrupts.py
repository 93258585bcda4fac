"""Ctrl-C, SIGTERM and SIGHUP as one clean stop, raised once, never while results are written.

Python turns SIGINT into KeyboardInterrupt wherever the interpreter happens to
be, so a second Ctrl-C (or the first one during the writing of results) used
to tear a half-written output and print a traceback, and SIGTERM (`kill`,
`timeout`) and SIGHUP (the terminal closed) ended the process with no output at
all. `install()` (called once by the CLI, in the main thread) routes the three
signals to one handler that raises
`KeyboardInterrupt` the first time, while `shielded()` is not active, and only
records every later signal. Code that writes results runs under `shielded()`
and asks `requested()` afterwards.
"""

from __future__ import annotations

import contextlib
import signal
import threading

SIGNAL_NAMES = {signal.SIGINT: "Ctrl-C", signal.SIGTERM: "SIGTERM", signal.SIGHUP: "SIGHUP"}
# What reason() says for each: a closed terminal is the usual SIGHUP, and says why the run stopped.
REASONS = {signal.SIGINT: "interrupted by the user (Ctrl-C)", signal.SIGTERM: "interrupted by SIGTERM",
           signal.SIGHUP: "interrupted by SIGHUP (its terminal closed)"}

_state = {"installed": False, "received": None, "raised": False, "shield": 0, "previous": {}}


def _handler(signum, frame):
    first = _state["received"] is None
    if first:
        _state["received"] = signum
    if _state["shield"] or _state["raised"]:
        return   # recorded; the code that is writing results finishes first
    _state["raised"] = True
    raise KeyboardInterrupt(SIGNAL_NAMES.get(signum, str(signum)))


def install() -> None:
    """Handles SIGINT, SIGTERM and SIGHUP as above (a no-op outside the main thread).

    A SIGHUP the process was started ignoring stays ignored: under `nohup` a closed terminal
    must not stop the run.
    """
    if threading.current_thread() is not threading.main_thread():
        return
    previous = {}
    for signum in SIGNAL_NAMES:
        previous[signum] = signal.getsignal(signum)
        if not (signum == signal.SIGHUP and previous[signum] is signal.SIG_IGN):
            signal.signal(signum, _handler)
    _state.update(installed=True, received=None, raised=False, shield=0, previous=previous)


def uninstall() -> None:
    """Puts back the handlers install() found."""
    if _state["installed"] and threading.current_thread() is threading.main_thread():
        for signum, handler in _state["previous"].items():
            signal.signal(signum, signal.SIG_DFL if handler is None else handler)
    _state.update(installed=False, received=None, raised=False, shield=0, previous={})


def requested() -> bool:
    """Whether a stop signal has arrived since install()."""
    return _state["received"] is not None


def reason() -> str:
    """'interrupted by the user (Ctrl-C)', 'interrupted by SIGTERM' or 'interrupted by SIGHUP (...)'."""
    return REASONS.get(_state["received"], REASONS[signal.SIGINT])


@contextlib.contextmanager
def shielded():
    """Signals arriving inside the block are recorded, not raised (results are being written)."""
    _state["shield"] += 1
    try:
        yield
    finally:
        _state["shield"] -= 1


__all__ = ["install", "uninstall", "requested", "reason", "shielded"]

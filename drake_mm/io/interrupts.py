"""Ctrl-C and SIGTERM as one clean stop, raised once, never while results are written.

Python turns SIGINT into KeyboardInterrupt wherever the interpreter happens to
be, so a second Ctrl-C (or the first one during the writing of results) used
to tear a half-written output and print a traceback, and SIGTERM (`kill`,
`timeout`) ended the process with no output at all. `install()` (called once by
the CLI, in the main thread) routes both signals to one handler that raises
`KeyboardInterrupt` the first time, while `shielded()` is not active, and only
records every later signal. Code that writes results runs under `shielded()`
and asks `requested()` afterwards.
"""

from __future__ import annotations

import contextlib
import signal
import threading

SIGNAL_NAMES = {signal.SIGINT: "Ctrl-C", signal.SIGTERM: "SIGTERM"}

_state = {"installed": False, "received": None, "raised": False, "shield": 0}


def _handler(signum, frame):
    first = _state["received"] is None
    if first:
        _state["received"] = signum
    if _state["shield"] or _state["raised"]:
        return   # recorded; the code that is writing results finishes first
    _state["raised"] = True
    raise KeyboardInterrupt(SIGNAL_NAMES.get(signum, str(signum)))


def install() -> None:
    """Handles SIGINT and SIGTERM as above (a no-op outside the main thread)."""
    if threading.current_thread() is not threading.main_thread():
        return
    signal.signal(signal.SIGINT, _handler)
    signal.signal(signal.SIGTERM, _handler)
    _state.update(installed=True, received=None, raised=False, shield=0)


def uninstall() -> None:
    if _state["installed"] and threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.default_int_handler)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
    _state.update(installed=False, received=None, raised=False, shield=0)


def requested() -> bool:
    """Whether a stop signal has arrived since install()."""
    return _state["received"] is not None


def reason() -> str:
    """'interrupted by the user (Ctrl-C)' or 'interrupted by SIGTERM'."""
    signum = _state["received"]
    if signum == signal.SIGTERM:
        return "interrupted by SIGTERM"
    return "interrupted by the user (Ctrl-C)"


@contextlib.contextmanager
def shielded():
    """Signals arriving inside the block are recorded, not raised (results are being written)."""
    _state["shield"] += 1
    try:
        yield
    finally:
        _state["shield"] -= 1


__all__ = ["install", "uninstall", "requested", "reason", "shielded"]

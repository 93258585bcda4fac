"""Files written as trusted tools write them, and an output directory one run owns.

Every file goes to a temporary name in its own directory and is renamed over
the final name with `os.replace`: a reader sees the old file or the new one,
never half of one, and a full disk or an interruption leaves the old file
intact. `rename` replaces a symbolic link itself rather than writing through
it, so a link planted at `summary.json` cannot redirect the write elsewhere.

`OutputDir` checks that a directory can be written *before* anything is
computed, and holds an exclusive `flock` on `<dir>/.drake_mm.lock` so that two
runs into the same directory cannot interleave their files.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import os
import re
import stat
import tempfile
from pathlib import Path

from drake_mm.io.errors import InputError

LOCK_NAME = ".drake_mm.lock"
# What atomic_path's mkstemp names look like: .<final name>.<8 random characters>.tmp
_TEMP_NAME = re.compile(r"\..+\.[A-Za-z0-9_]{8}\.tmp")


class OutputError(InputError):
    """An output path that cannot be used (not a directory, not writable, in use)."""


@contextlib.contextmanager
def atomic_path(path: str | Path):
    """Yields a temporary path beside `path`; on success it replaces `path` (atomically).

    On any exception (a full disk, Ctrl-C) the temporary file is removed and
    `path` is left as it was.
    """
    path = Path(path)
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as e:
        raise _naming(e, path) from None
    os.close(fd)
    try:
        yield Path(tmp)
        with open(tmp, "rb+") as f:   # durable before it becomes visible
            os.fsync(f.fileno())
        os.chmod(tmp, 0o644 & ~_umask())
        os.replace(tmp, path)
    except BaseException as e:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        if isinstance(e, OSError):
            raise _naming(e, path) from None
        raise


def _naming(e: OSError, path: Path) -> OSError:
    """The error of writing `path`, naming it: a write into an open file raises ENOSPC or EFBIG (`ulimit -f`)
    with no file name ('[Errno 28] No space left on device'), and mkstemp's names the temporary file."""
    if e.errno is None:
        return e
    return OSError(e.errno, e.strerror, str(path))   # the errno's subclass (PEP 3151)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_bytes(path: str | Path, data: bytes) -> Path:
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def write_text(path: str | Path, text: str) -> Path:
    return write_bytes(path, text.encode("utf-8"))


def remove(path: str | Path) -> None:
    """Removes a file (or a link: never its target) if it is there."""
    with contextlib.suppress(FileNotFoundError):
        os.unlink(path)


def check_output_dir(path: str | Path, option: str = "--out") -> Path:
    """Creates `path` if needed and proves it writable (a real file is created and removed).

    Raises:
        OutputError naming the option: a path that is a file, a parent that is one,
        a directory that cannot be written (read-only, no permission, full).
    """
    path = Path(path)
    if path.is_symlink() and not path.is_dir():
        raise OutputError(option, str(path), "is a dangling symbolic link; expected a directory")
    if path.exists() and not path.is_dir():
        raise OutputError(option, str(path), "exists and is not a directory; expected a directory (new or "
                          "existing) for the results")
    try:
        _make_dirs(path)
    except OSError as e:
        raise OutputError(option, str(path), f"cannot be created ({e.strerror or e}); expected a directory "
                          "path whose parents are directories you can write") from None
    try:
        fd, tmp = tempfile.mkstemp(dir=path, prefix=".drake_mm-write-test.")
        os.close(fd)
        os.unlink(tmp)
    except OSError as e:
        raise OutputError(option, str(path), f"is not writable ({e.strerror or e}); expected a directory you "
                          "can write") from None
    return path


def _make_dirs(path: Path) -> list[Path]:
    """mkdir -p; returns the directories it created, deepest last."""
    missing = [p for p in [path, *path.parents] if not p.exists()][::-1]
    path.mkdir(parents=True, exist_ok=True)
    return missing


class OutputDir:
    """An output directory, checked and locked for one writer (use as a context manager).

    The lock is `flock` on a file inside the directory: it is released when the
    process ends, however it ends, so a killed run never leaves a stale lock.
    """

    def __init__(self, path: str | Path, option: str = "--out"):
        path = Path(path)
        self._created = [p for p in [path, *path.parents] if not p.exists()][::-1]
        self.path = check_output_dir(path, option)
        self._option = option
        self._fd = None

    def acquire(self) -> "OutputDir":
        lock = self.path / LOCK_NAME
        try:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC, 0o644)
        except OSError as e:
            raise OutputError(self._option, str(self.path), f"cannot hold its lock file {LOCK_NAME} "
                              f"({e.strerror or e}); expected a directory you can write") from None
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            os.close(fd)
            raise OutputError(self._option, str(lock), "is not a regular file; expected drake-mm's lock file")
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as e:
            os.close(fd)
            if e.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                raise OutputError(self._option, str(self.path), "is in use by another drake-mm run; expected "
                                  "another --out, or wait until that run ends") from None
            raise
        self._fd = fd
        # Temporary files of a writer that was killed (SIGKILL, power loss); ours alone now.
        for stale in self.path.glob(".*.tmp"):
            if _TEMP_NAME.fullmatch(stale.name) and not stale.is_dir():
                remove(stale)
        return self

    def release(self) -> None:
        if self._fd is not None:
            os.close(self._fd)   # closing drops the flock
            self._fd = None

    def discard(self) -> None:
        """Releases the lock and removes what this object created (for a run that never started)."""
        self.release()
        remove(self.path / LOCK_NAME)
        for directory in reversed(self._created):
            with contextlib.suppress(OSError):
                directory.rmdir()   # only if empty

    def __enter__(self) -> "OutputDir":
        return self.acquire() if self._fd is None else self

    def __exit__(self, *exc) -> None:
        self.release()


__all__ = ["OutputError", "OutputDir", "atomic_path", "write_bytes", "write_text", "remove", "check_output_dir"]

"""Keeps numba's on-disk cache of the kernels consistent with their sources.

numba keys a cached function on its own source file only, but a compiled kernel carries the code
of every kernel it calls, and those live in other `kernels_*.py` files: editing `svd_rows` would
leave the cached `resolved_acceleration` running the old one. So on first import this drops all
cached kernels when the combined digest of the kernel sources differs from the one recorded in
the cache directory; the next call recompiles (`kernels.warm_up` does it up front).
"""

import hashlib
import os
from pathlib import Path

from numba import njit

_STAMP = "drake_mm_kernel_sources.sha256"


@njit(cache=True)
def _probe():
    """Never called: its dispatcher tells where numba caches this directory's kernels."""
    return 0


def sources_digest() -> str:
    """sha256 over the text of every kernel module (the .py files of this package), in name order."""
    digest = hashlib.sha256()
    for path in sorted(Path(__file__).parent.glob("*.py")):
        digest.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()


def drop_stale_cache() -> bool:
    """Removes the cached kernels when their sources changed since they were cached; True if it did.
    A cache directory it cannot write is left as it is (numba then compiles in memory)."""
    cache = Path(_probe.stats.cache_path)
    stamp = cache / _STAMP
    digest = sources_digest()
    try:
        if stamp.read_text() == digest:
            return False
    except OSError:
        pass
    try:
        for entry in cache.glob("*.nb[ic]"):
            entry.unlink(missing_ok=True)
        tmp = stamp.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(digest)
        tmp.replace(stamp)
    except OSError:
        return False
    return True


DROPPED_AT_IMPORT = drop_stale_cache()   # whether this process found (and dropped) a stale cache

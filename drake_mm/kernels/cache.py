"""numba's on-disk cache of the kernels, keyed on the sources of all of them.

numba keys a cached function on its own source file only, but a compiled kernel carries the code
of every kernel it calls, and those live in the other modules of this package: editing `svd_rows`
(linalg.py) would leave a cached `resolved_acceleration` (control.py) running the old one. So every
kernel is defined with `cached_njit`: numba's own cache, in numba's own places, with the source
stamp numba compares when it loads a kernel replaced by a digest of every kernel module. A
kernel's first call in a process loads its cached code only if it was saved under the digest of
the sources as they are now; else it compiles and overwrites that entry, which is numba's own
handling of a stale index. Nothing is deleted, and importing changes no cached file (numba only
makes sure, when a kernel is defined, that its cache directory exists and is writable);
`kernels.warm_up` compiles or loads every kernel up front.
"""

import functools
import hashlib
from pathlib import Path

from numba import njit
from numba.core.caching import (CompileResultCacheImpl, FunctionCache, InTreeCacheLocator, UserProvidedCacheLocator,
                                UserWideCacheLocator)

_KERNELS_DIR = Path(__file__).parent


@functools.cache   # once per process: every kernel asks for it (45 of them, 14 ms each measured)
def sources_digest() -> str:
    """sha256 over the text of every kernel module (the .py files of this package), in name order."""
    digest = hashlib.sha256()
    for path in sorted(_KERNELS_DIR.glob("*.py")):
        digest.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()


class _AllKernelSourcesStamp:
    """A locator's source stamp: the digest of every kernel module instead of the function's own file."""

    def get_source_stamp(self):
        return sources_digest()


# numba's locators in numba's order (NUMBA_CACHE_DIR, else __pycache__ beside the file when writable,
# else the user's cache directory), each with the stamp above.
class _UserProvidedLocator(_AllKernelSourcesStamp, UserProvidedCacheLocator):
    pass


class _InTreeLocator(_AllKernelSourcesStamp, InTreeCacheLocator):
    pass


class _UserWideLocator(_AllKernelSourcesStamp, UserWideCacheLocator):
    pass


class _KernelCacheImpl(CompileResultCacheImpl):
    _locator_classes = [_UserProvidedLocator, _InTreeLocator, _UserWideLocator]


class _KernelCache(FunctionCache):
    _impl_class = _KernelCacheImpl


def cached_njit(function):
    """`numba.njit(cache=True)` whose cache entry is valid only for the current text of every kernel module."""
    dispatcher = njit(function)
    # What njit(cache=True) does (Dispatcher.enable_caching), with the cache keyed on all kernel sources.
    dispatcher._cache = _KernelCache(dispatcher.py_func)
    return dispatcher

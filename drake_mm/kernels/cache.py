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

An install may be read-only (a system site-packages, a container image, a read-only bind mount):
numba's own `cache=True` then refuses to define the function at all ("no locator available") when
no cache directory is writable, and with a writable home it compiles into ~/.cache/numba although
the install holds a cache that setup.sh built for exactly these sources (~30 s instead of ~3 s).
So a read-only directory that already holds this kernel's entry for the current digest is used as
it is (loaded from, never written), after the writable places and before the user-wide one; where
there is neither, the kernel is compiled in memory for this process, with one warning saying how
to keep it.
"""

import functools
import hashlib
import inspect
import os
import sys
import warnings
from pathlib import Path

from numba import njit
from numba.core import config
from numba.core.caching import (CompileResultCacheImpl, FunctionCache, IndexDataCacheFile, InTreeCacheLocator,
                                UserProvidedCacheLocator, UserWideCacheLocator)

_KERNELS_DIR = Path(__file__).parent


class KernelCacheWarning(UserWarning):
    """The kernels are compiled in memory: no cache directory can be written and none holds them."""


@functools.cache   # once per process: every kernel asks for it (45 of them, 14 ms each measured)
def sources_digest() -> str:
    """sha256 over the text of every kernel module (the .py files of this package), in name order."""
    digest = hashlib.sha256()
    for path in sorted(_KERNELS_DIR.glob("*.py")):
        digest.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()


class _AllKernelSourcesStamp:
    """A locator's source stamp: the digest of every kernel module instead of the function's own file."""

    read_only = False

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


def _index_name(py_func) -> str:
    """The name of numba's index file for `py_func` (CacheImpl.get_filename_base + '.nbi')."""
    modname = os.path.splitext(os.path.basename(inspect.getfile(py_func)))[0]
    fullname = f"{modname}.{py_func.__qualname__}".replace("<", "").replace(">", "")
    return (f"{fullname}-{py_func.__code__.co_firstlineno}.py{sys.version_info[0]}{sys.version_info[1]}"
            f"{getattr(sys, 'abiflags', '')}.nbi")


class _Prebuilt:
    """A cache directory that cannot be written but holds this kernel's entry saved under the current
    digest (setup.sh's warm-up in a checkout that is now read-only): loaded from, never written."""

    read_only = True

    def ensure_cache_path(self):
        if not os.path.isdir(self.get_cache_path()):
            raise OSError(f"{self.get_cache_path()} is not a directory")

    @classmethod
    def from_function(cls, py_func, py_file):
        if not os.path.exists(py_file):
            return None
        self = cls(py_func, py_file)
        if isinstance(self, UserProvidedCacheLocator) and not config.CACHE_DIR:
            return None
        index = IndexDataCacheFile(self.get_cache_path(), _index_name(py_func)[:-len(".nbi")],
                                   self.get_source_stamp())
        try:
            # {} when the file is missing, from another numba version or saved under another digest.
            return self if index._load_index() else None
        except Exception:   # noqa: BLE001  (an unreadable or truncated index is no cache to use)
            return None


class _PrebuiltUserProvidedLocator(_Prebuilt, _UserProvidedLocator):
    pass


class _PrebuiltInTreeLocator(_Prebuilt, _InTreeLocator):
    pass


class _PrebuiltUserWideLocator(_Prebuilt, _UserWideLocator):
    pass


class _KernelCacheImpl(CompileResultCacheImpl):
    _locator_classes = [_UserProvidedLocator, _InTreeLocator, _PrebuiltUserProvidedLocator, _PrebuiltInTreeLocator,
                        _UserWideLocator, _PrebuiltUserWideLocator]


class _KernelCache(FunctionCache):
    _impl_class = _KernelCacheImpl

    def _save_overload(self, sig, data):
        # A signature the prebuilt cache lacks is compiled for this process only: its directory is read-only.
        if not self._impl.locator.read_only:
            super()._save_overload(sig, data)


def _has_locator(py_func) -> bool:
    source = inspect.getfile(py_func)
    return any(cls.from_function(py_func, source) is not None for cls in _KernelCacheImpl._locator_classes)


_warned_in_memory = False


def _warn_in_memory(py_func) -> None:
    global _warned_in_memory
    if _warned_in_memory:
        return
    _warned_in_memory = True
    places = [*([config.CACHE_DIR] if config.CACHE_DIR else []), str(_KERNELS_DIR / "__pycache__"),
              UserWideCacheLocator(py_func, inspect.getfile(py_func)).get_cache_path().rsplit(os.sep, 1)[0]]
    # lineno 0: the default formatter then prints no source line, so this is one line on stderr.
    warnings.warn_explicit(
        f"drake_mm's numba kernels are compiled in memory for this process (~30 s, every run): no cache "
        f"directory is writable ({', '.join(places)}) and none holds them; set NUMBA_CACHE_DIR to a writable "
        "directory to compile them once", KernelCacheWarning, str(_KERNELS_DIR / "cache.py"), 0,
        module=__name__)


def cached_njit(function):
    """`numba.njit(cache=True)` whose cache entry is valid only for the current text of every kernel module,
    loaded from a read-only prebuilt cache when there is one, compiled in memory when nothing can hold it."""
    dispatcher = njit(function)
    if not _has_locator(dispatcher.py_func):
        _warn_in_memory(dispatcher.py_func)
        return dispatcher
    # What njit(cache=True) does (Dispatcher.enable_caching), with the cache keyed on all kernel sources.
    dispatcher._cache = _KernelCache(dispatcher.py_func)
    return dispatcher

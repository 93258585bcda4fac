"""A .npz archive read as an input: each array's shape and type from its .npy header before any
array is decompressed, the arrays read only once they fit the cap.

`np.load` of a .npz allocates each array as its header says, then reads into it: a 7 MB log.npz of
well-compressed 25M-row arrays allocated more than 3 GB before anything could look at a shape.
A .npy member starts with a short header (magic, version, `{'descr', 'fortran_order', 'shape'}`);
reading it decompresses a few hundred bytes. What the headers say is checked against the archive
(each array's bytes must be what its member holds) and against the cap of its kind of file
(drake_mm/io/file_access.py FILE_CAPS) before `read_npz` decompresses a byte more.
"""

from __future__ import annotations

import math
import os
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.lib import format as npy_format

from drake_mm.io.errors import InputError, one_line_error
from drake_mm.io.file_access import FILE_CAPS, file_problem, size_problem


_HEADER_READERS = {(1, 0): npy_format.read_array_header_1_0, (2, 0): npy_format.read_array_header_2_0}


@dataclass(frozen=True)
class ArrayHeader:
    """What a .npy header says of its array."""
    shape: tuple
    dtype: np.dtype

    @property
    def nbytes(self) -> int:
        return math.prod(self.shape) * self.dtype.itemsize


def npz_headers(path: str | Path, kind: str = "log", rerun: str = "") -> dict[str, ArrayHeader]:
    """{array name: its header} of a .npz archive, every array still compressed.

    Args:
        kind: the FILE_CAPS entry the archive is (its file and its arrays decompressed are capped).
        rerun: appended to problems of a damaged archive (how to get a good one again).

    Raises:
        InputError naming the file (and the array): not a regular file, not a zip, a member that is
        not a .npy array or holds Python objects, a header that does not match its member, beyond the cap.
    """
    what = FILE_CAPS[kind].what
    try:
        info = os.stat(path)
    except OSError as e:
        raise InputError(path, "", f"cannot be read ({e.strerror or e}); expected a {what}") from None
    problem = file_problem(info, what) or size_problem(kind, info.st_size)
    if problem:
        raise InputError(path, "", problem)
    if not zipfile.is_zipfile(path):
        raise InputError(path, "", f"is not a .npz archive (a zip of .npy arrays); expected a {what}{rerun}")
    headers = {}
    try:
        with zipfile.ZipFile(path) as archive:
            for member in archive.infolist():
                name = member.filename[:-len(".npy")] if member.filename.endswith(".npy") else None
                if name is None:
                    raise InputError(path, member.filename, f"is not a .npy array; expected a {what}{rerun}")
                with archive.open(member) as f:
                    try:
                        version = npy_format.read_magic(f)
                        if version not in _HEADER_READERS:   # 3.0: utf-8 field names, which no log has
                            raise ValueError(f".npy format version {version[0]}.{version[1]}, expected 1.0 or 2.0")
                        shape, _, dtype = _HEADER_READERS[version](f)
                        start = f.tell()
                    except ValueError as e:
                        raise InputError(path, name, f"has no readable .npy header ({one_line_error(e)}); "
                                         f"expected a {what}{rerun}") from None
                if dtype.hasobject:
                    raise InputError(path, name, f"holds Python objects (dtype {dtype}, pickled data, which is never "
                                     f"loaded); expected numbers or text: a {what}{rerun}")
                header = ArrayHeader(tuple(shape), dtype)
                if header.nbytes != member.file_size - start:
                    raise InputError(path, name, f"says shape {header.shape} of {dtype} ({header.nbytes} bytes) but "
                                     f"holds {member.file_size - start} bytes; expected a {what}{rerun}")
                headers[name] = header
    except (zipfile.BadZipFile, zipfile.LargeZipFile, OSError, EOFError, NotImplementedError) as e:
        raise InputError(path, "", f"is a damaged .npz archive ({one_line_error(e)}); expected a {what}{rerun}") \
            from None
    total = sum(h.nbytes for h in headers.values())
    problem = size_problem(kind, total, "decompresses to")
    if problem:
        raise InputError(path, "", problem)
    return headers


def read_npz(path: str | Path, kind: str = "log", rerun: str = "") -> dict[str, np.ndarray]:
    """Every array of a .npz archive whose headers `npz_headers` accepted (call that first)."""
    try:
        with np.load(path, allow_pickle=False) as f:
            return {k: f[k] for k in f.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as e:
        raise InputError(path, "", f"cannot be read ({one_line_error(e)}); expected a {FILE_CAPS[kind].what}"
                         f"{rerun}") from None


__all__ = ["ArrayHeader", "npz_headers", "read_npz"]

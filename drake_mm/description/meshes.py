"""Visual meshes in a format Drake's Meshcat draws: STL files converted once to Wavefront OBJ.

Drake's Meshcat draws .obj, .gltf and .dae meshes and skips every other kind with a warning,
so a robot whose visuals are all .stl (PAL's TIAGo in example-robot-data) is drawn as nothing
at all. `drawable_mesh` turns such a file into an .obj in drake_mm's mesh cache
(`file_access.mesh_cache_root`, outside the source tree and site-packages), named by the hash
of the STL's bytes: converted on first use, read from the cache after that, written atomically
(a temporary name, then `os.replace`), so two processes converting the same file at once both
end with a whole file. A cache root that cannot be created or written falls back to a private
temporary directory of this process.

The STL is read with trimesh (binary and ASCII, a binary file whose header starts with `solid`,
several solids in one ASCII file), which also merges the duplicated corners of STL's separate
triangles, so the OBJ is a third of the STL's size. The OBJ has no normals and no material:
three.js's OBJLoader then shades each triangle flat, and Drake's Meshcat colours it with the
URDF visual's <material>, as it does any .obj without an .mtl.
"""

from __future__ import annotations

import hashlib
import io
import os
import re
from pathlib import Path

from drake_mm.io import atomic_io
from drake_mm.io.errors import InputError
from drake_mm.io.file_access import mesh_cache_dirs, mesh_cache_fallback, mesh_cache_root, read_capped

DRAWN_SUFFIXES = (".obj", ".gltf", ".dae")   # what Drake's Meshcat draws (it embeds, and skips, the rest)
CONVERTED_SUFFIXES = (".stl",)   # what drawable_mesh converts to .obj
# Part of each cache key: a change of how the OBJ is written gets new cache files, never a stale one.
FORMAT_VERSION = b"drake_mm stl->obj 1"
OBJ_DIGITS = 7   # significant digits of a vertex coordinate: 0.1 um on a 1 m robot


_CONVERTED: dict[tuple, Path] = {}   # (real path, mtime, size, cache root) of an STL -> its .obj, this process


class MeshConversionError(ValueError):
    """A mesh file drake_mm was to convert but cannot read; the message says what and what is expected."""


def needs_conversion(path: str | Path) -> bool:
    return Path(path).suffix.lower() in CONVERTED_SUFFIXES


def drawable_mesh(path: str | Path) -> Path:
    """The .obj converted from `path` if it is an .stl (see the module doc), else `path` itself.

    Raises:
        MeshConversionError: the file cannot be read, or holds no triangles.
    """
    path = Path(path)
    if not needs_conversion(path):
        return path
    try:
        stat = path.stat()
        # A robot's file is parsed several times per load (checks, each plant): hash each STL once.
        key = (os.path.realpath(path), stat.st_mtime_ns, stat.st_size, mesh_cache_root())
        if key in _CONVERTED and _CONVERTED[key].is_file():
            return _CONVERTED[key]
        data = read_capped(path, "mesh")
    except OSError as e:
        raise MeshConversionError(f"cannot be read ({e.strerror})") from None
    except InputError as e:
        raise MeshConversionError(e.problem) from None
    _CONVERTED[key] = _cached_or_converted(path, data)
    return _CONVERTED[key]


def _cached_or_converted(path: Path, data: bytes) -> Path:
    """The cache's .obj for the STL bytes `data` (of `path`), converted and written if not there yet."""
    stem = re.sub(r"[^A-Za-z0-9_.-]", "_", path.stem)[:40]
    name = f"{stem}-{hashlib.sha256(FORMAT_VERSION + data).hexdigest()[:32]}.obj"
    for directory in mesh_cache_dirs():
        cached = directory / name
        if cached.is_file() and not cached.is_symlink():
            return cached
    text = stl_to_obj(data)   # a third of the STL's size: within the mesh cap when the STL is
    root = mesh_cache_root()
    try:
        root.mkdir(parents=True, exist_ok=True)
        return atomic_io.write_text(root / name, text)
    except OSError:
        return atomic_io.write_text(mesh_cache_fallback() / name, text)


def _check_stl_size(data: bytes) -> None:
    """A binary STL is an 80-byte header, a uint32 triangle count and 50 bytes per triangle: a count
    that does not fit the file's size is refused before a reader allocates arrays from it (a header
    claiming 4e9 triangles in a 200-byte file). An ASCII STL starts with 'solid' (so may a binary one,
    whose count then fits) and holds no more triangles than its text."""
    count = int.from_bytes(data[80:84], "little") if len(data) >= 84 else None
    if count is not None and len(data) == 84 + 50 * count:
        return
    if data.lstrip()[:5].lower() == b"solid":
        return
    said = (f"as binary STL it says {count} triangles, {84 + 50 * count} bytes, but it has {len(data)} bytes"
            if count is not None else f"it has {len(data)} bytes, fewer than a binary STL's 84-byte header")
    raise MeshConversionError(f"is not an STL file ({said}, and it is not ASCII STL text, which starts with "
                              "'solid'); expected a binary or ASCII STL file")


def stl_to_obj(data: bytes) -> str:
    """The Wavefront OBJ text (vertices merged, no normals, no material) of a binary or ASCII STL.

    Raises:
        MeshConversionError: no triangles could be read from `data`.
    """
    import trimesh   # here: a process that only reads the cache never imports it (~1 s)

    _check_stl_size(data)
    try:
        mesh = trimesh.load(io.BytesIO(data), file_type="stl", force="mesh")
    except Exception as e:   # noqa: BLE001  (whatever a reader of arbitrary bytes raises: the file is bad)
        raise MeshConversionError(f"is not a readable STL file ({type(e).__name__}: {e})") from None
    if len(mesh.faces) == 0:
        raise MeshConversionError("holds no triangles; expected a binary or ASCII STL file")
    return trimesh.exchange.obj.export_obj(mesh, include_normals=False, include_color=False,
                                           include_texture=False, write_texture=False, digits=OBJ_DIGITS,
                                           header=None)

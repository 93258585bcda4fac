"""What a robot description may read: files under its own directory and the packages it names.

An arm file (URDF/SDFormat) names meshes, and a Wavefront .obj names material
libraries (`mtllib`) that name textures; Drake's Meshcat reads all of these and
embeds their bytes in replay.html and in what it sends to live viewers. So a
mesh whose .obj says `mtllib /home/me/.ssh/id_rsa` would publish that file. Before
anything is built, every file a description reaches is resolved (symbolic links
included) and must lie under one of its roots:

- the directory of the description file (the current directory for text),
- models/ of drake_mm (`package://drake_mm/...`),
- the directory of each package the description lists in `arm_model.packages`.

A package that a file's URLs name but the description does not list may resolve
to an ancestor directory of the arm file (drake_mm/model/arm_file.py); its files are
readable only where they also lie under one of the roots above. drake_mm's own mesh cache
(`mesh_cache_root`: the .obj files it converts a description's .stl visuals to, see
drake_mm/description/meshes.py) is readable too: drake_mm wrote every file in it, from a
mesh that was itself under the roots when it was converted. Every referenced
file must exist; otherwise an InputError names the field and the file (the description
layer raises it as a DescriptionError). The functions take the description's source and
roots, not the description: this module sits below the description layer.

Every kind of file drake_mm reads has a size cap, all of them in `FILE_CAPS` below: a file
beyond its cap is refused before it is read (a 108 MB URDF took minutes of parsing, a 300 MB
STL 2.2 GB of memory and a 421 MB replay.html), in one line naming the file, its size, the
cap and, where a larger file can be right, the environment variable that raises it.
"""

from __future__ import annotations

import atexit
import json
import math
import os
import shutil
import stat
import tempfile
from dataclasses import dataclass
from pathlib import Path

from drake_mm.io.errors import InputError

# Texture statements of a Wavefront .mtl: the file name is the last word.
_MTL_FILE_STATEMENTS = ("map_ka", "map_kd", "map_ks", "map_ns", "map_d", "map_bump", "bump", "disp", "decal",
                        "refl", "norm", "map_pr", "map_pm", "map_ps", "map_ke")
_MB = 2 ** 20


@dataclass(frozen=True)
class FileCap:
    """The size cap of one kind of input file."""
    what: str             # the kind of file, as a message names it
    max_bytes: int        # the default cap
    env: str | None       # the variable (in MB) that raises it, where a larger file can be right


# What real files weigh, for scale: a description or scenario ~5 kB, TIAGo's URDF 120 kB, its largest
# mesh 4 MB, the paper example's log.npz 40 kB (its arrays 60 kB), a 1000-run sweep table ~500 kB.
FILE_CAPS = {
    "yaml": FileCap("YAML input (description, scenario or sweep)", 256 * 1024, None),
    "robot_file": FileCap("URDF or SDFormat file", 16 * _MB, "DRAKE_MM_MAX_ROBOT_FILE_MB"),
    "mesh": FileCap("mesh file (.obj, .stl, .dae, .gltf, a material library or texture)", 64 * _MB,
                    "DRAKE_MM_MAX_MESH_MB"),
    "sweep_table": FileCap("sweep table (results.csv)", 64 * _MB, "DRAKE_MM_MAX_SWEEP_TABLE_MB"),
    # of the file and of its arrays decompressed (drake_mm/io/npz_read.py)
    "log": FileCap("run log (log.npz)", 1024 * _MB, "DRAKE_MM_MAX_LOG_MB"),
    "summary": FileCap("run summary (summary.json)", 1 * _MB, None),
}


def _size_text(size: float) -> str:
    return f"{size / 1024:.0f} kB" if size < _MB else f"{size / _MB:.1f} MB"


def cap_bytes(kind: str) -> int:
    """The cap of `kind` (a key of FILE_CAPS): its default, or its environment variable's MB.

    Raises:
        InputError naming the variable when it is not a positive number.
    """
    cap = FILE_CAPS[kind]
    text = os.environ.get(cap.env, "") if cap.env else ""
    if not text.strip():
        return cap.max_bytes
    try:
        megabytes = float(text)
    except ValueError:
        megabytes = math.nan
    if not (math.isfinite(megabytes) and megabytes > 0):
        raise InputError(f"${cap.env}", "", f"is {text!r}; expected a positive number of MB (the cap of a {cap.what})")
    return int(megabytes * _MB)


def size_problem(kind: str, size: int, measured: str = "is") -> str | None:
    """Why a file of `size` bytes of `kind` is refused (the problem of an InputError), None if it is not.

    Args:
        measured: what `size` is of the file, e.g. 'decompresses to' (an archive's contents).
    """
    limit = cap_bytes(kind)
    if size <= limit:
        return None
    cap = FILE_CAPS[kind]
    fix = f" (set {cap.env} to a larger number of MB to raise the cap)" if cap.env else ""
    return f"{measured} {_size_text(size)}; expected a {cap.what} of at most {_size_text(limit)}{fix}"


def file_problem(info: os.stat_result, what: str) -> str | None:
    """Why a path with this stat cannot be read as a file: a directory, a FIFO, socket or device."""
    if stat.S_ISDIR(info.st_mode):
        return f"is a directory; expected a {what}"
    if not stat.S_ISREG(info.st_mode):
        return f"is not a regular file (a FIFO, socket or device, whose read may block); expected a {what}"
    return None


def read_capped(path, kind: str, field: str = "") -> bytes:
    """The bytes of a regular file of `kind`, read once and never more than its cap.

    Raises:
        InputError naming the file (and `field`): missing, not a regular file, beyond its cap, unreadable.
    """
    what = FILE_CAPS[kind].what
    try:
        info = os.stat(path)
    except FileNotFoundError:
        raise InputError(path, field, f"file does not exist; expected a {what}") from None
    except OSError as e:
        raise InputError(path, field, f"cannot be read ({e.strerror or e}); expected a readable {what}") from None
    problem = file_problem(info, what) or size_problem(kind, info.st_size)
    if problem:
        raise InputError(path, field, problem)
    limit = cap_bytes(kind)
    try:
        with open(path, "rb") as f:
            data = f.read(limit + 1)
    except OSError as e:
        raise InputError(path, field, f"cannot be read ({e.strerror or e}); expected a readable {what}") from None
    if len(data) > limit:   # it grew since the stat
        raise InputError(path, field, size_problem(kind, len(data)))
    return data


_MESH_CACHE_FALLBACK: dict[Path, Path] = {}   # a cache root that could not be written -> this process's temp dir


def _real(path) -> Path:
    return Path(os.path.realpath(path))


def mesh_cache_root() -> Path:
    """Where drake_mm keeps the meshes it converts for drawing: $XDG_CACHE_HOME/drake_mm/meshes, else
    ~/.cache/drake_mm/meshes (the XDG base directory rule): outside the source tree and site-packages."""
    base = os.environ.get("XDG_CACHE_HOME", "")
    # XDG: a relative XDG_CACHE_HOME is invalid and ignored.
    base = Path(base) if base and Path(base).is_absolute() else Path.home() / ".cache"
    return base / "drake_mm" / "meshes"


def mesh_cache_fallback() -> Path:
    """A private temporary directory (one per process and cache root) for when the cache root cannot
    be created or written (a read-only home, a file in its place), removed when the process exits:
    Meshcat embeds a mesh's bytes when it is drawn, so nothing reads the files later."""
    root = mesh_cache_root()
    if root not in _MESH_CACHE_FALLBACK:
        _MESH_CACHE_FALLBACK[root] = Path(tempfile.mkdtemp(prefix="drake_mm_meshes_"))
        atexit.register(shutil.rmtree, _MESH_CACHE_FALLBACK[root], ignore_errors=True)
    return _MESH_CACHE_FALLBACK[root]


def mesh_cache_dirs() -> list[Path]:
    """The directories this process keeps converted meshes in: the cache root, and its fallback once used."""
    root = mesh_cache_root()
    return [root, _MESH_CACHE_FALLBACK[root]] if root in _MESH_CACHE_FALLBACK else [root]


def description_dir(source: str | None) -> Path:
    """The real directory of a description file; the current directory for one given as text."""
    if source and Path(source).is_file():
        return _real(Path(source).parent)
    return _real(Path.cwd())


def roots(source: str | None, models_dir: Path, packages=()) -> list[Path]:
    """The directories a description may read: its own, models/ (package drake_mm), and each
    of `packages` ((name, directory) pairs, e.g. arm_model.resolved_packages)."""
    return [description_dir(source), _real(models_dir), *(_real(directory) for _, directory in packages)]


def check_under_roots(path, source, allowed: list[Path], field: str, named_as: str) -> Path:
    """The real path of `path`, if it exists and lies under one of `allowed` (see roots).

    Raises:
        InputError naming `source` and `field`.
    """
    real = _real(path)
    if not any(real == r or r in real.parents for r in allowed):
        raise InputError(source, field, f"{named_as!r} resolves to {str(real)!r}, outside the directories a "
                         f"description may read {[str(r) for r in allowed]}; expected a file under the "
                         "description's directory or a package it names (arm_model.packages)")
    try:
        info = os.stat(real)
    except OSError:
        raise InputError(source, field, f"{named_as!r}: file {str(real)!r} does not exist; expected an existing "
                         "file") from None
    problem = file_problem(info, "file")
    if problem:
        raise InputError(source, field, f"{named_as!r}: {str(real)!r} {problem}")
    return real


def referenced_files(mesh: Path) -> list[str]:
    """The files a mesh file names: an .obj's mtllib, an .mtl's textures, a .gltf's buffers and images."""
    suffix = mesh.suffix.lower()
    if suffix not in (".obj", ".mtl", ".gltf"):
        return []
    text = read_capped(mesh, "mesh").decode("utf-8", errors="replace")
    if suffix == ".gltf":
        try:
            data = json.loads(text)
        except ValueError:
            return []
        uris = [item.get("uri") for key in ("buffers", "images") for item in data.get(key, []) if isinstance(item, dict)]
        return [u for u in uris if isinstance(u, str) and not u.startswith("data:")]
    names = []
    for line in text.splitlines():
        words = line.split("#", 1)[0].split()
        if not words:
            continue
        keyword = words[0].lower()
        if suffix == ".obj" and keyword == "mtllib":
            names.extend(words[1:])
        elif suffix == ".mtl" and keyword in _MTL_FILE_STATEMENTS and len(words) > 1:
            names.append(words[-1])
    return names


def check_mesh(path: Path, source, allowed: list[Path], field: str, named_as: str) -> None:
    """The mesh and every file it reaches (mtllib, textures) exist under `allowed` or in drake_mm's
    mesh cache (a converted mesh)."""
    allowed = [*allowed, *(_real(d) for d in mesh_cache_dirs())]
    todo, seen = [(path, named_as)], set()
    while todo:
        current, name = todo.pop()
        real = check_under_roots(current, source, allowed, field, name)
        if real in seen:
            continue
        seen.add(real)
        # Every file Meshcat may embed (a .stl or .dae too, a texture), before anything reads it.
        problem = size_problem("mesh", real.stat().st_size)
        if problem:
            raise InputError(source, field, f"{name!r} ({str(real)!r}) {problem}")
        try:
            names = referenced_files(real)
        except InputError as e:
            raise InputError(source, field, f"{name!r} cannot be scanned ({e.problem})") from None
        except OSError as e:
            raise InputError(source, field, f"{name!r} cannot be scanned ({e.strerror or e}); expected a readable "
                             "mesh file") from None
        for ref in names:
            ref_path = Path(ref) if Path(ref).is_absolute() else real.parent / ref
            todo.append((ref_path, f"{ref} (named in {real.name})"))


__all__ = ["FILE_CAPS", "FileCap", "cap_bytes", "size_problem", "file_problem", "read_capped", "description_dir", "roots", "check_under_roots", "check_mesh", "referenced_files", "mesh_cache_root",
           "mesh_cache_fallback", "mesh_cache_dirs"]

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
to an ancestor directory of the arm file (drake_mm/arm_file.py); its files are
readable only where they also lie under one of the roots above. Every referenced
file must exist; otherwise a DescriptionError names the field and the file.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

# Texture statements of a Wavefront .mtl: the file name is the last word.
_MTL_FILE_STATEMENTS = ("map_ka", "map_kd", "map_ks", "map_ns", "map_d", "map_bump", "bump", "disp", "decal",
                        "refl", "norm", "map_pr", "map_pm", "map_ps", "map_ke")
# Beyond this a mesh-side file is not scanned for references (and is refused): no model needs it.
MAX_SCANNED_BYTES = 64 * 1024 * 1024


def _real(path) -> Path:
    return Path(os.path.realpath(path))


def package_dirs(description, models_dir: Path) -> dict[str, Path]:
    """{package name: its real directory}: drake_mm (models/) and arm_model.packages (resolved)."""
    arm = description.arm_model
    pairs = arm.resolved_packages if arm is not None else []
    return {"drake_mm": _real(models_dir), **{name: _real(directory) for name, directory in pairs}}


def description_dir(description) -> Path:
    source = description.source
    if source and Path(source).is_file():
        return _real(Path(source).parent)
    return _real(Path.cwd())   # a description given as text: paths are relative to the current directory


def roots(description, models_dir: Path) -> list[Path]:
    return [description_dir(description), *package_dirs(description, models_dir).values()]


def check_under_roots(path, description, models_dir: Path, field: str, named_as: str) -> Path:
    """The real path of `path`, if it exists and lies under one of the description's roots."""
    from drake_mm.description import DescriptionError
    real = _real(path)
    allowed = roots(description, models_dir)
    if not any(real == r or r in real.parents for r in allowed):
        raise DescriptionError(description.source, field, f"{named_as!r} resolves to {str(real)!r}, outside the "
                               f"directories a description may read {[str(r) for r in allowed]}; expected a file "
                               "under the description's directory or a package it names (arm_model.packages)")
    if not real.is_file():
        raise DescriptionError(description.source, field, f"{named_as!r}: file {str(real)!r} does not exist; "
                               "expected an existing file")
    return real


def referenced_files(mesh: Path) -> list[str]:
    """The files a mesh file names: an .obj's mtllib, an .mtl's textures, a .gltf's buffers and images."""
    suffix = mesh.suffix.lower()
    if suffix not in (".obj", ".mtl", ".gltf"):
        return []
    if mesh.stat().st_size > MAX_SCANNED_BYTES:
        raise ValueError(f"is larger than {MAX_SCANNED_BYTES // 2**20} MB")
    text = mesh.read_bytes().decode("utf-8", errors="replace")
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


def check_mesh(path: Path, description, models_dir: Path, field: str, named_as: str) -> None:
    """The mesh and every file it reaches (mtllib, textures) exist under the description's roots."""
    from drake_mm.description import DescriptionError
    todo, seen = [(path, named_as)], set()
    while todo:
        current, name = todo.pop()
        real = check_under_roots(current, description, models_dir, field, name)
        if real in seen:
            continue
        seen.add(real)
        try:
            names = referenced_files(real)
        except (OSError, ValueError) as e:
            raise DescriptionError(description.source, field, f"{name!r} cannot be scanned ({e}); expected a "
                                   "readable mesh file") from None
        for ref in names:
            ref_path = Path(ref) if Path(ref).is_absolute() else real.parent / ref
            todo.append((ref_path, f"{ref} (named in {real.name})"))


def check_plant_geometry(plant, scene_graph, instances, description, models_dir: Path, field: str) -> None:
    """Every Mesh / Convex of the parsed arm passes check_mesh."""
    from pydrake.geometry import Convex, Mesh
    inspector = scene_graph.model_inspector()
    for instance in instances:
        for index in plant.GetBodyIndices(instance):
            body = plant.get_body(index)
            for gid in plant.GetVisualGeometriesForBody(body) + plant.GetCollisionGeometriesForBody(body):
                shape = inspector.GetShape(gid)
                if isinstance(shape, (Mesh, Convex)) and shape.source().is_path():
                    mesh = Path(shape.source().path())
                    check_mesh(mesh, description, models_dir, field, f"{mesh.name} (a mesh of {body.name()!r})")


__all__ = ["package_dirs", "roots", "check_under_roots", "check_mesh", "check_plant_geometry",
           "referenced_files"]

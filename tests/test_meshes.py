"""STL visuals drawn: converted once to .obj in drake_mm's mesh cache (drake_mm/description/meshes.py),
the URDF's visuals pointed at them (drake_mm/model/arm_file.py), the cache allowed by the file-access
rules (drake_mm/io/file_access.py) and falling back to a temporary directory when it cannot be written."""

import json
import os
import shutil
import struct
import tempfile
from pathlib import Path

import numpy as np
import pytest
from pydrake.geometry import Mesh, Role
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.framework import DiagramBuilder
from test_file_access import _robot as file_access_robot

from drake_mm.description.meshes import MeshConversionError, drawable_mesh
from drake_mm.description.types import DescriptionError
from drake_mm.io.file_access import mesh_cache_dirs, mesh_cache_root
from drake_mm.model.loader import load_description
from drake_mm.model.plant_builder import add_robot

# A tetrahedron: 4 corners, 4 triangles (outward normals do not matter to the reader).
CORNERS = np.array([[0, 0, 0], [0.1, 0, 0], [0, 0.2, 0], [0, 0, 0.3]])
TRIANGLES = [(0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)]


def binary_stl(header: bytes = b"drake_mm test") -> bytes:
    data = header.ljust(80, b"\0") + struct.pack("<I", len(TRIANGLES))
    for tri in TRIANGLES:
        data += struct.pack("<12fH", 0, 0, 0, *CORNERS[list(tri)].ravel(), 0)
    return data


def ascii_stl() -> bytes:
    facets = "".join("  facet normal 0 0 0\n    outer loop\n" +
                     "".join(f"      vertex {x:.6e} {y:.6e} {z:.6e}\n" for x, y, z in CORNERS[list(tri)]) +
                     "    endloop\n  endfacet\n" for tri in TRIANGLES)
    return f"solid tetra\n{facets}endsolid tetra\n".encode()


def read_obj(path: Path) -> tuple[np.ndarray, list]:
    vertices, faces = [], []
    for line in path.read_text().splitlines():
        words = line.split()
        if words and words[0] == "v":
            vertices.append([float(w) for w in words[1:4]])
        elif words and words[0] == "f":
            faces.append([int(w.split("/")[0]) - 1 for w in words[1:]])
    return np.array(vertices), faces


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    return tmp_path / "xdg" / "drake_mm" / "meshes"


@pytest.mark.parametrize("kind", ["binary", "binary_header_solid", "ascii"])
def test_stl_is_converted_to_an_obj_drake_reads(tmp_path, cache, kind):
    data = {"binary": binary_stl(), "binary_header_solid": binary_stl(b"solid looks like ascii"),
            "ascii": ascii_stl()}[kind]
    stl = tmp_path / "part.STL"
    stl.write_bytes(data)
    obj = drawable_mesh(stl)
    assert obj.parent == cache and obj.suffix == ".obj"
    vertices, faces = read_obj(obj)
    # The corners once each (STL repeats them per triangle), and the same triangles.
    assert len(vertices) == 4 and len(faces) == 4
    np.testing.assert_allclose(sorted(map(tuple, vertices)), sorted(map(tuple, CORNERS)), atol=1e-7)
    as_sets = sorted(sorted(tuple(np.round(vertices[i], 7)) for i in f) for f in faces)
    expected = sorted(sorted(tuple(np.round(CORNERS[i], 7)) for i in tri) for tri in TRIANGLES)
    assert as_sets == expected
    assert "mtllib" not in obj.read_text()   # nothing for Meshcat to read beside it
    # Drake reads it: its convex hull is the tetrahedron.
    assert Mesh(str(obj)).GetConvexHull().num_vertices() == 4


def test_a_format_meshcat_draws_is_left_as_it_is(tmp_path, cache):
    obj = tmp_path / "part.obj"
    obj.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    assert drawable_mesh(obj) == obj and not cache.exists()


def test_the_cache_is_hit_on_second_use_and_keyed_by_content(tmp_path, cache):
    stl = tmp_path / "part.stl"
    stl.write_bytes(binary_stl())
    first = drawable_mesh(stl)
    stamp = first.stat()
    assert drawable_mesh(stl) == first
    assert (first.stat().st_ino, first.stat().st_mtime_ns) == (stamp.st_ino, stamp.st_mtime_ns)   # not rewritten
    # The same bytes elsewhere share the content key; other bytes get their own file.
    copy = tmp_path / "other" / "part.stl"
    copy.parent.mkdir()
    shutil.copy(stl, copy)
    assert drawable_mesh(copy) == first   # found in the cache by its content (another process would, too)
    assert (first.stat().st_ino, first.stat().st_mtime_ns) == (stamp.st_ino, stamp.st_mtime_ns)
    stl.write_bytes(ascii_stl())
    assert drawable_mesh(stl) != first
    assert sorted(p.suffix for p in cache.iterdir()) == [".obj", ".obj"]   # no temporary files left


def test_a_cache_root_that_cannot_be_created_falls_back_to_a_temporary_directory(tmp_path, monkeypatch):
    blocker = tmp_path / "not_a_directory"
    blocker.write_text("")
    monkeypatch.setenv("XDG_CACHE_HOME", str(blocker))
    stl = tmp_path / "part.stl"
    stl.write_bytes(binary_stl())
    obj = drawable_mesh(stl)
    assert not str(obj).startswith(str(blocker)) and obj.parent.name.startswith("drake_mm_meshes_")
    assert len(read_obj(obj)[1]) == 4
    assert obj.parent in mesh_cache_dirs() and drawable_mesh(stl) == obj   # found there the second time
    shutil.rmtree(obj.parent)


def test_a_read_only_cache_root_falls_back_to_a_temporary_directory():
    """In a child process: as root, permission bits bind nobody, so the child becomes the nobody user."""
    import trimesh   # noqa: F401  (imported before the fork: the child only converts)

    work = Path(tempfile.mkdtemp(prefix="drake_mm_test_meshes_"))
    try:
        os.chmod(work, 0o755)
        root = work / "xdg" / "drake_mm" / "meshes"
        root.mkdir(parents=True)
        for directory in (root, root.parent, root.parent.parent):
            os.chmod(directory, 0o555)
        stl = work / "part.stl"
        stl.write_bytes(binary_stl())
        stl.chmod(0o644)
        read, write = os.pipe()
        pid = os.fork()
        if pid == 0:   # the child: no pytest from here, only os._exit
            try:
                os.close(read)
                if os.geteuid() == 0:
                    os.setgroups([])
                    os.setgid(65534)
                    os.setuid(65534)
                os.environ["XDG_CACHE_HOME"] = str(work / "xdg")
                result = {"root": str(mesh_cache_root()), "obj": str(drawable_mesh(stl))}
            except BaseException as e:   # noqa: BLE001  (reported to the parent)
                result = {"error": repr(e)}
            os.write(write, json.dumps(result).encode())
            os._exit(0)
        os.close(write)
        with os.fdopen(read) as f:
            result = json.loads(f.read())
        os.waitpid(pid, 0)
        assert "error" not in result, result
        obj = Path(result["obj"])
        assert result["root"] == str(root) and list(root.iterdir()) == []
        assert obj.parent.name.startswith("drake_mm_meshes_") and len(read_obj(obj)[1]) == 4
        shutil.rmtree(obj.parent)
    finally:
        for directory in work.rglob("*"):
            if directory.is_dir():
                os.chmod(directory, 0o755)
        shutil.rmtree(work)


def test_unreadable_stl_data_is_an_error():
    from drake_mm.description.meshes import stl_to_obj
    with pytest.raises(MeshConversionError, match="is not an STL file"):
        stl_to_obj(b"this is no mesh at all" * 10)
    with pytest.raises(MeshConversionError, match="holds no triangles"):
        stl_to_obj(b"solid empty\nendsolid empty\n")


# ------------------------------------------------------------------ through a description's URDF visuals

def _robot(tmp_path, mesh_url: str, stl: bytes | None = None) -> Path:
    """tests/test_file_access.py's URDF robot with a mesh visual on link2, and `stl` as robot/mesh.stl."""
    path = file_access_robot(tmp_path, mesh_url)
    if stl is not None:
        (path.parent / "mesh.stl").write_bytes(stl)
    return path


def _illustration_meshes(description) -> list[str]:
    plant, scene_graph = AddMultibodyPlantSceneGraph(DiagramBuilder(), time_step=0.0)
    add_robot(plant, description)
    inspector = scene_graph.model_inspector()
    return [inspector.GetShape(g).source().path() for g in inspector.GetAllGeometryIds(Role.kIllustration)
            if isinstance(inspector.GetShape(g), Mesh)]


def test_an_stl_visual_of_an_arm_file_is_drawn_from_its_converted_obj(tmp_path, cache):
    d = load_description(_robot(tmp_path, "mesh.stl", binary_stl()))
    (mesh,) = _illustration_meshes(d)
    assert Path(mesh).parent == cache and Path(mesh).suffix == ".obj"
    assert any(".stl visual(s) drawn from the .obj" in note for note in d.arm_model.notes)


def test_an_stl_outside_the_description_directories_is_neither_read_nor_drawn(tmp_path, cache):
    outside = tmp_path / "elsewhere" / "secret.stl"
    outside.parent.mkdir()
    outside.write_bytes(binary_stl())
    with pytest.raises(DescriptionError, match="arm_model.file: .*outside the directories a description may read"):
        load_description(_robot(tmp_path, outside.as_uri()))
    assert not cache.exists()   # never converted


def test_an_stl_visual_with_no_triangles_is_a_one_line_error(tmp_path, cache):
    with pytest.raises(DescriptionError) as info:
        load_description(_robot(tmp_path, "mesh.stl", b"no mesh here\n" * 20))
    message = str(info.value)
    assert "\n" not in message and "arm_model.file" in message and "'mesh.stl' is not an STL file" in message

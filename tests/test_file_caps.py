"""Every kind of input file has a size cap (drake_mm/io/file_access.py FILE_CAPS), checked before it
is read, in one line naming the file, its size, the cap and how to raise it; a robot file is read
once per load; a mesh's contents are checked before anything allocates from them."""

import os
import struct

import pytest
from test_file_access import CUBE_OBJ, _robot
from test_meshes import binary_stl

from drake_mm.description import file_text
from drake_mm.description.meshes import MeshConversionError, stl_to_obj
from drake_mm.description.types import DescriptionError
from drake_mm.io.errors import InputError
from drake_mm.io.file_access import FILE_CAPS, cap_bytes
from drake_mm.model.loader import load_description


def _padded(path, megabytes: float):
    """Pads a URDF with a comment to `megabytes` (what a generated or corrupted file can weigh)."""
    text = path.read_text()
    pad = "<!-- " + "x" * int(megabytes * 2 ** 20) + " -->\n"
    path.write_text(text.replace("</robot>", pad + "</robot>"))


def test_a_urdf_beyond_the_default_cap_is_refused_before_it_is_parsed(tmp_path):
    robot = _robot(tmp_path, "mesh.obj", CUBE_OBJ)
    _padded(robot.parent / "arm.urdf", 17)
    with pytest.raises(DescriptionError) as info:
        load_description(robot)
    message = str(info.value)
    assert "\n" not in message
    assert "robot.yaml: arm_model.file: 'arm.urdf' is 17.0 MB; expected a URDF or SDFormat file of at most " \
           "16.0 MB (set DRAKE_MM_MAX_ROBOT_FILE_MB to a larger number of MB to raise the cap)" in message


def test_the_cap_of_a_robot_file_is_raised_by_its_variable(tmp_path, monkeypatch):
    robot = _robot(tmp_path, "mesh.obj", CUBE_OBJ)
    monkeypatch.setenv("DRAKE_MM_MAX_ROBOT_FILE_MB", "0.001")
    with pytest.raises(DescriptionError, match=r"'arm.urdf' is \d kB; expected a URDF or SDFormat file of at most 1 kB"):
        load_description(robot)
    monkeypatch.setenv("DRAKE_MM_MAX_ROBOT_FILE_MB", "1")
    assert load_description(robot).arm_model.joints


@pytest.mark.parametrize("value", ["lots", "-3", "0", "nan", "inf"])
def test_a_cap_variable_that_is_not_a_positive_number_is_one_line(monkeypatch, value):
    monkeypatch.setenv("DRAKE_MM_MAX_MESH_MB", value)
    with pytest.raises(InputError, match=r"^\$DRAKE_MM_MAX_MESH_MB: is .*; expected a positive number of MB"):
        cap_bytes("mesh")


def test_every_cap_is_in_the_one_table():
    assert set(FILE_CAPS) == {"yaml", "robot_file", "mesh", "sweep_table", "log", "summary"}
    assert all(cap.max_bytes > 0 and cap.what for cap in FILE_CAPS.values())


def test_a_robot_file_is_read_once_and_never_parsed_from_disk_again(tmp_path, monkeypatch):
    """A load read its URDF in five places (each an ET.parse of the path) and twice more as text."""
    robot = _robot(tmp_path, "mesh.obj", CUBE_OBJ)
    arm = os.path.realpath(robot.parent / "arm.urdf")
    reads = []
    real_read = file_text.read_capped
    monkeypatch.setattr(file_text, "read_capped", lambda path, kind: reads.append(os.path.realpath(path)) or
                        real_read(path, kind))
    real_parse = file_text.ET.parse

    def parse(source, *args, **kwargs):
        assert os.path.realpath(source) != arm, "the URDF parsed from disk again"
        return real_parse(source, *args, **kwargs)
    monkeypatch.setattr(file_text.ET, "parse", parse)
    d = load_description(robot)
    assert d.arm_model.joints
    assert reads.count(arm) == 1


def test_an_edited_robot_file_is_read_again(tmp_path):
    robot = _robot(tmp_path, "mesh.obj", CUBE_OBJ)
    arm = robot.parent / "arm.urdf"
    assert "theta4" in file_text.read_joint_types(arm)
    arm.write_text(arm.read_text().replace('name="theta4"', 'name="theta4b"'))
    assert "theta4b" in file_text.read_joint_types(arm)


def _big_stl(copies: int) -> bytes:
    """A valid binary STL: the test tetrahedron's triangles `copies` times (50 bytes each)."""
    return b"big".ljust(80, b"\0") + struct.pack("<I", 4 * copies) + binary_stl()[84:] * copies


@pytest.mark.parametrize("name, data", [("mesh.stl", _big_stl(25)), ("mesh.dae", b"<COLLADA/>" + b"\n" * 4000),
                                        ("mesh.obj", CUBE_OBJ.encode() + b"\n" * 4000)])
def test_a_mesh_of_any_kind_beyond_its_cap_is_refused_naming_it(tmp_path, monkeypatch, name, data):
    """An .stl or .dae had no cap at all (a 300 MB STL made a 421 MB replay.html)."""
    robot = _robot(tmp_path, name)
    (robot.parent / name).write_bytes(data)
    monkeypatch.setenv("DRAKE_MM_MAX_MESH_MB", "0.002")
    with pytest.raises(DescriptionError) as info:
        load_description(robot)
    message = str(info.value)
    assert "\n" not in message and "arm_model.file" in message and name in message
    assert "kB; expected a mesh file" in message and "at most 2 kB (set DRAKE_MM_MAX_MESH_MB" in message


def test_a_binary_stl_whose_count_does_not_fit_its_size_is_refused_before_reading():
    data = b"x".ljust(80, b"\0") + struct.pack("<I", 4_000_000_000) + b"\0" * 100
    with pytest.raises(MeshConversionError, match=r"says 4000000000 triangles, 200000000084 bytes, but it has 184 "
                                                  r"bytes"):
        stl_to_obj(data)


def test_an_ascii_stl_and_a_binary_stl_headed_solid_still_convert():
    assert stl_to_obj(binary_stl(b"solid but binary")).count("\nf ") + 1 >= 4
    text = "solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\n" \
           "endsolid t\n"
    assert "f " in stl_to_obj(text.encode())


@pytest.mark.parametrize("make, said", [(lambda p: p.mkdir(), "is a directory"),
                                        (lambda p: os.mkfifo(p), "is not a regular file (a FIFO")])
def test_a_mesh_that_is_a_directory_or_a_fifo_is_called_what_it_is(tmp_path, make, said):
    """Both were reported as 'does not exist'."""
    robot = _robot(tmp_path, "mesh.obj")
    make(robot.parent / "mesh.obj")
    with pytest.raises(DescriptionError) as info:
        load_description(robot)
    assert said in str(info.value) and "does not exist" not in str(info.value)


def test_a_robot_file_that_is_gone_is_an_arm_file_error_not_a_traceback(tmp_path):
    with pytest.raises(file_text.ArmFileError, match="cannot be read .No such file or directory"):
        file_text.read_joint_types(tmp_path / "gone.urdf")

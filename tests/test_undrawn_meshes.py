"""A mesh visual Meshcat does not draw (an SDFormat file's .stl: only a URDF's are converted to .obj)
is left out of the view and of replay.html, with one note: Drake's Meshcat skips drawing it but
embedded its bytes (a 300 MB STL made a 421 MB replay.html)."""

import struct

import numpy as np
import pytest
from pydrake.geometry import Meshcat, Role
from test_sdformat_robot import DESCRIPTION, SDF

from drake_mm.model.loader import load_description
from drake_mm.viz.viewer import RobotView, UndrawnMeshNote

STL_BYTES = 2_000_084   # 40 000 triangles


def _stl() -> bytes:
    rng = np.random.default_rng(3)   # distinct triangles: nothing for a compressor to fold
    triangles = rng.uniform(-0.05, 0.05, (40_000, 12)).astype("<f4")
    return b"undrawn".ljust(80, b"\0") + struct.pack("<I", 40_000) + b"".join(
        t.tobytes() + b"\0\0" for t in triangles)


@pytest.fixture
def sdf_robot_with_an_stl(tmp_path):
    visual = ("<visual name='shell'><geometry><mesh><uri>shell.stl</uri></mesh></geometry></visual></link>"
              "<link name='tool'>")
    (tmp_path / "robot.sdf").write_text(SDF.replace("</link><link name='tool'>", visual, 1))
    (tmp_path / "shell.stl").write_bytes(_stl())
    assert (tmp_path / "shell.stl").stat().st_size == STL_BYTES
    (tmp_path / "robot.yaml").write_text(DESCRIPTION % "robot.sdf")
    return load_description(tmp_path / "robot.yaml")


def test_an_stl_visual_meshcat_does_not_draw_is_not_embedded_in_the_replay(sdf_robot_with_an_stl):
    meshcat = Meshcat()
    empty = len(meshcat.StaticHtml())
    with pytest.warns(UndrawnMeshNote, match=r"robot.yaml: 1 mesh visual\(s\) in a format Meshcat does not draw "
                                             r"\(shell.stl\) left out"):
        view = RobotView(sdf_robot_with_an_stl, meshcat)
    view.draw(0.0, np.zeros(view._plant.num_positions()))
    assert view.undrawn_meshes == ["shell.stl"]
    inspector = view._scene_graph.model_inspector()
    drawn = [inspector.GetName(g) for g in inspector.GetAllGeometryIds(Role.kIllustration)]
    assert not any("shell" in name for name in drawn)
    assert len(meshcat.StaticHtml()) - empty < STL_BYTES // 4   # the STL (2.7 MB as base64) is not in it

"""An arm file parsed by Drake, checked, and summarized into the description's arm_model.

What only Drake's parser knows about an arm file is checked here, once per load, on a
scratch plant (no diagram): every mesh it reaches lies under the description's roots
(drake_mm/io/file_access.py), its joints are 1-dof revolute or prismatic with names of
their own, the end-effector frame is one of its frames. The description then gets the
joints in plant order (they follow the DH rows in q), an upper bound of the reach and
the notes of what mounting changed; plant_builder parses the same file into the
robot's plant.
"""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import numpy as np
from pydrake.geometry import Convex, Mesh
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.framework import DiagramBuilder

from drake_mm.io import file_access
from drake_mm.description.file_text import ArmFileError, xml_root
from drake_mm.model.arm_file import add_arm_file, configure_parser
from drake_mm.description.arm_section import arm_roots
from drake_mm.io.resources import models_dir
from drake_mm.description.types import JOINT_TYPES, LENGTH_UNITS, ArmFileNote, DescriptionError, RobotDescription
from drake_mm.description.values import err
from drake_mm.io.errors import one_line_error, raising_as

_NOTED: set = set()   # (description, arm file) pairs whose ArmFileNote was given


def parse_error(field: str, where: str, path: Path, e: Exception) -> str:
    """The problem text for Drake's parser refusing `path` (named `where` in the description's `field`)."""
    text = one_line_error(e).replace("<literal-string>.urdf", path.name)   # URDFs are parsed from text
    unknown = re.search(r"unknown package '([^']+)'", text)
    section = field.split(".")[0]
    expected = (f"{section}.packages: [{{name: {unknown.group(1)}, path: <its directory>}}] for its "
                "package:// URLs") if unknown else "a valid URDF or SDFormat file"
    return f"{where} could not be parsed by Drake ({text}); expected {expected}"


def parse_model_file(d: RobotDescription, field: str, where: str, plant, parser, path: Path, packages,
                     locked: dict):
    """add_arm_file, its errors as DescriptionErrors naming `field` and the file as written (`where`):
    ArmFileError is what drake_mm cannot mount, RuntimeError what Drake's parser refuses."""
    try:
        return add_arm_file(plant, parser, path, packages, locked,
                            readable=file_access.roots(d.source, models_dir(), packages))
    except ArmFileError as e:
        text = str(e)
        raise err(d, field, f"{where}{' ' if text.startswith(('has ', 'could ')) else ': '}{text}") from None
    except RuntimeError as e:
        raise err(d, field, parse_error(field, where, Path(path), e)) from None


def _check_meshes(d: RobotDescription, plant, scene_graph, instances, field: str) -> None:
    """Every Mesh / Convex of the parsed arm, and each file it names, under the description's roots."""
    inspector = scene_graph.model_inspector()
    allowed = arm_roots(d)
    for instance in instances:
        for index in plant.GetBodyIndices(instance):
            body = plant.get_body(index)
            for gid in plant.GetVisualGeometriesForBody(body) + plant.GetCollisionGeometriesForBody(body):
                shape = inspector.GetShape(gid)
                if isinstance(shape, (Mesh, Convex)) and shape.source().is_path():
                    mesh = Path(shape.source().path())
                    with raising_as(DescriptionError):
                        file_access.check_mesh(mesh, d.source, allowed, field,
                                               f"{mesh.name} (a mesh of {body.name()!r})")


# What each kind of mounting note is about, by a phrase of its sentence (arm_file.add_arm_file,
# file_text.prepared_urdf_text): the one-line summary lists the kinds, notes.txt has the sentences.
NOTE_KINDS = (("<collision>", "collisions"), ("<inertia>", "inertias"), ("damping", "damping"),
              ("mimics", "mimic joints"), ("to the world", "world joint"), ("package://", "packages"))


def mount_summary(source: str, path: Path, notes: list[str]) -> str:
    """One line for the notes of mounting a file: 'tiago.yaml: tiago.urdf mounted with 4 changes (...)'."""
    kinds = []
    for note in notes:
        kind = next((k for phrase, k in NOTE_KINDS if phrase in note), "other")
        if kind not in kinds:
            kinds.append(kind)
    changes = "1 change" if len(notes) == 1 else f"{len(notes)} changes"
    return f"{Path(source).name}: {Path(path).name} mounted with {changes} ({', '.join(kinds)})"


def file_frame_names(path: Path) -> set[str]:
    """The names of the links and (SDFormat) frames written in a model file: what a user can name,
    not the frames Drake's parser adds for joint origins (`<joint>_parent`, `<joint>_child`)."""
    try:
        root = xml_root(path)
    except ArmFileError:
        return set()
    return {e.get("name") for e in root.iter() if e.tag in ("link", "frame") and e.get("name")}


def complete_arm_model(d: RobotDescription) -> None:
    """Parses d.arm_model's file (checked by description/arm_section.check_arm_fields) into a scratch
    plant and fills arm_model.joints (plant order), .reach and .notes.

    Raises:
        DescriptionError naming the arm_model (or robot_file) field and the fix.
    """
    arm = d.arm_model
    names = [j.name for j in d.joints]
    # The file as the description wrote it (robot_file.file, not the path it resolved to).
    written = d.robot_file.file if arm.field == "robot_file" and d.robot_file is not None else arm.file
    field, where, path = f"{arm.field}.file", repr(written), Path(arm.path)
    # With a SceneGraph, so that the visuals' mesh URLs are resolved here and not in the first run.
    plant, scene_graph = AddMultibodyPlantSceneGraph(DiagramBuilder(), time_step=0.0)
    parts = parse_model_file(d, field, where, plant, configure_parser(Parser(plant)), path, arm.resolved_packages,
                             dict(arm.resolved_locked))
    instances, joints = parts.instances, parts.joints
    _check_meshes(d, plant, scene_graph, instances, field)
    for joint in joints:
        if joint.num_positions() != 0 and (joint.type_name() not in JOINT_TYPES or joint.num_positions() != 1):
            raise err(d, field, f"{where}: joint {joint.name()!r} is a {joint.type_name()} joint with "
                      f"{joint.num_positions()} positions; expected 1-dof revolute or prismatic joints "
                      "(or fixed ones)")
    frames = [plant.get_frame(i) for m in instances for i in plant.GetFrameIndices(m)]
    ee = [f for f in frames if f.name() == arm.end_effector_frame]
    if len(ee) != 1:
        own = file_frame_names(path)
        known = sorted({f.name() for f in frames if f.name() in own} or
                       {f.name() for f in frames if f.name() == f.body().name()})
        raise err(d, f"{arm.field}.end_effector_frame", f"is {arm.end_effector_frame!r}, " +
                  ("not a frame" if not ee else "ambiguous (several frames)") + f" of {where}; "
                  f"expected one of {known}")
    moving = [j for j in joints if j.num_positions() == 1]
    for joint in moving:
        if joint.name() in names:
            raise err(d, field, f"{where}: joint {joint.name()!r} has the name of a DH row; expected "
                      "unique joint names")
    plant.WeldFrames(plant.world_frame(), parts.root.body_frame())
    plant.Finalize()
    offsets = [j.frame_on_parent().GetFixedPoseInBodyFrame() for j in joints] + \
              [j.frame_on_child().GetFixedPoseInBodyFrame() for j in joints] + [ee[0].GetFixedPoseInBodyFrame()]
    arm.notes = list(parts.notes)
    if parts.notes and (d.source, str(path)) not in _NOTED:   # once per process: loads repeat (cache, Robot)
        _NOTED.add((d.source, str(path)))
        note = ArmFileNote(f"{d.source}: {field}: {where} mounted with changes: {'; '.join(parts.notes)}")
        # The line a terminal shows (drake-mm prints it; the full text goes to notes.txt).
        note.summary = mount_summary(d.source, path, parts.notes)
        note.details = list(parts.notes)
        warnings.warn(note, stacklevel=3)
    ordered = sorted(moving, key=lambda j: j.position_start())
    arm.joints = [(j.name(), j.type_name()) for j in ordered]
    # The file's <limit lower upper> (URDF) or <axis><limit> (SDFormat), as Drake's parser read them.
    arm.position_limits = [(float(j.position_lower_limits()[0]), float(j.position_upper_limits()[0]))
                           for j in ordered]
    mount = float(np.linalg.norm(arm.mount_pose.GetDeterministicValue().translation())) / LENGTH_UNITS[d.length_unit]
    arm.reach = mount + sum(float(np.linalg.norm(X.translation())) for X in offsets)

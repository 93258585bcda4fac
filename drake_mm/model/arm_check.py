"""An arm file parsed by Drake, checked, and summarized into the description's arm_model.

What only Drake's parser knows about an arm file is checked here, once per load, on a
scratch plant (no diagram): every mesh it reaches lies under the description's roots
(drake_mm/io/file_access.py), its joints are 1-dof revolute or prismatic with names of
their own, the end-effector frame is one of its frames. The description then gets the
joints in plant order (they follow the DH rows in q) with their position, velocity and
effort limits, an upper bound of the reach and the notes of what mounting changed;
plant_builder parses the same file into the robot's plant.
"""

from __future__ import annotations

import math
import re
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
from pydrake.geometry import Convex, Mesh
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.framework import DiagramBuilder

from drake_mm.io import file_access
from drake_mm.description.file_text import ArmFileError, file_version, xml_root
from drake_mm.model.arm_file import add_arm_file, configure_parser
from drake_mm.description.arm_section import arm_roots
from drake_mm.io.resources import models_dir
from drake_mm.description.types import JOINT_TYPES, LENGTH_UNITS, MAX_INERTIA_KG_M2, MAX_LENGTH_M, MAX_MASS_KG, ArmFileNote, DescriptionError, RobotDescription
from drake_mm.description.values import err
from drake_mm.io.errors import one_line_error, raising_as

_NOTED: set = set()   # (description, arm file) pairs whose ArmFileNote was given
_NUMBERS_CHECKED: set = set()   # file_text.file_version of the files whose numbers passed check_file_numbers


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
    its numbers checked first (check_file_numbers), ArmFileError is what drake_mm cannot mount,
    RuntimeError or ValueError what Drake's parser refuses."""
    check_file_numbers(d, field, where, Path(path))
    try:
        return add_arm_file(plant, parser, path, packages, locked,
                            readable=file_access.roots(d.source, models_dir(), packages))
    except ArmFileError as e:
        text = str(e)
        raise err(d, field, f"{where}{' ' if text.startswith(('has ', 'could ')) else ': '}{text}") from None
    except (RuntimeError, ValueError) as e:   # Drake raises ValueError for some numbers (a NaN pose)
        raise err(d, field, parse_error(field, where, Path(path), e)) from None


# The numbers of a model file that Drake reads, by kind: (URDF element, attribute) and (SDFormat parent
# element, element) -> (how many numbers, kind). Velocity and effort limits: read_rate_limits.
_URDF_NUMBERS = {("origin", "xyz"): (3, "position"), ("origin", "rpy"): (3, "angle"),
                 ("frame", "xyz"): (3, "position"), ("frame", "rpy"): (3, "angle"),
                 ("axis", "xyz"): (3, "axis"), ("mass", "value"): (1, "mass"),
                 **{("inertia", a): (1, "inertia") for a in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")},
                 ("box", "size"): (3, "size"), ("cylinder", "radius"): (1, "size"),
                 ("cylinder", "length"): (1, "size"), ("sphere", "radius"): (1, "size"),
                 ("capsule", "radius"): (1, "size"), ("capsule", "length"): (1, "size"),
                 ("mesh", "scale"): (3, "number"), ("limit", "lower"): (1, "limit"),
                 ("limit", "upper"): (1, "limit"), ("dynamics", "damping"): (1, "number"),
                 ("dynamics", "friction"): (1, "number"), ("mimic", "multiplier"): (1, "number"),
                 ("mimic", "offset"): (1, "number")}
_SDF_NUMBERS = {(None, "pose"): (6, "pose"), ("inertial", "mass"): (1, "mass"),
                **{("inertia", a): (1, "inertia") for a in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")},
                ("axis", "xyz"): (3, "axis"), ("axis2", "xyz"): (3, "axis"), ("box", "size"): (3, "size"),
                ("cylinder", "radius"): (1, "size"), ("cylinder", "length"): (1, "size"),
                ("sphere", "radius"): (1, "size"), ("capsule", "radius"): (1, "size"),
                ("capsule", "length"): (1, "size"), ("mesh", "scale"): (3, "number"),
                ("limit", "lower"): (1, "limit"), ("limit", "upper"): (1, "limit"),
                ("dynamics", "damping"): (1, "number"), ("dynamics", "friction"): (1, "number")}
# What each kind must be, as a DH description's own numbers must (description/checks.py).
_EXPECTED = {"position": f"a finite length in m, at most {MAX_LENGTH_M:g} in magnitude",
             "angle": "a finite angle in rad", "axis": "a finite, non-zero axis",
             "mass": f"a non-negative mass in kg (0: a massless link), at most {MAX_MASS_KG:g}",
             "inertia": f"a finite moment or product of inertia in kg m^2, at most {MAX_INERTIA_KG_M2:g} in magnitude",
             "size": f"a non-negative size in m, at most {MAX_LENGTH_M:g}", "limit": "a number (inf for an open side)",
             "number": "a finite number", "pose": "a finite pose (x y z roll pitch yaw, in m and rad)"}


def _number_ok(kind: str, x: float, index: int) -> bool:
    if kind == "limit":
        return x == x
    if not math.isfinite(x):
        return False
    if kind == "position" or (kind == "pose" and index < 3):
        return abs(x) <= MAX_LENGTH_M
    if kind == "mass":
        return 0.0 <= x <= MAX_MASS_KG
    if kind == "inertia":
        return abs(x) <= MAX_INERTIA_KG_M2
    if kind == "size":
        return 0.0 <= x <= MAX_LENGTH_M
    return True


def _owner(parents: dict, element) -> str:
    """'link 'l1'' (or joint, frame, model) for the nearest named element around `element`."""
    node = element
    while node is not None:
        if node.tag in ("link", "joint", "frame", "model") and node.get("name"):
            return f"{node.tag} {node.get('name')!r}"
        node = parents.get(node)
    return "the file"


def _joint_of(parents: dict, element):
    """The <joint> element around `element` (an empty one if none)."""
    node = element
    while node is not None and node.tag != "joint":
        node = parents.get(node)
    return node if node is not None else ET.Element("joint")


def check_file_numbers(d: RobotDescription, field: str, where: str, path: Path) -> None:
    """Every number Drake reads from a URDF or SDFormat file (poses, axes, masses, inertias, shape sizes,
    position limits) is a number, finite and physical, as a DH description's must be: Drake's parser
    raises ValueError on a NaN pose, puts 1 kg for a negative mass and reads '0.1kg' as 0.1, without a
    word (a DescriptionError names the element, the value and what is expected).

    Raises:
        DescriptionError naming `field`, the file as written and the element.
    """
    try:
        key = file_version(path)
        if key in _NUMBERS_CHECKED:   # a file is parsed several times per load (robot_file, the arm, the plant)
            return
        root = xml_root(path)   # parsed once per version of the file, shared: read only
    except (ArmFileError, OSError):
        return   # add_arm_file says why, in its words
    sdf = root.tag == "sdf"
    parents = {child: parent for parent in root.iter() for child in parent}
    for element in root.iter():
        if sdf:
            parent = parents.get(element)
            spec = _SDF_NUMBERS.get((None, element.tag)) or _SDF_NUMBERS.get(
                (None if parent is None else parent.tag, element.tag))
            found = [] if spec is None else [("", element.text or "", spec)]
        else:
            found = [(attribute, text, _URDF_NUMBERS[(element.tag, attribute)])
                     for attribute, text in element.attrib.items() if (element.tag, attribute) in _URDF_NUMBERS]
        for attribute, text, (size, kind) in found:
            words = text.split()
            if kind == "pose":
                if not words:
                    continue   # an empty <pose/>: the identity
                size = 7 if element.get("rotation_format") == "quat_xyzw" else 6
            try:
                numbers = [float(w) for w in words]
            except ValueError:
                numbers = None
            # A fixed joint's axis is not read (TIAGo's torso_fixed_joint has xyz="0 0 0").
            moving_axis = kind == "axis" and (_joint_of(parents, element).get("type") or "fixed") != "fixed"
            if numbers is None or len(numbers) != size or (moving_axis and not any(numbers)) \
                    or not all(_number_ok(kind, x, i) for i, x in enumerate(numbers)):
                shown = (f"<{element.tag} {attribute}={text.strip()!r}>" if attribute else
                         f"<{element.tag}>{text.strip()}</{element.tag}>")
                raise err(d, field, f"{where}: {_owner(parents, element)} has {shown}; expected "
                          f"{size if size > 1 else 'one'} number{'s' if size > 1 else ''}: {_EXPECTED[kind]}")
    _check_limit_order(d, field, where, root, sdf, parents)
    _NUMBERS_CHECKED.add(key)


def _check_limit_order(d, field, where, root, sdf, parents) -> None:
    """lower ≤ upper of each joint's position limits, as a DH row's `limits` must be."""
    for limit in root.iter("limit"):
        lower, upper = (limit.findtext(k) if sdf else limit.get(k) for k in ("lower", "upper"))
        if lower is not None and upper is not None and float(lower) > float(upper):
            raise err(d, field, f"{where}: {_owner(parents, limit)} has <limit> lower {float(lower):g} above "
                      f"upper {float(upper):g}; expected lower ≤ upper")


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


def _rate_limit(d: RobotDescription, field: str, where: str, joint: str, what: str, text: str | None,
                sdf: bool) -> float:
    """One <limit> velocity or effort of a joint as a number, inf where the file gives none.

    0 is "not given": the URDF spec makes both attributes required, so ROS files write
    effort="0" velocity="0" for joints whose numbers nobody measured (and a real 0 would be a
    joint that cannot move or push, never meant for a joint kept in q). SDFormat's default -1, and
    any negative value there, means "not enforced" by its spec; in a URDF a negative one is a typo.
    """
    if text is None or not text.strip():
        return np.inf
    try:
        value = float(text)
    except ValueError:
        value = None
    if value is None or value != value:
        raise err(d, field, f"{where}: joint {joint!r} has {what} {text.strip()!r}; expected a number in SI "
                  "units (m/s or rad/s, N or N·m), 0 or none for no limit")
    if value < 0 and not sdf:
        raise err(d, field, f"{where}: joint {joint!r} has {what} {value:g}; expected a non-negative number "
                  "(0 or none for no limit)")
    return np.inf if value <= 0 else value


def read_rate_limits(d: RobotDescription, field: str, where: str, path: Path) -> dict:
    """{joint name: (velocity limit, effort limit)} of a URDF's <limit velocity effort> or an SDFormat
    file's <axis><limit><velocity><effort>, inf where the file gives none (see _rate_limit).

    Read from the text: Drake's parser keeps a URDF effort only on the actuator of a
    <transmission> it supports (TIAGo's wrist joints have a DifferentialTransmission, so none)."""
    root = xml_root(path)
    sdf = root.tag == "sdf"
    out = {}
    for joint in root.iter("joint"):
        name = joint.get("name")
        if not name or not joint.get("type"):   # a <transmission>'s <joint name>: no type
            continue
        if sdf:
            limit = joint.find("axis/limit")
            velocity = None if limit is None else limit.findtext("velocity")
            effort = None if limit is None else limit.findtext("effort")
        else:
            limit = joint.find("limit")
            velocity = None if limit is None else limit.get("velocity")
            effort = None if limit is None else limit.get("effort")
        out[name] = (_rate_limit(d, field, where, name, "velocity limit", velocity, sdf),
                     _rate_limit(d, field, where, name, "effort limit", effort, sdf))
    return out


def complete_arm_model(d: RobotDescription) -> None:
    """Parses d.arm_model's file (checked by description/arm_section.check_arm_fields) into a scratch
    plant and fills arm_model.joints (plant order), their .position_limits, .velocity_limits and
    .effort_limits, .reach and .notes.

    Raises:
        DescriptionError naming the arm_model (or robot_file) field and the fix.
    """
    arm = d.arm_model
    names = [j.name for j in d.joints]
    # The file as the description wrote it (robot_file.file, not the path it resolved to).
    written = d.robot_file.file if arm.field == "robot_file" and d.robot_file is not None else arm.file
    field, where, path = f"{arm.field}.file", repr(written), Path(arm.path)
    # Before Drake's parser, which refuses a non-number in its own words and takes NaN or a negative one.
    rates = read_rate_limits(d, field, where, path)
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
    arm.velocity_limits = [float(rates.get(name, (np.inf, np.inf))[0]) for name, _ in arm.joints]
    arm.effort_limits = [float(rates.get(name, (np.inf, np.inf))[1]) for name, _ in arm.joints]
    mount = float(np.linalg.norm(arm.mount_pose.GetDeterministicValue().translation())) / LENGTH_UNITS[d.length_unit]
    arm.reach = mount + sum(float(np.linalg.norm(X.translation())) for X in offsets)

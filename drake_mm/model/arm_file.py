"""Arm files as they come: a URDF or SDFormat arm parsed into a plant, made mountable.

Stock robot files are written to stand alone, and drake_mm welds them to a base, so
`add_arm_file` adapts them while parsing (Drake cannot edit a finalized plant) and
says what it did in `ArmParts.notes`:

* a fixed joint from the `world` link (`world_joint` in example-robot-data's ur5_robot.urdf)
  is dropped: the description's `arm_model.mount_pose` places the root link instead.
  A moving joint to the world (a floating base) is an error.
* `package://NAME/...` URLs (meshes) resolve, in this order, through `arm_model.packages`,
  then `file_text.find_package`, the same lookup as for the description's file: a package.xml
  named NAME in the file's directory or an ancestor of it, ROS_PACKAGE_PATH, the file's nearest
  ancestor directory called NAME (the layout of an installed ROS share/NAME directory), or a
  pip-installed ROS package (example-robot-data's); drake_mm/io/file_access.py then allows only
  files under the description's roots.
* joint damping (`<dynamics damping>`) is set to zero: the paper's model (eq. 7) has no joint
  friction, and the simulated plant must be the model the controllers and the projection use.
* a URDF `<inertia>` that is not physically valid (example-robot-data's TIAGo antennas) loses its
  products of inertia (see `description/file_text._repair_inertia`), so every engine reading the prepared text agrees.
* a URDF's `<collision>` geometry is left out: drake_mm simulates no contact, and Drake
  cannot register some collision meshes (.stl, .dae) at all. Relative mesh file names
  are made absolute, as the file is parsed from text.
* a URDF `<visual>` .stl mesh (which Drake's Meshcat does not draw) is pointed at the .obj
  converted from it in drake_mm's mesh cache (drake_mm/description/meshes.py), when the .stl
  lies under the description's roots (`readable`): a file the description may not read is
  never read here, and keeps its name for drake_mm/model/arm_check.py to refuse.
* joints named in `locked` (arm_model.locked_joints, or every joint of a whole-robot file that
  is neither actuated nor a drive wheel) are welded at their given positions: not in q.
* a `<mimic>` joint (gripper fingers) is locked at offset + multiplier · (its leader's
  locked or zero position): Drake honours `<mimic>` with a coupler constraint only in a
  discrete-time SAP plant, and drake_mm's plants are continuous, where it would be a
  free joint. The leader stays a joint of q.
"""

import contextlib
import dataclasses
import logging
import re
import urllib.parse
import warnings
from pathlib import Path

from pydrake.common.eigen_geometry import AngleAxis
from pydrake.math import RigidTransform

from drake_mm.description.types import PACKAGE_NAME
from drake_mm.description.file_text import (ArmFileError, find_package, locked_positions, prepared_urdf_text, read_mimics,
                                            source_text)
from drake_mm.description.meshes import MeshConversionError, drawable_mesh, needs_conversion
from drake_mm.io import file_access
from drake_mm.io.errors import InputError
from drake_mm.io.resources import package_xml


@dataclasses.dataclass
class ArmParts:
    """What `add_arm_file` left in the plant."""
    instances: list
    bodies: list
    joints: list            # the remaining joints (moving and fixed), in plant order
    root: object            # the single body without a parent joint
    notes: list             # one sentence per change made to the file's model
    locked: dict            # mimic joint name -> locked position (rad or m)

_PARSED: set = set()   # files whose Drake parser warnings were shown (once per process)

# Drake's parser warnings about what drake_mm leaves out on purpose: tags and attributes Drake does not
# read (a joint's <calibration>, <safety_controller>, a link's `type`, ...), transmissions (drake_mm's
# actuators are the description's, so their type, gear ratio or joint do not matter), joint friction
# (eq. 7 has none, see the damping note). Each is (pattern of the message, its kind in the summary).
IGNORED_PARSER_WARNINGS = (
    (re.compile(r"The tag '([^']+)' found as a child of '[^']+' is currently unsupported"), None),   # the tag
    (re.compile(r"The attribute '([^']+)' found in a '[^']+' tag is currently unsupported"), None),
    (re.compile(r"<transmission> has a type that isn't 'SimpleTransmission'"), "transmission"),
    (re.compile(r"'transmission' element contains a mechanicalReduction element"), "transmission"),
    (re.compile(r"Skipping transmission since it's attached to a fixed joint"), "transmission"),
    (re.compile(r"non-zero value for the 'friction' attribute"), "friction"),
)


class ParserWarningsNote(UserWarning):
    """Drake's parser warnings about one file, on what drake_mm ignores on purpose, summed up.

    `str()` and `summary` are one line (count and kinds: 'tiago.urdf: 57 parser warnings (34
    transmission, 13 safety_controller, 9 friction, 1 calibration)'); `details` is every warning
    as Drake wrote it, the file named."""

    def __init__(self, path: Path, messages: list[str]):
        path = Path(path)
        kinds: dict = {}
        for message in messages:
            kind = _ignored_kind(message)
            kinds[kind] = kinds.get(kind, 0) + 1
        listed = ", ".join(f"{n} {kind}" for kind, n in sorted(kinds.items(), key=lambda item: -item[1]))
        self.summary = f"{path.name}: {len(messages)} parser warnings ({listed})"
        # A URDF is parsed from drake_mm's prepared text (<collision> left out, rewritten): its line
        # numbers are that text's, so the file is named beside them rather than in their place.
        self.details = [m.replace("<literal-string>.urdf", f"{path} (as prepared by drake_mm)") for m in messages]
        super().__init__(self.summary)


def _ignored_kind(message: str) -> str | None:
    """The kind of a Drake parser warning that drake_mm ignores on purpose, or None."""
    for pattern, kind in IGNORED_PARSER_WARNINGS:
        found = pattern.search(message)
        if found:
            return kind or found.group(1)
    return None


class _IgnoredParserWarnings(logging.Filter):
    """Takes Drake's log records of IGNORED_PARSER_WARNINGS out of the "drake" logger, keeping their text."""

    def __init__(self):
        super().__init__()
        self.messages = []

    def filter(self, record) -> bool:
        if record.levelno == logging.WARNING and _ignored_kind(record.getMessage()) is not None:
            self.messages.append(record.getMessage())
            return False
        return True


@contextlib.contextmanager
def _parser_warnings_once(path: Path):
    """Drake's parser warnings about a file (unsupported URDF tags, ...) the first time it is parsed,
    not at every one of the loads, checks and plants built from it; those about what drake_mm
    ignores on purpose (IGNORED_PARSER_WARNINGS) as one ParserWarningsNote, the others as Drake logs them.

    Drake's parser logs through spdlog into Python's "drake" logger (pydrake.common), so they are
    taken there, not from stderr."""
    key = str(Path(path).resolve())
    logger = logging.getLogger("drake")
    level = logger.level
    first = key not in _PARSED
    if not first:
        logger.setLevel(logging.ERROR)
    _PARSED.add(key)
    ignored = _IgnoredParserWarnings()
    logger.addFilter(ignored)
    try:
        yield
    finally:
        logger.removeFilter(ignored)
        logger.setLevel(level)
    if first and ignored.messages:
        warnings.warn(ParserWarningsNote(path, ignored.messages), stacklevel=4)


def _remove_joint(plant, joint) -> None:
    """Removes `joint` and the actuators on it (a URDF <transmission> adds one)."""
    for index in plant.GetJointActuatorIndices():
        if plant.get_joint_actuator(index).joint().index() == joint.index():
            plant.RemoveJointActuator(plant.get_joint_actuator(index))
    plant.RemoveJoint(joint)


def _joint_pose(joint, q: float) -> RigidTransform:
    """X_FM of a 1-dof revolute or prismatic joint at position q."""
    if joint.type_name() == "revolute":
        return RigidTransform(AngleAxis(q, joint.revolute_axis()), [0.0, 0.0, 0.0])
    return RigidTransform(joint.translation_axis() * q)

def configure_parser(parser):
    """Registers models/package.xml, so 'package://drake_mm/<file>' resolves; returns the parser."""
    if not parser.package_map().Contains(PACKAGE_NAME):
        parser.package_map().AddPackageXml(str(package_xml()))
    return parser


def register_packages(package_map, path: Path, packages=()) -> list[str]:
    """Adds `packages` ((name, directory) pairs) and, for other package:// names in the file,
    the directory `find_package` finds from the file's directory; returns notes for the latter."""
    for name, directory in packages:
        if not package_map.Contains(name):
            package_map.Add(name, str(directory))
    notes = []
    try:
        text = source_text(Path(path))
    except ArmFileError:
        return notes
    for name in sorted(set(re.findall(r"package://([^/\"'<>\s]+)/", text))):
        if package_map.Contains(name):
            continue
        found = find_package(name, Path(path).resolve().parent)
        if found is not None:
            package_map.Add(name, str(found[0]))
            notes.append(f"package://{name}/ resolved to {found[1]}")
    return notes

def _mesh_path(package_map, filename: str) -> Path | None:
    """The file a URDF mesh `filename` names (package://, file:// or an absolute path), or None."""
    if filename.startswith("package://"):
        name, _, rest = filename[len("package://"):].partition("/")
        return Path(package_map.GetPath(name)) / rest if package_map.Contains(name) else None
    if filename.startswith("file://"):
        return Path(urllib.parse.unquote(urllib.parse.urlparse(filename).path))
    return Path(filename) if Path(filename).is_absolute() else None


def _drawn_visual(package_map, readable, converted: list):
    """prepared_urdf_text's visual_mesh: an .stl under `readable` -> its converted .obj (a file:// URI),
    each .obj's path appended to `converted`."""
    def visual_mesh(filename: str, link: str) -> str:
        path = _mesh_path(package_map, filename)
        if path is None or not needs_conversion(path):
            return filename
        try:
            file_access.check_under_roots(path, None, list(readable), "", filename)
        except InputError:
            return filename   # not read: arm_check refuses it with the description's field
        try:
            drawn = drawable_mesh(path)
            converted.append(drawn)
            return drawn.as_uri()
        except MeshConversionError as e:
            raise ArmFileError(f"link {link!r}: its visual mesh {path.name!r} {e}") from None
    return visual_mesh


def add_arm_file(plant, parser, path: str | Path, packages=(), locked: dict | None = None,
                 readable=()) -> ArmParts:
    """Parses the arm file into `plant` (unfinalized) and adapts it (see the module doc).

    Args:
        packages: (name, directory) pairs for the file's package:// URLs (arm_model.packages).
        locked: {joint name: position (rad or m)} of 1-dof joints to weld at that position.
        readable: the directories the description may read (drake_mm/io/file_access.py roots): its
            .stl visuals there are drawn through their converted .obj; none given, none converted.

    Raises:
        ArmFileError: a moving joint to the world, a mimic of an unknown or multi-dof joint,
            or a mimic in an SDFormat file (SDFormat's <mimic> is not read here), an .stl visual
            that holds no triangles.
    """
    notes = register_packages(parser.package_map(), Path(path), packages)
    before = set(plant.GetConstraintIds())
    if Path(path).suffix.lower() == ".urdf":
        converted = []
        text, dropped, repaired = prepared_urdf_text(Path(path), _drawn_visual(parser.package_map(), readable,
                                                                                converted))
        with _parser_warnings_once(path):
            instances = parser.AddModelsFromString(text, "urdf")
        if dropped:
            notes.append(f"{dropped} <collision> element(s) left out (drake_mm simulates no contact)")
        notes.extend(repaired)
        if converted:
            notes.append(f"{len(converted)} .stl visual(s) drawn from the .obj converted from each (Meshcat draws "
                         f"no .stl), kept in {', '.join(sorted({repr(str(p.parent)) for p in converted}))}")
    else:
        with _parser_warnings_once(path):
            instances = parser.AddModels(str(path))
    mimics = read_mimics(Path(path))
    added = [c for c in plant.GetConstraintIds() if c not in before]
    if added and not mimics:
        raise ArmFileError(f"has {len(added)} constraint(s) (an SDFormat <mimic>?); expected a URDF for "
                           "mimic joints (drake_mm locks them) or fixed joints instead")
    for constraint in added:   # Drake's couplers for <mimic>: replaced by locking below
        plant.RemoveConstraint(constraint)

    def joints():
        return [plant.get_joint(i) for m in instances for i in plant.GetJointIndices(m)]

    world = plant.world_body().index()
    for joint in joints():
        if joint.parent_body().index() != world:
            continue
        if joint.num_positions() != 0:
            raise ArmFileError(f"joint {joint.name()!r} is a {joint.type_name()} joint to the world (a floating "
                               "or moving base); expected an arm whose root link is fixed to the world or free")
        notes.append(f"joint {joint.name()!r} fixes link {joint.child_body().name()!r} to the world: dropped, "
                     "arm_model.mount_pose places it on the mount instead")
        plant.RemoveJoint(joint)

    given = dict(locked or {})
    locked = locked_positions(mimics, given)
    by_name = {j.name(): j for j in joints()}
    for name, q in given.items():
        joint = by_name.get(name)
        if joint is None or joint.num_positions() != 1 or joint.type_name() not in ("revolute", "prismatic"):
            raise ArmFileError(f"joint {name!r} to lock: expected a 1-dof revolute or prismatic joint of the file, "
                               f"one of {sorted(n for n, j in by_name.items() if j.num_positions() == 1)}")
        frame_F, frame_M, X_FM = joint.frame_on_parent(), joint.frame_on_child(), _joint_pose(joint, q)
        _remove_joint(plant, joint)
        plant.WeldFrames(frame_F, frame_M, X_FM)
        locked[name] = q
    for name, (leader, multiplier, offset) in mimics.items():
        if name in given:
            continue
        joint, lead = by_name.get(name), by_name.get(leader)
        if joint is None or lead is None or lead.num_positions() != 1 or joint.num_positions() != 1 \
                or joint.type_name() not in ("revolute", "prismatic"):
            raise ArmFileError(f"joint {name!r}: <mimic joint={leader!r}> expected two 1-dof revolute or "
                               "prismatic joints of the file")
        q = locked[name]
        unit = "rad" if joint.type_name() == "revolute" else "m"
        frame_F, frame_M, X_FM = joint.frame_on_parent(), joint.frame_on_child(), _joint_pose(joint, q)
        _remove_joint(plant, joint)
        plant.WeldFrames(frame_F, frame_M, X_FM)
        notes.append(f"joint {name!r} mimics {leader!r} (multiplier {multiplier:g}, offset {offset:g}): locked at "
                     f"{q:.6g} {unit}, since Drake's coupler constraint needs a discrete-time SAP plant and "
                     f"drake_mm's are continuous; {leader!r} moves alone")
    damped = []
    for joint in joints():
        if joint.num_velocities() == 1 and joint.default_damping_vector()[0] != 0.0:
            damped.append(f"{joint.name()} {joint.default_damping_vector()[0]:g}")
            joint.set_default_damping(0.0)
    if damped:
        notes.append(f"joint damping left out ({', '.join(damped)}; N·s/m or N·m·s): the model of eq. 7 has "
                     "none, and a plant with it would not be the robot the controllers and the projection model")
    bodies = [plant.get_body(i) for m in instances for i in plant.GetBodyIndices(m)]
    remaining = joints()
    children = {j.child_body().index() for j in remaining}
    roots = [b for b in bodies if b.index() not in children]
    if len(roots) != 1:
        raise ArmFileError(f"has {len(roots)} root links {[b.name() for b in roots]}; expected one tree with a "
                           "single root link (a floating joint, or a link without a parent joint, leaves a free "
                           "body, which the arm must not have)")
    return ArmParts(instances=instances, bodies=bodies, joints=remaining, root=roots[0], notes=notes, locked=locked)

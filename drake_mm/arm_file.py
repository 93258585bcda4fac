"""Arm files as they come: a URDF or SDFormat arm parsed into a plant, made mountable.

Stock robot files are written to stand alone, and drake_mm welds them to a base, so
`add_arm_file` adapts them while parsing (Drake cannot edit a finalized plant) and
says what it did in `ArmParts.notes`:

* a fixed joint from the `world` link (`world_joint` in example-robot-data's ur5_robot.urdf)
  is dropped: the description's `arm_model.mount_pose` places the root link instead.
  A moving joint to the world (a floating base) is an error.
* `package://NAME/...` URLs (meshes) resolve, in this order, through `arm_model.packages`,
  a package.xml named NAME in the file's directory or an ancestor of it, ROS_PACKAGE_PATH, or
  the file's nearest ancestor directory called NAME (the layout of an installed ROS
  share/NAME directory, e.g. example-robot-data's); drake_mm/file_access.py then allows only
  files under the description's roots.
* joint damping (`<dynamics damping>`) is set to zero: the paper's model (eq. 7) has no joint
  friction, and the simulated plant must be the model the controllers and the projection use.
* a URDF `<inertia>` that is not physically valid (example-robot-data's TIAGo antennas) loses its
  products of inertia (see `_repair_inertia`), so every engine reading the prepared text agrees.
* a URDF's `<collision>` geometry is left out: drake_mm simulates no contact, and Drake
  cannot register some collision meshes (.stl, .dae) at all. Relative mesh file names
  are made absolute, as the file is parsed from text.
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
import os
import re
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.math import RigidTransform


class ArmFileError(ValueError):
    """An arm file drake_mm cannot mount; the message says what and what is expected."""


@dataclasses.dataclass
class ArmParts:
    """What `add_arm_file` left in the plant."""
    instances: list
    bodies: list
    joints: list            # the remaining joints (moving and fixed), in plant order
    root: object            # the single body without a parent joint
    notes: list             # one sentence per change made to the file's model
    locked: dict            # mimic joint name -> locked position (rad or m)


def read_mimics(path: Path) -> dict:
    """{follower: (leader, multiplier, offset)} of a URDF's `<mimic>` joints (URDF defaults 1, 0)."""
    if Path(path).suffix.lower() != ".urdf":
        return {}
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError) as e:
        raise ArmFileError(f"could not be parsed as XML ({e}); expected a valid URDF file") from None
    mimics = {}
    for joint in root.iter("joint"):
        mimic = joint.find("mimic")
        if mimic is not None and joint.get("name"):
            try:
                mimics[joint.get("name")] = (mimic.get("joint", ""), float(mimic.get("multiplier", 1.0)),
                                             float(mimic.get("offset", 0.0)))
            except ValueError:
                raise ArmFileError(f"joint {joint.get('name')!r}: <mimic> multiplier/offset are not numbers") from None
    return mimics


def read_joint_types(path: Path) -> dict:
    """{name: type} of the `<joint>` elements of a URDF or SDFormat file (type as written)."""
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError) as e:
        raise ArmFileError(f"could not be parsed as XML ({e}); expected a valid URDF or SDFormat file") from None
    return {j.get("name"): j.get("type", "") for j in root.iter("joint") if j.get("name") and j.get("type")}


def _locked_positions(mimics: dict, given: dict | None = None) -> dict:
    """Positions of the mimic joints: offset + multiplier · (the leader's given, mimicked or zero position)."""
    given = given or {}
    locked = {}

    def position(name, depth=0):
        if name in given:
            return given[name]
        if name not in mimics:
            return 0.0
        if depth > len(mimics):
            raise ArmFileError(f"joint {name!r}: <mimic> joints mimic each other in a loop")
        leader, multiplier, offset = mimics[name]
        return offset + multiplier * position(leader, depth + 1)
    for name in mimics:
        locked[name] = position(name)
    return locked


_PARSED: set = set()   # files whose Drake parser warnings were shown (once per process)


@contextlib.contextmanager
def _parser_warnings_once(path: Path):
    """Drake's parser warnings about a file (unsupported URDF tags, ...) the first time it is parsed,
    not at every one of the loads, checks and plants built from it."""
    key = str(Path(path).resolve())
    logger = logging.getLogger("drake")
    level = logger.level
    if key in _PARSED:
        logger.setLevel(logging.ERROR)
    _PARSED.add(key)
    try:
        yield
    finally:
        logger.setLevel(level)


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


def _package_xml_name(path: Path) -> str | None:
    try:
        return (ET.parse(path).getroot().findtext("name") or "").strip() or None
    except (ET.ParseError, OSError):
        return None


def find_package(name: str, start: Path, pip_installed: bool = False) -> tuple[Path, str] | None:
    """The directory of ROS package `name` and how it was found, or None: a package.xml named
    `name` in `start` or an ancestor, then ROS_PACKAGE_PATH (each entry and its subdirectories
    that hold a package.xml), then an ancestor directory called `name`, then (`pip_installed`) a
    pip-installed ROS package (`<sys.path entry>/cmeel.prefix/share/<name>`, example-robot-data's
    layout: for the file a description names, whose package it may then read)."""
    start = Path(start).resolve()
    for directory in [start, *start.parents]:
        xml = directory / "package.xml"
        if xml.is_file() and _package_xml_name(xml) == name:
            return directory, f"its package.xml in {str(directory)!r}"
    for entry in filter(None, os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep)):
        for directory, subdirs, files in os.walk(entry):
            if "package.xml" in files:
                subdirs[:] = []   # a package does not nest packages (ROS's crawl stops there too)
                if _package_xml_name(Path(directory) / "package.xml") == name:
                    return Path(directory), f"ROS_PACKAGE_PATH ({str(directory)!r})"
    ancestor = next((a for a in [start, *start.parents] if a.name == name), None)
    if ancestor is not None:
        return ancestor, f"the file's ancestor directory {str(ancestor)!r}"
    for entry in sys.path if pip_installed else []:
        directory = Path(entry or ".") / "cmeel.prefix" / "share" / name
        if directory.is_dir():
            return directory.resolve(), f"the pip-installed ROS package {str(directory.resolve())!r}"
    return None


def register_packages(package_map, path: Path, packages=()) -> list[str]:
    """Adds `packages` ((name, directory) pairs) and, for other package:// names in the file,
    the directory `find_package` finds from the file's directory; returns notes for the latter."""
    for name, directory in packages:
        if not package_map.Contains(name):
            package_map.Add(name, str(directory))
    notes = []
    try:
        text = Path(path).read_text(errors="replace")
    except OSError:
        return notes
    for name in sorted(set(re.findall(r"package://([^/\"'<>\s]+)/", text))):
        if package_map.Contains(name):
            continue
        found = find_package(name, Path(path).resolve().parent)
        if found is not None:
            package_map.Add(name, str(found[0]))
            notes.append(f"package://{name}/ resolved to {found[1]}")
    return notes


def _physically_valid(I: np.ndarray) -> bool:
    """Drake's RotationalInertia::CouldBePhysicallyValid, written out: principal moments non-negative
    and satisfying the triangle inequality (up to a relative round-off)."""
    moments = np.linalg.eigvalsh(I)
    tol = 1e-14 * max(1.0, float(np.max(np.abs(moments))))
    return bool(np.all(moments >= -tol) and moments[0] + moments[1] >= moments[2] - tol)


def _repair_inertia(inertia) -> str | None:
    """Makes a physically invalid URDF <inertia> valid in place, returning what was done (None if valid).

    Drake replaces such an inertia by one of its own choosing (with a warning), other engines keep it;
    dropping the products of inertia (or, if the moments alone are invalid too, all of it: a point
    mass) is a rule both can be given, so drake_mm applies it to the text they both read."""
    keys = ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")
    try:
        ixx, iyy, izz, ixy, ixz, iyz = (float(inertia.get(k, 0.0)) for k in keys)
    except ValueError:
        return None   # Drake's parser reports it
    if _physically_valid(np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])):
        return None
    for k in ("ixy", "ixz", "iyz"):
        inertia.set(k, "0")
    if _physically_valid(np.diag([ixx, iyy, izz])):
        return "products of inertia dropped"
    for k in ("ixx", "iyy", "izz"):
        inertia.set(k, "0")
    return "made a point mass"


def prepared_urdf_text(path: Path) -> tuple[str, int, list[str]]:
    """The URDF's text as drake_mm reads it: without <collision> elements, relative mesh file names
    made absolute, physically invalid inertias repaired (`_repair_inertia`); how many collision
    elements it had and a note per repaired link."""
    try:
        tree = ET.parse(path)
    except (ET.ParseError, OSError) as e:
        raise ArmFileError(f"could not be parsed as XML ({e}); expected a valid URDF file") from None
    root = tree.getroot()
    dropped, repaired = 0, []
    for link in root.iter("link"):
        for collision in link.findall("collision"):
            link.remove(collision)
            dropped += 1
        inertia = link.find("inertial/inertia")
        done = _repair_inertia(inertia) if inertia is not None else None
        if done:
            repaired.append(f"link {link.get('name')!r}: its <inertia> is not physically valid (a principal moment "
                            f"is negative or breaks the triangle inequality): {done}")
    for mesh in root.iter("mesh"):
        name = mesh.get("filename", "")
        if name and "://" not in name and not Path(name).is_absolute():
            # a file:// URI: Drake refuses bare absolute paths in a URDF parsed from a string
            mesh.set("filename", (Path(path).resolve().parent / name).resolve().as_uri())
    return ET.tostring(root, encoding="unicode"), dropped, repaired


def add_arm_file(plant, parser, path: str | Path, packages=(), locked: dict | None = None) -> ArmParts:
    """Parses the arm file into `plant` (unfinalized) and adapts it (see the module doc).

    Args:
        packages: (name, directory) pairs for the file's package:// URLs (arm_model.packages).
        locked: {joint name: position (rad or m)} of 1-dof joints to weld at that position.

    Raises:
        ArmFileError: a moving joint to the world, a mimic of an unknown or multi-dof joint,
            or a mimic in an SDFormat file (SDFormat's <mimic> is not read here).
    """
    notes = register_packages(parser.package_map(), Path(path), packages)
    before = set(plant.GetConstraintIds())
    if Path(path).suffix.lower() == ".urdf":
        text, dropped, repaired = prepared_urdf_text(Path(path))
        with _parser_warnings_once(path):
            instances = parser.AddModelsFromString(text, "urdf")
        if dropped:
            notes.append(f"{dropped} <collision> element(s) left out (drake_mm simulates no contact)")
        notes.extend(repaired)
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
    locked = _locked_positions(mimics, given)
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

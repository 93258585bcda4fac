"""Whole robots from their own URDF or SDFormat file: the `robot_file` description kind.

A real mobile manipulator's file (PAL's TIAGo, a Fetch, a Husky with a UR arm) has a base link,
two drive wheels on continuous joints, casters, a torso, an arm, a head and a gripper. The
paper's method needs the base as planar coordinates (x, y, φ) whose constraint is eq. 12, then
the rest of the chain. `expand_robot_file` turns a `robot_file` section into exactly the
description the rest of drake_mm already handles:

* three base rows (x, y prismatic, heading revolute) whose frame {3} is the base frame P:
  at the drive axle's midpoint on the floor (wheel centre minus one wheel radius along the base
  link's z), axes those of `base_link` (x forward, z up). There the differential drive's
  no-lateral-slip constraint Aᵀq̇ = 0 (eq. 12) holds, so (x, y, φ) are P's position and heading.
* the file itself as `arm_model`, mounted on the heading row at X_P,root, with every 1-dof joint
  that is not in `actuated_joints` welded: the drive wheels and casters at 0 (they turn, but
  their spin is not a coordinate of q: its kinetic energy, ½ I_axle ω², is left out), the
  rest at `locked_joints` positions or 0.
* or, with `wheel_coordinates: true`, the drive wheels' joints stay in q (base kind
  differential_drive_wheels, `wheel_rolling`: k = 3, η = the wheel rates, their spin inertia in D).
* wheel radius and axle track from the file (the drive wheels' cylinders about their axes and
  their joint origins) unless given.

What was found and held is said in `robot_file.notes`.
"""

import dataclasses
import math
from pathlib import Path

import numpy as np
from pydrake.common.schema import Rotation, Transform
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant

from drake_mm.model.arm_check import parse_model_file, read_rate_limits
from drake_mm.description.arm_section import check_packages, locked_position
from drake_mm.description.paths import resolve_model_file
from drake_mm.description.types import ANGLE_UNITS, LENGTH_UNITS, ArmModel, ArmPackage, Base, DescriptionError, DhJoint, LockedJoint, RobotDescription
from drake_mm.description.file_text import ArmFileError, read_joint_types, xml_root
from drake_mm.model.plant_builder import welded_group

ROBOT_FILE_BASE_KINDS = ("differential_drive", "omnidirectional")
# The generated base rows (q[0:3]) and the tolerance of the wheel geometry checks (m, and unit axes).
BASE_ROWS = ("base_x", "base_y", "base_heading")
GEOMETRY_TOLERANCE = 1e-6
# ROS packages that pip installs, and how: a bundled robot's missing package names its install.
PIP_ROS_PACKAGES = {"example-robot-data": "pip install example-robot-data (or drake_mm's extra: "
                                          "pip install 'drake_mm[stock_arms]')"}


def _err(d: RobotDescription, field: str, problem: str) -> DescriptionError:
    return DescriptionError(d.source, f"robot_file.{field}" if field else "robot_file", problem)


def _parse(d: RobotDescription, path: Path, packages, locked: dict) -> tuple:
    """A finalized scratch plant of the file with `locked` welded, its root welded to the world."""
    plant = MultibodyPlant(time_step=0.0)
    parts = parse_model_file(d, "robot_file.file", repr(d.robot_file.file), plant, Parser(plant), path, packages,
                             locked)
    plant.WeldFrames(plant.world_frame(), parts.root.body_frame())
    plant.Finalize()
    return plant, parts


def _link_cylinders(path: Path, link_name: str) -> list[tuple[float, np.ndarray]]:
    """(radius, the cylinder's axis in the link frame) of each <collision> or <visual> cylinder of
    the link, read from a URDF (<origin rpy>, <cylinder radius>) or an SDFormat file (<pose> in
    the link frame, <cylinder><radius>); a pose relative to another frame is not read."""
    root = xml_root(path)
    link = next((l for l in root.iter("link") if l.get("name") == link_name), None)
    if link is None:
        return []
    out = []
    sdf = path.suffix.lower() != ".urdf"
    for element in list(link.findall("collision")) + list(link.findall("visual")):
        if sdf:
            radius = element.findtext("geometry/cylinder/radius")
            pose = element.find("pose")
            if radius is None or pose is not None and pose.get("relative_to") not in (None, "", link_name):
                continue
            values = [float(x) for x in (pose.text or "").split()] if pose is not None else []
            values = (values + [0.0] * 6)[:6] if len(values) in (0, 6) else None
            if values is None:
                continue   # a quaternion pose (rotation_format="quat_xyzw"): not a wheel's usual form
            rpy = np.radians(values[3:]) if pose is not None and pose.get("degrees") == "true" else values[3:]
        else:
            cylinder = element.find("geometry/cylinder")
            if cylinder is None or cylinder.get("radius") is None:
                continue
            radius = cylinder.get("radius")
            origin = element.find("origin")
            rpy = [float(x) for x in (origin.get("rpy", "0 0 0") if origin is not None else "0 0 0").split()]
        out.append((float(radius), RollPitchYaw(rpy).ToRotationMatrix().matrix()[:, 2]))
    return out


def _wheel_cylinder_radius(path: Path, link_name: str, axis_in_link) -> float | None:
    """The radius of the link's <collision> or <visual> cylinder whose axis is the wheel's axis."""
    for radius, z in _link_cylinders(path, link_name):
        if abs(abs(z @ axis_in_link) - 1.0) < GEOMETRY_TOLERANCE:
            return radius
    return None


def _wheels(d: RobotDescription, path: Path, free_plant, plant, base) -> tuple[np.ndarray, float, float, list]:
    """(p_BP, wheel radius, axle track, notes, axis signs): the base frame P's origin in the base link B,
    and ±1 per wheel for its joint axis along ±y of B."""
    rf, notes = d.robot_file, []
    s = LENGTH_UNITS[d.length_unit]
    if len(rf.wheel_joints) != 2:
        raise _err(d, "wheel_joints", f"has {len(rf.wheel_joints)} names; expected the two drive wheel joints "
                   "[left, right] of a differential drive")
    ctx = plant.CreateDefaultContext()
    centres, axes, radii = [], [], []
    for i, name in enumerate(rf.wheel_joints):
        joint = free_plant.GetJointByName(name)
        if joint.type_name() != "revolute":
            raise _err(d, f"wheel_joints[{i}]", f"{name!r} is a {joint.type_name()} joint; expected a continuous "
                       "or revolute joint (a drive wheel)")
        X_CM = joint.frame_on_child().GetFixedPoseInBodyFrame()   # the joint frame in the wheel link C
        wheel = plant.GetBodyByName(joint.child_body().name())
        X_BC = plant.CalcRelativeTransform(ctx, base.body_frame(), wheel.body_frame())
        X_BM = X_BC @ X_CM
        axis_M = joint.revolute_axis()   # the same in F and M
        centres.append(X_BM.translation())
        axes.append(X_BM.rotation().matrix() @ axis_M)
        radii.append(_wheel_cylinder_radius(path, wheel.name(), X_CM.rotation().matrix() @ axis_M))
    c_left, c_right = centres
    for i, a in enumerate(axes):
        if abs(abs(a[1]) - 1.0) > GEOMETRY_TOLERANCE:
            raise _err(d, f"wheel_joints[{i}]", f"{rf.wheel_joints[i]!r} turns about {np.round(a, 6).tolist()} in "
                       f"{rf.base_link!r}; expected a drive wheel axis along the base link's y (x forward, z up)")
    if abs(c_left[0] - c_right[0]) > GEOMETRY_TOLERANCE or abs(c_left[2] - c_right[2]) > GEOMETRY_TOLERANCE:
        raise _err(d, "wheel_joints", f"the wheel centres {np.round(c_left, 6).tolist()} and "
                   f"{np.round(c_right, 6).tolist()} (in {rf.base_link!r}) are not on one axle across the base "
                   "(same x and z); expected the two drive wheels of a differential drive")
    if c_left[1] <= c_right[1]:
        raise _err(d, "wheel_joints", f"is {rf.wheel_joints}, but {rf.wheel_joints[0]!r} is right of "
                   f"{rf.wheel_joints[1]!r} (smaller y in {rf.base_link!r}); expected [left, right]")
    track = float(np.linalg.norm(c_left - c_right))
    if rf.axle_track is not None:
        given = rf.axle_track / s
        notes.append(f"axle track {given:.6g} m as given (the wheel joints are {track:.6g} m apart)")
        track = given
    else:
        notes.append(f"axle track {track:.6g} m: the distance of the wheel joints' origins")
    if rf.wheel_radius is not None:
        radius = rf.wheel_radius / s
        notes.append(f"wheel radius {radius:.6g} m as given")
    elif None in radii or abs(radii[0] - radii[1]) > GEOMETRY_TOLERANCE:
        raise _err(d, "wheel_radius", "missing, and the drive wheel links have no (equal) cylinder about their "
                   f"axes to read it from (found {radii}); expected wheel_radius in {d.length_unit}")
    else:
        radius = radii[0]
        notes.append(f"wheel radius {radius:.6g} m: the wheel links' cylinders")
    p_BP = 0.5 * (c_left + c_right) - np.array([0.0, 0.0, radius])
    return p_BP, radius, track, notes, [float(np.sign(a[1])) for a in axes]


def _wheel_limits(d: RobotDescription, path: Path) -> dict:
    """Base's wheel_speed_limit (rad/s) and wheel_torque_limit (N·m) from the drive wheels' <limit velocity
    effort>, the smaller of the two wheels' (the envelope holds for both), where the file gives them and
    this drake_mm's Base has the fields (the QP's wheel envelope)."""
    fields = {f.name for f in dataclasses.fields(Base)}
    if not d.robot_file.wheel_joints or not {"wheel_speed_limit", "wheel_torque_limit"} & fields:
        return {}
    rates = read_rate_limits(d, "robot_file.file", repr(d.robot_file.file), path)
    out = {}
    for field, k in (("wheel_speed_limit", 0), ("wheel_torque_limit", 1)):
        value = min(rates.get(name, (math.inf, math.inf))[k] for name in d.robot_file.wheel_joints)
        if field in fields and math.isfinite(value):
            out[field] = float(value)
    return out


def _check_names(d: RobotDescription, free_plant, parts) -> dict:
    """The file's 1-dof joints by name, after checking every name the section gives."""
    rf = d.robot_file
    joints = {j.name(): j for j in parts.joints if j.num_positions() == 1}
    movable = sorted(joints)
    bodies = {b.name() for b in parts.bodies}
    if rf.base_link not in bodies:
        raise _err(d, "base_link", f"is {rf.base_link!r}, not a link of {rf.file!r}; expected one of {sorted(bodies)}")
    for field in ("wheel_joints", "caster_joints", "actuated_joints"):
        for i, name in enumerate(getattr(rf, field)):
            if name not in joints:
                raise _err(d, f"{field}[{i}]", f"is {name!r}, not a 1-dof joint of {rf.file!r}; expected one of "
                           f"{movable}")
    groups = {"wheel_joints": rf.wheel_joints, "caster_joints": rf.caster_joints,
              "actuated_joints": rf.actuated_joints, "locked_joints": [lock.name for lock in rf.locked_joints]}
    seen = {}
    for field, names in groups.items():
        for name in names:
            if name in seen:
                raise _err(d, field, f"names {name!r}, which {seen[name]} names too; expected each joint in one "
                           "group")
            seen[name] = field
    clash = [name for name in BASE_ROWS if name in joints]
    if clash:
        raise _err(d, "file", f"has joints named {clash}, the names of drake_mm's base rows; expected other names")
    if not rf.end_effector_frame:
        raise _err(d, "end_effector_frame", "missing; expected a frame (link) of the file, e.g. the tool link")
    return joints


def expand_robot_file(d: RobotDescription) -> RobotDescription:
    """The description with `robot_file` turned into base rows, base and arm_model (see the module doc).

    Raises:
        DescriptionError naming the robot_file field (or the conflicting top-level field).
    """
    rf = d.robot_file
    for field, default in (("joints", []), ("links", []), ("arm_model", None), ("base", Base())):
        if getattr(d, field) != default:
            raise DescriptionError(d.source, field, f"is given with robot_file; expected only robot_file (the "
                                   f"robot's own file gives the {field.replace('_', ' ')})")
    X0 = d.world_from_frame0
    if not (X0.IsDeterministic() and np.array_equal(X0.GetDeterministicValue().GetAsMatrix4(), np.eye(4))):
        raise DescriptionError(d.source, "world_from_frame0", "is given with robot_file; expected none (the base "
                               "frame is the drive axle's midpoint on the floor, from the file)")
    if d.dh_convention != "standard":
        raise DescriptionError(d.source, "dh_convention", "is for DH tables; a robot_file description has none, "
                               "remove it")
    if rf.base_kind not in ROBOT_FILE_BASE_KINDS:
        raise _err(d, "base_kind", f"unknown base kind {rf.base_kind!r}; expected one of {list(ROBOT_FILE_BASE_KINDS)}")
    if rf.base_kind != "differential_drive" and (rf.wheel_joints or rf.wheel_radius or rf.axle_track):
        raise _err(d, "wheel_joints", f"drive wheels are for a differential_drive base, not {rf.base_kind}; list "
                   "its wheels under caster_joints (held) instead")
    for field in ("wheel_radius", "axle_track"):
        value = getattr(rf, field)
        if value is not None and not (math.isfinite(value) and value > 0):
            raise _err(d, field, f"is {value}; expected a positive length in {d.length_unit}")
    packages = check_packages(d, rf.packages, "robot_file")
    try:
        path, how, packages = resolve_model_file(d, "robot_file.file", rf.file, packages)
    except DescriptionError as e:
        name = rf.file[len("package://"):].partition("/")[0] if rf.file.startswith("package://") else None
        if name not in PIP_ROS_PACKAGES or f"unknown package {name!r}" not in e.problem:
            raise
        raise DescriptionError(e.source, e.field, f"{rf.file!r}: ROS package {name!r} is not installed; expected "
                               f"it installed: {PIP_ROS_PACKAGES[name]}") from None
    try:
        types = read_joint_types(path)
    except ArmFileError as e:
        raise _err(d, "file", f"{rf.file!r} {e}") from None
    free_plant, free_parts = _parse(d, path, packages, {})
    joints = _check_names(d, free_plant, free_parts)
    given = {lock.name: lock.position for lock in rf.locked_joints}
    if rf.wheel_coordinates and rf.base_kind != "differential_drive":
        raise _err(d, "wheel_coordinates", f"is for a differential_drive base, not {rf.base_kind}")
    in_q = list(rf.actuated_joints) + (list(rf.wheel_joints) if rf.wheel_coordinates else [])
    held = [name for name in joints if name not in in_q]
    # LockedJoint positions are in the description's units (converted with the arm model's).
    locked = [LockedJoint(name=name, position=given.get(name, 0.0)) for name in held]
    unknown = [name for name in given if name not in joints]
    if unknown:
        raise _err(d, "locked_joints", f"names {unknown}, not 1-dof joints of {rf.file!r}; expected some of "
                   f"{sorted(joints)}")
    index = {lock.name: i for i, lock in enumerate(rf.locked_joints)}
    si_locked = {lock.name: locked_position(d, lock.position, types.get(lock.name, ""),
                                            f"robot_file.locked_joints[{index.get(lock.name)}].position")
                 for lock in locked}
    plant, parts = _parse(d, path, packages, si_locked)
    base = plant.GetBodyByName(rf.base_link)
    root = plant.GetBodyByName(parts.root.name())
    if root.index() not in welded_group(plant, base):
        raise _err(d, "base_link", f"{rf.base_link!r} moves relative to the file's root link {root.name()!r} "
                   f"(through {sorted(set(rf.actuated_joints))}); expected the base link rigidly attached to the root")
    notes = [f"file {str(path)!r} ({how})"]
    s = LENGTH_UNITS[d.length_unit]
    radius = track = None
    if rf.base_kind == "differential_drive":
        for i, name in enumerate(rf.wheel_joints):
            carrier = plant.GetBodyByName(free_plant.GetJointByName(name).parent_body().name())
            if carrier.index() not in welded_group(plant, base):
                raise _err(d, f"wheel_joints[{i}]", f"{name!r} is not rigidly attached to {rf.base_link!r} once the "
                           "wheels are held; expected drive wheels on the base, not on an actuated joint")
        p_BP, radius, track, wheel_notes, signs = _wheels(d, path, free_plant, plant, base)
        notes += wheel_notes
    else:
        p_BP, signs = np.zeros(3), []
    ctx = plant.CreateDefaultContext()
    X_BR = plant.CalcRelativeTransform(ctx, base.body_frame(), root.body_frame())
    X_PR = RigidTransform(-p_BP) @ X_BR
    by_group = {"drive wheels": [] if rf.wheel_coordinates else rf.wheel_joints, "casters": rf.caster_joints}
    if rf.wheel_coordinates:
        notes.append(f"drive wheels {rf.wheel_joints} in q: k = 3 rolling constraints, η = their rates")
    for what, names in by_group.items():
        if names:
            notes.append(f"{what} {names} held at {[round(si_locked[n], 6) for n in names]} (not in q; their spin "
                         "kinetic energy is left out)")
    others = [n for n in held if n not in rf.wheel_joints and n not in rf.caster_joints]
    if others:
        notes.append(f"{len(others)} other joint(s) held ({', '.join(others[:6])}{', ...' if len(others) > 6 else ''})"
                     f", at robot_file.locked_joints positions or 0")
    notes.append(f"the base frame (x, y, heading) is {rf.base_link!r} moved by {np.round(p_BP, 6).tolist()} m: "
                 + ("the drive axle's midpoint on the floor" if rf.base_kind == "differential_drive"
                    else "the base link itself"))
    angle = ANGLE_UNITS[d.angle_unit]
    rows = [DhJoint(name=BASE_ROWS[0], type="prismatic", alpha=-math.pi / 2 / angle),
            DhJoint(name=BASE_ROWS[1], type="prismatic", alpha=math.pi / 2 / angle, theta=-math.pi / 2 / angle),
            DhJoint(name=BASE_ROWS[2], type="revolute")]
    world = Transform()
    world.rotation = Rotation(RollPitchYaw(0.0, math.pi / 2, 0.0))   # frame {0}: z along world x (the x row)
    mount = Transform(X_PR)
    mount.translation = [float(x) * s for x in X_PR.translation()]
    arm = ArmModel(file=str(path), mount_joint=BASE_ROWS[2], mount_pose=mount,
                   end_effector_frame=rf.end_effector_frame,
                   packages=[ArmPackage(name=n, path=p) for n, p in packages],
                   locked_joints=locked, field="robot_file")
    kind = "differential_drive_wheels" if rf.wheel_coordinates else rf.base_kind
    base_section = Base(joints=list(BASE_ROWS), kind=kind,
                        wheel_radius=None if radius is None else radius * s,
                        axle_track=None if track is None else track * s, **_wheel_limits(d, path))
    robot_file = dataclasses.replace(rf, notes=notes, wheel_signs=signs)
    return dataclasses.replace(d, joints=rows, links=[], base=base_section, world_from_frame0=world,
                               arm_model=arm, robot_file=robot_file)

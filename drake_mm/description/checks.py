"""Checks of a loaded description's values: units, DH rows, base, links, task, poses.

Each check raises a DescriptionError naming the file, the field and the fix, for the
first problem found. `validate` is the whole set for a description whose arm file's
joints are known (a loaded one, or a copy with changed parameters, as model_mismatch
makes); the loader runs `check_fields` before parsing the arm file and
`check_actuators` after, since n counts the arm file's joints.
"""

from __future__ import annotations

from pydrake.multibody.tree import RotationalInertia

from drake_mm.description.arm_section import check_arm_fields
from drake_mm.description.types import ANGLE_UNITS, BASE_KINDS, DH_CONVENTIONS, JOINT_TYPES, LENGTH_UNITS, MAX_INERTIA_KG_M2, MAX_MASS_KG, RESERVED_JOINT_NAMES, RESERVED_JOINT_SUFFIXES, RESERVED_ROBOT_NAMES, TASK_KINDS, VISUAL_SIZES, RobotDescription
from drake_mm.description.values import angle, check_fixed_pose, err, lengths, one_of
from drake_mm.io.typed_yaml import require_finite


def validate(d: RobotDescription) -> None:
    """Every check of `d`'s values (see the module doc).

    Raises:
        DescriptionError naming the file and field of the first problem found.
    """
    check_fields(d)
    check_actuators(d)


def check_fields(d: RobotDescription) -> None:
    """Semantic checks of a freshly loaded description (in its own units).

    Types and unknown fields are checked before (check_structure); here: values,
    sizes, finiteness and ranges, and the consistency of joints, links, base, task and
    the arm_model section (description/arm_section). What needs Drake's parser (the arm file's
    joints, meshes and inertias) is checked when the loader parses the file
    (model/arm_check, plant_builder.check_moving_inertias).
    """
    src = d.source
    if not d.name:
        raise err(d, "name", "missing; expected a name for the robot")
    if d.name in RESERVED_ROBOT_NAMES:
        raise err(d, "name", f"{d.name!r} is a name Drake reserves; expected another name")
    one_of(d, d.length_unit, LENGTH_UNITS, "length_unit", "unit")
    one_of(d, d.angle_unit, ANGLE_UNITS, "angle_unit", "unit")
    one_of(d, d.dh_convention, DH_CONVENTIONS, "dh_convention", "convention")
    if not d.joints:
        raise err(d, "joints", "missing; expected the DH table, one row per joint")
    names = []
    for i, j in enumerate(d.joints):
        f = f"joints[{i}]"
        if not j.name:
            raise err(d, f"{f}.name", "missing; expected a unique name for every joint")
        if j.name in names:
            raise err(d, f"{f}.name", f"duplicate joint name {j.name!r}; expected a unique name for every joint")
        if (i >= 3 and j.name in RESERVED_JOINT_NAMES) or j.name.endswith(RESERVED_JOINT_SUFFIXES):
            raise err(d, f"{f}.name", f"{j.name!r} clashes with the names the plant builder gives its own "
                       f"joints and frames; expected a name that is not {list(RESERVED_JOINT_NAMES)} and "
                       f"does not end in {list(RESERVED_JOINT_SUFFIXES)}")
        names.append(j.name)
        one_of(d, j.type, JOINT_TYPES, f"{f}.type", "joint type")
        angle(d, j.alpha, f"{f}.alpha")
        angle(d, j.theta, f"{f}.theta")
        lengths(d, j.a, f"{f}.a")
        lengths(d, j.d, f"{f}.d")
        if j.limits is not None:
            check_limits(d, j.limits, f"{f}.limits")

    # Base: the first three DH rows are x, y (prismatic) and heading (revolute).
    b = d.base
    one_of(d, b.kind, BASE_KINDS, "base.kind", "constraint kind")
    if b.kind == "differential_drive_wheels" and (d.robot_file is None or not d.robot_file.wheel_coordinates):
        raise err(d, "base.kind", "differential_drive_wheels keeps a robot file's wheel joints in q; expected "
                   "robot_file with wheel_coordinates: true, or base kind differential_drive")
    if len(b.joints) != 3:
        raise err(d, "base.joints", f"has {len(b.joints)} joint names; expected 3 [x, y, heading]")
    for i, name in enumerate(b.joints):
        if name not in names:
            raise err(d, f"base.joints[{i}]", f"unknown joint {name!r}; expected one of {names}")
    if b.joints != names[:3]:
        raise err(d, "base.joints", f"is {b.joints}; expected the first three DH rows {names[:3]} "
                   "(the base joints must be the first three rows)")
    types = [d.joints[i].type for i in range(3)]
    if types != ["prismatic", "prismatic", "revolute"]:
        raise err(d, "joints", f"the base rows are {types}; expected prismatic, prismatic, revolute")
    for field in ("wheel_radius", "axle_track", "wheelbase"):
        value = getattr(b, field)
        if value is not None:
            lengths(d, value, f"base.{field}", positive=True)
    for field, unit in (("wheel_speed_limit", "rad/s"), ("wheel_torque_limit", "N·m")):
        value = getattr(b, field)
        if value is None:
            continue
        require_finite(value, src, f"base.{field}", positive=True, hint=f" ({unit}, each drive wheel)")
        if b.kind == "differential_drive" and not (b.wheel_radius and b.axle_track):
            raise err(d, f"base.{field}", "needs base.wheel_radius and base.axle_track (to turn η and τ into "
                       "the wheels' speeds and torques); expected both, or no wheel limit")
        if b.kind not in ("differential_drive", "differential_drive_wheels"):
            raise err(d, f"base.{field}", f"is only for a differential drive, not {b.kind}; remove it")
    if b.kind == "car_like":
        if b.steering_joint is None or b.wheelbase is None:
            raise err(d, "base", "a car_like base needs 'steering_joint' (the DH row right after the "
                       "heading) and 'wheelbase' (rear to front axle)")
        if len(names) < 4 or b.steering_joint != names[3]:
            raise err(d, "base.steering_joint", f"is {b.steering_joint!r}; expected the fourth DH row "
                       f"{names[3] if len(names) > 3 else '(missing)'!r}: the steering row follows the heading")
        row = d.joints[3]
        if row.type != "revolute" or angle(d, row.alpha, "") != 0.0 or row.a != 0.0:
            raise err(d, "joints[3]", "the steering row must be revolute with alpha: 0 and a: 0 (it turns "
                       "about the vertical axis through the front axle; theta and d are free)")
    else:
        for field in ("steering_joint", "wheelbase"):
            if getattr(b, field) is not None:
                raise err(d, f"base.{field}", f"is only for a car_like base, not {b.kind}; remove it")

    seen = set()
    for i, link in enumerate(d.links):
        f = f"links[{i}]"
        if link.joint not in names:
            raise err(d, f"{f}.joint", f"unknown joint {link.joint!r}; expected one of {names}")
        if link.joint in seen:
            raise err(d, f"{f}.joint", f"a second link for joint {link.joint!r}; expected one link per joint")
        seen.add(link.joint)
        if link.mass is None:
            raise err(d, f"{f}.mass", "missing; expected the link mass in kg")
        require_finite(link.mass, src, f"{f}.mass", positive=True, max_abs=MAX_MASS_KG, unit=" kg")
        if (link.box is None) == (link.inertia is None):
            raise err(d, f"{f}", "has " + ("both" if link.box is not None else "neither") + " 'box' and "
                       "'inertia'; expected exactly one of 'box' [lx, ly, lz] or 'inertia' "
                       "[Ixx, Iyy, Izz, Ixy, Ixz, Iyz]")
        if link.box is not None:
            lengths(d, link.box, f"{f}.box", size=3, positive=True)
        else:
            require_finite(link.inertia, src, f"{f}.inertia", size=6, max_abs=MAX_INERTIA_KG_M2, unit=" kg m^2")
            Ixx, Iyy, Izz, Ixy, Ixz, Iyz = link.inertia
            if not RotationalInertia(Ixx, Iyy, Izz, Ixy, Ixz, Iyz).CouldBePhysicallyValid():
                raise err(d, f"{f}.inertia", "is not physically valid; expected non-negative moments whose "
                           "principal moments satisfy the triangle inequality (Ixx + Iyy >= Izz, ...)")
        lengths(d, link.center_of_mass, f"{f}.center_of_mass", size=3)
        for k, vis in enumerate(link.visuals):
            vf = f"{f}.visuals[{k}]"
            one_of(d, vis.shape, VISUAL_SIZES, f"{vf}.shape", "shape")
            lengths(d, vis.size, f"{vf}.size", size=VISUAL_SIZES[vis.shape], positive=True)
            lengths(d, vis.position, f"{vf}.position", size=3)
            require_finite(vis.rpy_deg, src, f"{vf}.rpy_deg", size=3)
            require_finite(vis.color, src, f"{vf}.color", size=4, nonnegative=True, max_abs=1.0,
                           hint=" (RGBA values are in [0, 1])")
    # Every body from the heading on needs mass, or the reduced mass matrix is singular.
    for name in names[2:]:
        if name not in seen and not (d.robot_file is not None and name == names[2]):   # the file's base link
            raise err(d, "links", f"joint {name!r} has no link; expected one with its mass and box or inertia")

    one_of(d, d.task.kind, TASK_KINDS, "task.kind", "task")
    _check_tool_frame(d, d.task.end_effector_offset, "task.end_effector_offset")
    _check_task_frames(d)
    check_fixed_pose(d, d.world_from_frame0, "world_from_frame0", base_frames=(None, "", "world"),
                     example="[0, 90, 0]", where=" (frame {0} is posed in the world)")
    if d.arm_model is not None:
        check_arm_fields(d, names)


def check_actuators(d: RobotDescription) -> None:
    """One limit per actuator (n − k of them): n counts the arm file's joints, so this runs once they are known.
    Each a positive number (.inf: no limit), or null: the arm or robot file's own, else no limit."""
    kind = d.base.kind
    num_actuators = d.num_actuators
    for field in ("torque_limits", "velocity_limits"):
        value = getattr(d.actuators, field)
        if value is None:
            continue
        if len(value) != num_actuators:
            raise err(d, f"actuators.{field}", f"has {len(value)} values; expected {num_actuators} values (one per "
                      f"actuator, n - k = {num_actuators} for a {kind} base)")
        for i, x in enumerate(value):
            number = isinstance(x, (int, float)) and not isinstance(x, bool)
            if x is not None and (not number or not x > 0):   # NaN fails x > 0 too
                raise err(d, f"actuators.{field}[{i}]", f"is {f'{x:g}' if number else repr(x)}; expected a positive "
                          "number (.inf: no limit; null: the arm or robot file's)")


def _check_task_frames(d: RobotDescription) -> None:
    """Several end-effector frames: each a position or a pose (a planar posture's yaw is one chain's),
    their labels distinct, and the single-frame fields left unset."""
    frames = d.task.frames
    if not frames:
        return
    if d.task.kind != "planar_posture" or [float(x) if not isinstance(x, str) else x
                                           for x in d.task.end_effector_offset] != [0.0, 0.0, 0.0]:
        raise err(d, "task", "gives kind or end_effector_offset beside frames; expected each frame's kind "
                  "and end_effector_offset under task.frames")
    for k, frame in enumerate(frames):
        one_of(d, frame.kind, ("position", "pose"), f"task.frames[{k}].kind", "task frame kind")
        _check_tool_frame(d, frame.end_effector_offset, f"task.frames[{k}].end_effector_offset")
    labels = [f.name or f.frame or "(the end-effector frame)" for f in frames]
    for k, label in enumerate(labels):
        if label in labels[:k]:
            raise err(d, f"task.frames[{k}]", f"is the second frame labelled {label!r}; expected distinct "
                      "names (set `name:` to tell two uses of one frame apart)")
        if "." in label:
            raise err(d, f"task.frames[{k}].name", f"is {label!r}; expected a label without '.' (rows are "
                      "named label.row)")


def _check_tool_frame(d: RobotDescription, offset, field: str) -> None:
    if len(offset) not in (3, 6):
        raise err(d, field, f"has {len(offset)} values; expected [x, y, z] or [x, y, z, roll, pitch, yaw] "
                   f"(a tool frame; lengths in {d.length_unit}, angles in {d.angle_unit})")
    for i, x in enumerate(offset[:3]):
        if isinstance(x, str):
            raise err(d, f"{field}[{i}]", f"is {x!r}; expected a number in {d.length_unit}")
    lengths(d, list(offset[:3]), field)
    for i, value in enumerate(offset[3:], start=3):
        angle(d, value, f"{field}[{i}]")


def check_limits(d: RobotDescription, limits, field: str) -> None:
    """[lower, upper]: two numbers, no NaN, lower ≤ upper (±inf for an open side)."""
    values = list(limits) if isinstance(limits, (list, tuple)) else [limits]
    if len(values) != 2 or any(not isinstance(v, (int, float)) or isinstance(v, bool) for v in values):
        raise err(d, field, f"is {limits!r}; expected [lower, upper] (-.inf or .inf for an open side)")
    lower, upper = (float(v) for v in values)
    if lower != lower or upper != upper:
        raise err(d, field, f"is {limits!r}; expected numbers, not NaN")
    if lower > upper:
        raise err(d, field, f"lower {lower:g} is above upper {upper:g}; expected lower ≤ upper")


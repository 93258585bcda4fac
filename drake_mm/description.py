"""Robot descriptions: dataclasses, loading with Drake's typed YAML loader, validation.

A description is the paper's view of a wheeled mobile manipulator (Section 3):
one Denavit-Hartenberg chain whose first joints are the base's (x, y prismatic,
heading revolute, Table 1), link inertial data (Table 2), the wheel constraint
kind (eq. 12) and the task coordinates (eq. 4). This layer knows no Drake
systems; `plant_builder` turns a description into a MultibodyPlant.
"""


import ast
import copy
import dataclasses
import math
import operator
import re
import typing
import warnings
from pathlib import Path

import numpy as np

from pydrake.common.schema import Transform
from pydrake.common.yaml import yaml_load_typed
from pydrake.multibody.tree import RotationalInertia

from drake_mm.resources import models_dir, package_xml
from drake_mm.errors import InputError, raising_as
from drake_mm.schema_check import check_structure, read_input_file, read_untyped, require_finite

MODELS_DIR = models_dir()   # models/ in a checkout, drake_mm.models when installed

# Divisors to metres: dividing (not multiplying by 0.001) keeps 237 mm exactly 0.237 m.
LENGTH_UNITS = {"m": 1.0, "cm": 100.0, "mm": 1000.0}
ANGLE_UNITS = {"rad": 1.0, "deg": math.pi / 180.0}
JOINT_TYPES = ("revolute", "prismatic")
DH_CONVENTIONS = ("standard", "modified")
# Base kinds that `constraints` implements (a user's own A(q): constraints.CustomConstraint, Python only).
# differential_drive_wheels (the wheel angles in q, drake_mm/wheel_rolling.py) only from robot_file.wheel_coordinates.
BASE_KINDS = ("differential_drive", "omnidirectional", "car_like", "differential_drive_wheels")
# Number of wheel constraints k of each kind (n − k actuators).
BASE_CONSTRAINTS = {"differential_drive": 1, "omnidirectional": 0, "car_like": 2, "differential_drive_wheels": 3}
TASK_KINDS = ("planar_posture", "position", "pose")
VISUAL_SIZES = {"box": 3, "cylinder": 2, "sphere": 1}
# Sanity ranges: a value beyond them is a units mistake (or a typo), and would
# overflow the inertias Drake computes (mass x length^2) long before it meant anything.
MAX_LENGTH_M = 1e3          # any length or position, in metres
MAX_MASS_KG = 1e6
MAX_INERTIA_KG_M2 = 1e9
# Model instance names Drake gives itself.
RESERVED_ROBOT_NAMES = ("WorldModelInstance", "DefaultModelInstance")
# plant_builder names its PlanarJoint "base" and adds the frames "<joint>_parent",
# "<joint>_child", "base_joint_child" and bodies "link_<joint>": names that would clash.
RESERVED_JOINT_NAMES = ("base", "base_joint")
RESERVED_JOINT_SUFFIXES = ("_parent", "_child")


class DescriptionError(InputError):
    """A malformed robot description; the message names file, field and fix."""


class ArmFileNote(UserWarning):
    """What the loader changed in a stock arm file to mount it (also in arm_model.notes)."""


_NOTED: set = set()   # (description, arm file) pairs whose ArmFileNote was given


Angle = typing.Union[float, str]


@dataclasses.dataclass
class DhJoint:
    """One row of the DH table (Table 1). The joint variable adds to theta
    (revolute) or d (prismatic); the printed theta/d are the constant offsets."""
    name: str = ""
    type: str = ""             # revolute | prismatic
    alpha: Angle = 0.0         # link twist, in angle_unit; expressions like -pi/2 allowed
    a: float = 0.0             # link length, in length_unit
    theta: Angle = 0.0         # joint angle offset, in angle_unit
    d: float = 0.0             # link offset, in length_unit


@dataclasses.dataclass
class Visual:
    """A shape drawn in the link's DH frame; sizes and position in length_unit."""
    shape: str = "box"         # box [lx, ly, lz] | cylinder [radius, length] | sphere [radius]
    size: typing.List[float] = dataclasses.field(default_factory=list)
    position: typing.List[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    rpy_deg: typing.List[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    color: typing.List[float] = dataclasses.field(default_factory=lambda: [0.6, 0.6, 0.6, 1.0])


@dataclasses.dataclass
class Link:
    """The body rigidly attached to DH frame {i} of `joint` (Table 2)."""
    joint: str = ""
    mass: typing.Optional[float] = None                    # kg
    # Either a uniform solid box [lx, ly, lz] (length_unit, along the frame's axes)
    # or a central inertia [Ixx, Iyy, Izz, Ixy, Ixz, Iyz] in kg m^2 (always SI).
    box: typing.Optional[typing.List[float]] = None
    inertia: typing.Optional[typing.List[float]] = None
    center_of_mass: typing.List[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    visuals: typing.List[Visual] = dataclasses.field(default_factory=list)


@dataclasses.dataclass
class Base:
    """Which DH rows are the base, and the wheels' constraint (eq. 12)."""
    joints: typing.List[str] = dataclasses.field(default_factory=list)  # [x, y, heading]
    kind: str = "differential_drive"   # differential_drive | omnidirectional | car_like
    wheel_radius: typing.Optional[float] = None   # length_unit; Robot.wheel_speeds / wheel_torques
    axle_track: typing.Optional[float] = None     # length_unit; Robot.wheel_speeds / wheel_torques
    # car_like only: the steering joint δ (the DH row right after the heading, a
    # revolute with alpha = a = 0 on a branch: its frame is the front-axle frame
    # {3}·Tx(wheelbase), the arm's next row still hangs on frame {3}) and the
    # wheelbase L (rear axle midpoint, the x, y of the base, to the front axle).
    steering_joint: typing.Optional[str] = None
    wheelbase: typing.Optional[float] = None      # length_unit


@dataclasses.dataclass
class Task:
    """Task coordinates r = f(q) (eq. 4)."""
    # planar_posture (x_e, y_e, psi_e) | position (x_e, y_e, z_e) | pose (x_e, y_e, z_e, roll, pitch, yaw):
    # a pose's orientation is Drake's roll-pitch-yaw of the end-effector frame, R = Rz(yaw) Ry(pitch) Rx(roll).
    kind: str = "planar_posture"
    # The end-effector (tool) frame E in the last DH frame (or arm_model.end_effector_frame):
    # [x, y, z] in length_unit (E's axes those of the frame), or [x, y, z, roll, pitch, yaw] with
    # E's rotation R = Rz(yaw) Ry(pitch) Rx(roll) in angle_unit (expressions like pi/2 allowed).
    end_effector_offset: typing.List[Angle] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])


@dataclasses.dataclass
class Actuators:
    """Optional limits per actuator, in the order of η (e.g. v, φ̇, arm joints):
    torque_limits in N (forward force) or N·m, velocity_limits in m/s or rad/s."""
    torque_limits: typing.Optional[typing.List[float]] = None
    velocity_limits: typing.Optional[typing.List[float]] = None


@dataclasses.dataclass
class ArmPackage:
    """A ROS package for the arm file's package://NAME/... URLs (meshes)."""
    name: str = ""
    path: str = ""     # its directory (the one with package.xml); relative to the description file


@dataclasses.dataclass
class LockedJoint:
    """A 1-dof joint of a model file held at a fixed position (welded there): not in q."""
    name: str = ""
    position: Angle = 0.0   # angle_unit for a revolute joint (expressions like pi/4 allowed), length_unit for a prismatic


@dataclasses.dataclass
class ArmModel:
    """An arm given as a URDF or SDFormat file, welded to a DH row's body.

    `file` is 'package://<package>/<file>' or a path relative to the description
    file (for descriptions given as text, to the current directory). It, its meshes
    and the files they name (an .obj's mtllib, textures) must lie under the
    description's directory, models/ (package drake_mm) or a package listed in
    `packages` (drake_mm/file_access.py). Its joints (each 1-dof revolute or
    prismatic) follow the DH rows in q.
    """
    file: str = ""
    mount_joint: str = ""           # the DH row whose body (frame {i}) carries the arm, e.g. the heading
    # Pose of the arm file's root link in frame {mount_joint}; translation in length_unit.
    mount_pose: Transform = dataclasses.field(default_factory=Transform)
    end_effector_frame: str = ""    # a frame (link) of the arm file; task.end_effector_offset is in it
    # Packages the file's package:// URLs name, besides drake_mm (models/); unnamed ones resolve to
    # an ancestor directory of the file with the package's name, if there is one (its files are
    # then readable only where they also lie under the description's directory).
    packages: typing.List[ArmPackage] = dataclasses.field(default_factory=list)
    # Joints of the file held fixed (welded at `position`), e.g. a gripper's fingers; not in q.
    locked_joints: typing.List[LockedJoint] = dataclasses.field(default_factory=list)
    # Filled by the loader (not YAML fields): the resolved file, its joints in plant order
    # as (name, type), and an upper bound of the distance from the mount to the end effector (m).
    path: typing.Optional[str] = dataclasses.field(default=None, metadata={"yaml": False})
    joints: typing.List[typing.Tuple[str, str]] = dataclasses.field(default_factory=list, metadata={"yaml": False})
    reach: float = dataclasses.field(default=0.0, metadata={"yaml": False})
    # What the loader changed to mount a stock file (a world joint dropped, mimic joints locked).
    notes: typing.List[str] = dataclasses.field(default_factory=list, metadata={"yaml": False})
    # `packages` as (name, absolute directory) pairs.
    resolved_packages: typing.List[typing.Tuple[str, str]] = dataclasses.field(default_factory=list,
                                                                              metadata={"yaml": False})
    # `locked_joints` as (name, position in rad or m) pairs.
    resolved_locked: typing.List[typing.Tuple[str, float]] = dataclasses.field(default_factory=list,
                                                                             metadata={"yaml": False})
    # The description field that gave this arm, for error messages ("robot_file" for a whole-robot file).
    field: str = dataclasses.field(default="arm_model", metadata={"yaml": False})


@dataclasses.dataclass
class RobotFile:
    """A whole mobile manipulator from its own URDF or SDFormat file (drake_mm/robot_file.py).

    The loader turns it into the planar base rows (x, y, heading) with the file's robot on
    the heading frame, which sits at the drive axle's midpoint on the floor, x forward.
    """
    # 'package://NAME/<file>' (robot_file.packages, a package.xml next to the description,
    # ROS_PACKAGE_PATH, or a pip-installed ROS package such as example-robot-data) or a path
    # relative to the description file.
    file: str = ""
    packages: typing.List[ArmPackage] = dataclasses.field(default_factory=list)
    base_link: str = ""             # the link the base's (x, y, heading) move: x forward, z up
    base_kind: str = "differential_drive"   # differential_drive | omnidirectional
    wheel_joints: typing.List[str] = dataclasses.field(default_factory=list)   # [left, right] drive wheels
    caster_joints: typing.List[str] = dataclasses.field(default_factory=list)  # passive, held at 0 (or locked_joints)
    # From the drive wheels' cylinders and joint origins in the file unless given (length_unit).
    wheel_radius: typing.Optional[float] = None
    axle_track: typing.Optional[float] = None
    actuated_joints: typing.List[str] = dataclasses.field(default_factory=list)   # the arm's joints in q
    # Positions of other joints (head, fingers); every 1-dof joint neither actuated nor a wheel is
    # held, at 0 unless given here.
    locked_joints: typing.List[LockedJoint] = dataclasses.field(default_factory=list)
    end_effector_frame: str = ""    # a frame (link) of the file; task.end_effector_offset is in it
    # Keep the drive wheels' angles in q (base kind differential_drive_wheels: k = 3 rolling constraints,
    # η = the wheel rates, τ = the wheel torques) instead of holding the wheels (k = 1, η = (v, φ̇)).
    wheel_coordinates: bool = False
    # What the loader did (wheel geometry found, joints held), filled by it (not a YAML field).
    notes: typing.List[str] = dataclasses.field(default_factory=list, metadata={"yaml": False})
    # ±1 per drive wheel: its joint axis along +y or −y of the base link (filled by the loader).
    wheel_signs: typing.List[float] = dataclasses.field(default_factory=list, metadata={"yaml": False})


@dataclasses.dataclass
class RobotDescription:
    """A wheeled mobile manipulator as one constrained DH chain."""
    name: str = ""
    length_unit: str = "m"
    angle_unit: str = "rad"
    dh_convention: str = "standard"
    joints: typing.List[DhJoint] = dataclasses.field(default_factory=list)
    links: typing.List[Link] = dataclasses.field(default_factory=list)
    base: Base = dataclasses.field(default_factory=Base)
    # Pose of DH frame {0} in the world; translation in length_unit.
    world_from_frame0: Transform = dataclasses.field(default_factory=Transform)
    task: Task = dataclasses.field(default_factory=Task)
    actuators: Actuators = dataclasses.field(default_factory=Actuators)
    # Optional arm from a URDF/SDFormat file; then `joints` are the DH rows before it (at least the base's).
    arm_model: typing.Optional[ArmModel] = None
    # Or the whole robot from its own file: then no joints, links, base or arm_model are given.
    robot_file: typing.Optional[RobotFile] = None
    # Where the description came from, for error messages (not a YAML field).
    source: typing.Optional[str] = dataclasses.field(default=None, metadata={"yaml": False})

    @property
    def num_positions(self) -> int:
        return len(self.joints) + (len(self.arm_model.joints) if self.arm_model is not None else 0)

    @property
    def position_names(self) -> list[str]:
        """q's names: the DH rows, then the arm file's joints."""
        return [name for name, _ in self.position_joints]

    @property
    def position_joints(self) -> list[tuple[str, str]]:
        """(name, type) of every position: the DH rows, then the arm file's joints."""
        rows = [(j.name, j.type) for j in self.joints]
        return rows + (list(self.arm_model.joints) if self.arm_model is not None else [])

    def link_for(self, joint_name: str) -> Link | None:
        return next((link for link in self.links if link.joint == joint_name), None)


_OPS = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul,
        ast.Div: operator.truediv, ast.Pow: operator.pow, ast.USub: operator.neg,
        ast.UAdd: operator.pos}


def parse_angle_expression(text: str) -> float:
    """Evaluates '-pi/2', '2*pi/3', '90' ... (numbers, pi, + - * / ** only)."""
    def ev(node):
        if isinstance(node, ast.Expression):
            return ev(node.body)
        if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)):
            return float(node.value)
        if isinstance(node, ast.Name) and node.id == "pi":
            return math.pi
        if isinstance(node, ast.BinOp) and type(node.op) in _OPS:
            return _OPS[type(node.op)](ev(node.left), ev(node.right))
        if isinstance(node, ast.UnaryOp) and type(node.op) in _OPS:
            return _OPS[type(node.op)](ev(node.operand))
        raise ValueError(text)
    try:
        return ev(ast.parse(text.strip(), mode="eval"))
    except (SyntaxError, ValueError, ArithmeticError, TypeError, RecursionError, MemoryError):
        # ArithmeticError: 1/0, pi**1000 (overflow); RecursionError: '((((...))))'.
        raise ValueError(text) from None


def bundled_robot_path(name: str) -> Path:
    return MODELS_DIR / f"{name}.yaml"


def bundled_robot_names() -> list[str]:
    return sorted(p.stem for p in MODELS_DIR.glob("*.yaml"))


def resolve_robot_path(name_or_path: str | Path) -> Path:
    """A bundled name ('paper_5dof') or a path to a description file."""
    text = str(name_or_path)
    path = Path(text)
    if path.suffix in (".yaml", ".yml") or path.exists() or "/" in text:
        if not path.exists():   # a directory, FIFO, ... is named by read_input_file
            raise DescriptionError(text, "", "file does not exist; expected a path to a robot "
                                   f"description .yaml or a bundled name {bundled_robot_names()}")
        return path
    bundled = bundled_robot_path(text)
    if not bundled.is_file():
        raise DescriptionError(text, "", "is neither a file nor a bundled robot; "
                               f"expected one of {bundled_robot_names()} or a path")
    return bundled


def load_description(name_or_path: str | Path | None = None, *, text: str | None = None,
                     source: str | None = None) -> RobotDescription:
    """Loads, validates and converts a description to SI units (m, rad).

    Args:
        name_or_path: a bundled robot name or a path to a YAML file.
        text: YAML text instead of a file (then `source` names it in errors).

    Raises:
        DescriptionError naming the file and field of the first problem found.
    """
    if text is None:
        path = resolve_robot_path(name_or_path)
        source = str(path)
        with raising_as(DescriptionError):
            text = read_input_file(path, "robot description .yaml")
    source = source or "<robot description>"
    with raising_as(DescriptionError):
        check_structure(read_untyped(text, source) or None, RobotDescription, source)
        try:
            raw = yaml_load_typed(schema=RobotDescription, data=text, allow_yaml_with_no_schema=False)
        except Exception as e:  # Drake's loader: tags it does not know, bad rotations...
            raise DescriptionError(source, "", f"could not be loaded by Drake's YAML loader ({e}); expected "
                                   "a robot description like models/paper_5dof.yaml") from None
        raw.source = source
        if raw.robot_file is not None:
            from drake_mm.robot_file import expand_robot_file   # parses the file: Drake
            raw = expand_robot_file(raw)
        validate(raw)
        si = to_si(raw)
        from drake_mm.plant_builder import check_moving_inertias   # builds a plant: after the cheap checks
        check_moving_inertias(si)
    return si


def _err(d: RobotDescription, field: str, problem: str) -> DescriptionError:
    return DescriptionError(d.source, field, problem)


def _angle(d: RobotDescription, value: Angle, field: str) -> float:
    if isinstance(value, str):
        try:
            value = parse_angle_expression(value)
        except ValueError:
            raise _err(d, field, f"cannot read angle {value!r}; expected a number or an "
                       "expression of numbers and pi such as -pi/2") from None
    require_finite(value, d.source, field)
    return float(value) * ANGLE_UNITS[d.angle_unit]


def _lengths(d: RobotDescription, values, field: str, size: int | None = None, positive=False) -> None:
    """Finite lengths in the file's length_unit, at most MAX_LENGTH_M in magnitude."""
    require_finite(values, d.source, field, size=size, positive=positive)
    require_finite(values, d.source, field, max_abs=MAX_LENGTH_M * LENGTH_UNITS[d.length_unit],
                   unit=f" {d.length_unit}", hint=f" ({MAX_LENGTH_M:g} m; is length_unit: {d.length_unit} right?)")


def _one_of(d: RobotDescription, value, choices, field: str, what: str) -> None:
    if value not in choices:
        raise _err(d, field, f"unknown {what} {value!r}; expected one of {list(choices)}")


def validate(d: RobotDescription) -> None:
    """Semantic checks of a freshly loaded description (in its own units).

    Types and unknown fields are checked before (check_structure); here: values,
    sizes, finiteness and ranges, and the consistency of joints, links and base.
    """
    src = d.source
    if not d.name:
        raise _err(d, "name", "missing; expected a name for the robot")
    if d.name in RESERVED_ROBOT_NAMES:
        raise _err(d, "name", f"{d.name!r} is a name Drake reserves; expected another name")
    _one_of(d, d.length_unit, LENGTH_UNITS, "length_unit", "unit")
    _one_of(d, d.angle_unit, ANGLE_UNITS, "angle_unit", "unit")
    _one_of(d, d.dh_convention, DH_CONVENTIONS, "dh_convention", "convention")
    if not d.joints:
        raise _err(d, "joints", "missing; expected the DH table, one row per joint")
    names = []
    for i, j in enumerate(d.joints):
        f = f"joints[{i}]"
        if not j.name:
            raise _err(d, f"{f}.name", "missing; expected a unique name for every joint")
        if j.name in names:
            raise _err(d, f"{f}.name", f"duplicate joint name {j.name!r}; expected a unique name for every joint")
        if (i >= 3 and j.name in RESERVED_JOINT_NAMES) or j.name.endswith(RESERVED_JOINT_SUFFIXES):
            raise _err(d, f"{f}.name", f"{j.name!r} clashes with the names the plant builder gives its own "
                       f"joints and frames; expected a name that is not {list(RESERVED_JOINT_NAMES)} and "
                       f"does not end in {list(RESERVED_JOINT_SUFFIXES)}")
        names.append(j.name)
        _one_of(d, j.type, JOINT_TYPES, f"{f}.type", "joint type")
        _angle(d, j.alpha, f"{f}.alpha")
        _angle(d, j.theta, f"{f}.theta")
        _lengths(d, j.a, f"{f}.a")
        _lengths(d, j.d, f"{f}.d")

    # Base: the first three DH rows are x, y (prismatic) and heading (revolute).
    b = d.base
    _one_of(d, b.kind, BASE_KINDS, "base.kind", "constraint kind")
    if b.kind == "differential_drive_wheels" and (d.robot_file is None or not d.robot_file.wheel_coordinates):
        raise _err(d, "base.kind", "differential_drive_wheels keeps a robot file's wheel joints in q; expected "
                   "robot_file with wheel_coordinates: true, or base kind differential_drive")
    if len(b.joints) != 3:
        raise _err(d, "base.joints", f"has {len(b.joints)} joint names; expected 3 [x, y, heading]")
    for i, name in enumerate(b.joints):
        if name not in names:
            raise _err(d, f"base.joints[{i}]", f"unknown joint {name!r}; expected one of {names}")
    if b.joints != names[:3]:
        raise _err(d, "base.joints", f"is {b.joints}; expected the first three DH rows {names[:3]} "
                   "(the base joints must be the first three rows)")
    types = [d.joints[i].type for i in range(3)]
    if types != ["prismatic", "prismatic", "revolute"]:
        raise _err(d, "joints", f"the base rows are {types}; expected prismatic, prismatic, revolute")
    for field in ("wheel_radius", "axle_track", "wheelbase"):
        value = getattr(b, field)
        if value is not None:
            _lengths(d, value, f"base.{field}", positive=True)
    if b.kind == "car_like":
        if b.steering_joint is None or b.wheelbase is None:
            raise _err(d, "base", "a car_like base needs 'steering_joint' (the DH row right after the "
                       "heading) and 'wheelbase' (rear to front axle)")
        if len(names) < 4 or b.steering_joint != names[3]:
            raise _err(d, "base.steering_joint", f"is {b.steering_joint!r}; expected the fourth DH row "
                       f"{names[3] if len(names) > 3 else '(missing)'!r}: the steering row follows the heading")
        row = d.joints[3]
        if row.type != "revolute" or _angle(d, row.alpha, "") != 0.0 or row.a != 0.0:
            raise _err(d, "joints[3]", "the steering row must be revolute with alpha: 0 and a: 0 (it turns "
                       "about the vertical axis through the front axle; theta and d are free)")
    else:
        for field in ("steering_joint", "wheelbase"):
            if getattr(b, field) is not None:
                raise _err(d, f"base.{field}", f"is only for a car_like base, not {b.kind}; remove it")

    seen = set()
    for i, link in enumerate(d.links):
        f = f"links[{i}]"
        if link.joint not in names:
            raise _err(d, f"{f}.joint", f"unknown joint {link.joint!r}; expected one of {names}")
        if link.joint in seen:
            raise _err(d, f"{f}.joint", f"a second link for joint {link.joint!r}; expected one link per joint")
        seen.add(link.joint)
        if link.mass is None:
            raise _err(d, f"{f}.mass", "missing; expected the link mass in kg")
        require_finite(link.mass, src, f"{f}.mass", positive=True, max_abs=MAX_MASS_KG, unit=" kg")
        if (link.box is None) == (link.inertia is None):
            raise _err(d, f"{f}", "has " + ("both" if link.box is not None else "neither") + " 'box' and "
                       "'inertia'; expected exactly one of 'box' [lx, ly, lz] or 'inertia' "
                       "[Ixx, Iyy, Izz, Ixy, Ixz, Iyz]")
        if link.box is not None:
            _lengths(d, link.box, f"{f}.box", size=3, positive=True)
        else:
            require_finite(link.inertia, src, f"{f}.inertia", size=6, max_abs=MAX_INERTIA_KG_M2, unit=" kg m^2")
            Ixx, Iyy, Izz, Ixy, Ixz, Iyz = link.inertia
            if not RotationalInertia(Ixx, Iyy, Izz, Ixy, Ixz, Iyz).CouldBePhysicallyValid():
                raise _err(d, f"{f}.inertia", "is not physically valid; expected non-negative moments whose "
                           "principal moments satisfy the triangle inequality (Ixx + Iyy >= Izz, ...)")
        _lengths(d, link.center_of_mass, f"{f}.center_of_mass", size=3)
        for k, vis in enumerate(link.visuals):
            vf = f"{f}.visuals[{k}]"
            _one_of(d, vis.shape, VISUAL_SIZES, f"{vf}.shape", "shape")
            _lengths(d, vis.size, f"{vf}.size", size=VISUAL_SIZES[vis.shape], positive=True)
            _lengths(d, vis.position, f"{vf}.position", size=3)
            require_finite(vis.rpy_deg, src, f"{vf}.rpy_deg", size=3)
            require_finite(vis.color, src, f"{vf}.color", size=4, nonnegative=True, max_abs=1.0,
                           hint=" (RGBA values are in [0, 1])")
    # Every body from the heading on needs mass, or the reduced mass matrix is singular.
    for name in names[2:]:
        if name not in seen and not (d.robot_file is not None and name == names[2]):   # the file's base link
            raise _err(d, "links", f"joint {name!r} has no link; expected one with its mass and box or inertia")

    if d.arm_model is not None:
        _validate_arm_model(d, names)
    num_actuators = d.num_positions - BASE_CONSTRAINTS[b.kind]
    for field in ("torque_limits", "velocity_limits"):
        value = getattr(d.actuators, field)
        if value is not None:
            require_finite(value, src, f"actuators.{field}", size=num_actuators, positive=True,
                           hint=f" (one per actuator, n - k = {num_actuators} for a {b.kind} base)"
                           if len(value) != num_actuators else "")

    _one_of(d, d.task.kind, TASK_KINDS, "task.kind", "task")
    _validate_tool_frame(d)
    _validate_world_from_frame0(d)


def _validate_tool_frame(d: RobotDescription) -> None:
    offset, field = d.task.end_effector_offset, "task.end_effector_offset"
    if len(offset) not in (3, 6):
        raise _err(d, field, f"has {len(offset)} values; expected [x, y, z] or [x, y, z, roll, pitch, yaw] "
                   f"(a tool frame; lengths in {d.length_unit}, angles in {d.angle_unit})")
    for i, x in enumerate(offset[:3]):
        if isinstance(x, str):
            raise _err(d, f"{field}[{i}]", f"is {x!r}; expected a number in {d.length_unit}")
    _lengths(d, list(offset[:3]), field)
    for i, angle in enumerate(offset[3:], start=3):
        _angle(d, angle, f"{field}[{i}]")


PACKAGE_NAME = "drake_mm"


def configure_parser(parser):
    """Registers models/package.xml, so 'package://drake_mm/<file>' resolves; returns the parser."""
    if not parser.package_map().Contains(PACKAGE_NAME):
        parser.package_map().AddPackageXml(str(package_xml()))
    return parser


def _resolve_arm_file(d: RobotDescription) -> Path:
    text = d.arm_model.file
    if not text:
        raise _err(d, "arm_model.file", "missing; expected a URDF or SDFormat file, "
                   "'package://drake_mm/<file>' or a path relative to the description file")
    if text.startswith("package://"):
        from pydrake.multibody.parsing import PackageMap
        package_map = PackageMap()
        package_map.AddPackageXml(str(package_xml()))
        try:
            path = Path(package_map.ResolveUrl(text))
        except Exception as e:
            raise _err(d, "arm_model.file", f"{text!r} cannot be resolved ({e}); expected "
                       "'package://drake_mm/<file>' with <file> under models/") from None
    else:
        path = Path(text)
        if not path.is_absolute() and d.source and Path(d.source).is_file():
            path = Path(d.source).resolve().parent / path
    if not path.is_file():
        raise _err(d, "arm_model.file", f"{text!r}: file {str(path)!r} does not exist; expected a URDF or "
                   "SDFormat file ('package://drake_mm/<file>' or a path relative to the description file)")
    if path.suffix.lower() not in (".urdf", ".sdf", ".xml"):
        raise _err(d, "arm_model.file", f"{text!r} is not a .urdf or .sdf file")
    return path


def _arm_packages(d: RobotDescription) -> list[tuple[str, str]]:
    """arm_model.packages as (name, absolute directory), each checked."""
    pairs = []
    for i, package in enumerate(d.arm_model.packages):
        f = f"{d.arm_model.field}.packages[{i}]"
        if not package.name or package.name == PACKAGE_NAME:
            raise _err(d, f"{f}.name", f"is {package.name!r}; expected the name in the file's package://NAME/ "
                       f"URLs (not {PACKAGE_NAME!r}, which is models/)")
        directory = Path(package.path)
        if not directory.is_absolute() and d.source and Path(d.source).is_file():
            directory = Path(d.source).resolve().parent / directory
        if not directory.is_dir():
            raise _err(d, f"{f}.path", f"{package.path!r}: directory {str(directory)!r} does not exist; expected "
                       "the package's directory (absolute or relative to the description file)")
        pairs.append((package.name, str(directory)))
    return pairs


def _locked_joints(d: RobotDescription, arm: ArmModel, path: Path) -> list[tuple[str, float]]:
    """arm_model.locked_joints as (name, position in rad or m), the unit by the file's joint type."""
    from drake_mm.arm_file import ArmFileError, read_joint_types
    try:
        types = read_joint_types(path)
    except ArmFileError as e:
        raise _err(d, f"{arm.field}.file", f"{arm.file!r} {e}") from None
    movable = sorted(name for name, kind in types.items() if kind in ("revolute", "continuous", "prismatic"))
    pairs, seen = [], set()
    for i, lock in enumerate(arm.locked_joints):
        f = f"{arm.field}.locked_joints[{i}]"
        if lock.name in seen:
            raise _err(d, f"{f}.name", f"{lock.name!r} is given twice; expected each joint once")
        if lock.name not in movable:
            raise _err(d, f"{f}.name", f"is {lock.name!r}, not a revolute, continuous or prismatic joint of "
                       f"{arm.file!r}; expected one of {movable}")
        seen.add(lock.name)
        if types[lock.name] == "prismatic":
            if isinstance(lock.position, str):
                raise _err(d, f"{f}.position", f"is {lock.position!r}; expected a number in {d.length_unit}")
            _lengths(d, lock.position, f"{f}.position")
            value = float(lock.position) / LENGTH_UNITS[d.length_unit]
        else:
            value = _angle(d, lock.position, f"{f}.position")
        pairs.append((lock.name, value))
    return pairs


def _validate_arm_model(d: RobotDescription, names: list[str]) -> None:
    """Resolves and parses the arm file into a scratch plant (no diagram systems) and fills
    arm_model.path, .joints (plant order) and .reach."""
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
    from pydrake.systems.framework import DiagramBuilder

    from drake_mm import file_access
    from drake_mm.arm_file import ArmFileError, add_arm_file
    arm = d.arm_model
    if arm.mount_joint not in names[2:]:
        raise _err(d, "arm_model.mount_joint", f"is {arm.mount_joint!r}; expected a DH row carrying a body, "
                   f"one of {names[2:]} (e.g. the heading {names[2]!r} for frame {{3}})")
    _validate_fixed_pose(d, arm.mount_pose, "arm_model.mount_pose")
    arm.resolved_packages = _arm_packages(d)
    path = _resolve_arm_file(d)
    field, where = f"{arm.field}.file", f"{arm.file!r}"
    # What a description may read (drake_mm/file_access.py): the arm file, and below its meshes.
    path = file_access.check_under_roots(path, d, MODELS_DIR, field, arm.file)
    arm.resolved_locked = _locked_joints(d, arm, path)
    # With a SceneGraph, so that the visuals' mesh URLs are resolved here and not in the first run.
    plant, scene_graph = AddMultibodyPlantSceneGraph(DiagramBuilder(), time_step=0.0)
    try:
        parts = add_arm_file(plant, configure_parser(Parser(plant)), path, arm.resolved_packages,
                             dict(arm.resolved_locked))
    except ArmFileError as e:
        text = str(e)
        raise _err(d, field, f"{where}{' ' if text.startswith(('has ', 'could ')) else ': '}{text}") from None
    except Exception as e:
        text = one_line_error(e).replace("<literal-string>.urdf", path.name)   # URDFs are parsed from text
        unknown = re.search(r"unknown package '([^']+)'", text)
        expected = (f"{arm.field}.packages: [{{name: {unknown.group(1)}, path: <its directory>}}] for its "
                    "package:// URLs") if unknown else "a valid URDF or SDFormat file"
        raise _err(d, field, f"{where} could not be parsed by Drake ({text}); expected {expected}") from None
    instances, bodies, joints, root = parts.instances, parts.bodies, parts.joints, parts.root
    file_access.check_plant_geometry(plant, scene_graph, instances, d, MODELS_DIR, field)
    for joint in joints:
        if joint.num_positions() != 0 and (joint.type_name() not in JOINT_TYPES or joint.num_positions() != 1):
            raise _err(d, field, f"{where}: joint {joint.name()!r} is a {joint.type_name()} joint with "
                       f"{joint.num_positions()} positions; expected 1-dof revolute or prismatic joints "
                       "(or fixed ones)")
    frames = [plant.get_frame(i) for m in instances for i in plant.GetFrameIndices(m)]
    ee = [f for f in frames if f.name() == arm.end_effector_frame]
    if len(ee) != 1:
        known = sorted({f.name() for f in frames if not f.name().startswith("__")})
        raise _err(d, f"{arm.field}.end_effector_frame", f"is {arm.end_effector_frame!r}, " +
                   ("not a frame" if not ee else "ambiguous (several frames)") + f" of {where}; "
                   f"expected one of {known}")
    moving = [j for j in joints if j.num_positions() == 1]
    for joint in moving:
        if joint.name() in names:
            raise _err(d, field, f"{where}: joint {joint.name()!r} has the name of a DH row; expected "
                       "unique joint names")
    plant.WeldFrames(plant.world_frame(), root.body_frame())
    plant.Finalize()
    s = LENGTH_UNITS[d.length_unit]
    offsets = [j.frame_on_parent().GetFixedPoseInBodyFrame() for j in joints] + \
              [j.frame_on_child().GetFixedPoseInBodyFrame() for j in joints] + [ee[0].GetFixedPoseInBodyFrame()]
    arm.path = str(path)
    arm.notes = list(parts.notes)
    if parts.notes and (d.source, str(path)) not in _NOTED:   # once per process: loads repeat (cache, Robot)
        _NOTED.add((d.source, str(path)))
        warnings.warn(f"{d.source}: {arm.field}.file: {where} mounted with changes: {'; '.join(parts.notes)}",
                      ArmFileNote, stacklevel=4)
    arm.joints = [(j.name(), j.type_name()) for j in sorted(moving, key=lambda j: j.position_start())]
    arm.reach = (float(np.linalg.norm(arm.mount_pose.GetDeterministicValue().translation())) / s
                 + sum(float(np.linalg.norm(X.translation())) for X in offsets))


def one_line_error(e: Exception) -> str:
    return " ".join(str(e).split())[:300]


def _validate_fixed_pose(d: RobotDescription, X, field: str) -> None:
    if X.base_frame not in (None, ""):
        raise _err(d, f"{field}.base_frame", f"is {X.base_frame!r}; expected no base_frame")
    if not X.IsDeterministic():
        raise _err(d, field, "is random (!Uniform, !Gaussian, ...); expected a fixed pose "
                   "such as {translation: [0, 0, 0], rotation: !Rpy {deg: [0, 0, 0]}}")
    try:
        pose = X.GetDeterministicValue()
    except Exception as e:
        raise _err(d, f"{field}.rotation", f"cannot be evaluated ({e}); expected finite angles") from None
    _lengths(d, list(pose.translation()), f"{field}.translation", size=3)
    R = pose.rotation().matrix()
    if not (np.all(np.isfinite(R)) and np.allclose(R.T @ R, np.eye(3), atol=1e-9)
            and abs(np.linalg.det(R) - 1.0) < 1e-9):
        raise _err(d, f"{field}.rotation", "is not a rotation; expected e.g. !Rpy {deg: [0, 0, 90]}")


def _validate_world_from_frame0(d: RobotDescription) -> None:
    """A fixed, finite pose: Drake's schema also allows random ones (!Uniform ...)."""
    X = d.world_from_frame0
    if X.base_frame not in (None, "", "world"):
        raise _err(d, "world_from_frame0.base_frame", f"is {X.base_frame!r}; expected no base_frame "
                   "(frame {0} is posed in the world)")
    if not X.IsDeterministic():
        raise _err(d, "world_from_frame0", "is random (!Uniform, !Gaussian, ...); expected a fixed pose "
                   "such as {translation: [0, 0, 0], rotation: !Rpy {deg: [0, 90, 0]}}")
    try:
        pose = X.GetDeterministicValue()
    except Exception as e:   # e.g. NaN angles ("NaN is detected during Symbolic computation")
        raise _err(d, "world_from_frame0.rotation", f"cannot be evaluated ({e}); expected finite angles "
                   "such as !Rpy {deg: [0, 90, 0]}") from None
    _lengths(d, list(pose.translation()), "world_from_frame0.translation", size=3)
    R = pose.rotation().matrix()
    if not (np.all(np.isfinite(R)) and np.allclose(R.T @ R, np.eye(3), atol=1e-9)
            and abs(np.linalg.det(R) - 1.0) < 1e-9):
        raise _err(d, "world_from_frame0.rotation", "is not a rotation (an !AngleAxis axis of zero length?); "
                   "expected e.g. !Rpy {deg: [0, 90, 0]} or !AngleAxis {angle_deg: 90, axis: [0, 1, 0]}")


def to_si(d: RobotDescription) -> RobotDescription:
    """Returns a copy in metres and radians (angles as floats)."""
    s = LENGTH_UNITS[d.length_unit]

    def scale(v):
        return None if v is None else [float(x) / s for x in v]

    joints = [dataclasses.replace(j, alpha=_angle(d, j.alpha, ""), theta=_angle(d, j.theta, ""),
                                  a=j.a / s, d=j.d / s) for j in d.joints]
    links = []
    for link in d.links:
        visuals = []
        for v in link.visuals:
            # Radius and length scale alike; only sizes and positions carry units.
            visuals.append(dataclasses.replace(v, size=scale(v.size), position=scale(v.position)))
        links.append(dataclasses.replace(link, box=scale(link.box), center_of_mass=scale(link.center_of_mass),
                                         visuals=visuals))
    base = dataclasses.replace(
        d.base, wheel_radius=None if d.base.wheel_radius is None else d.base.wheel_radius / s,
        axle_track=None if d.base.axle_track is None else d.base.axle_track / s,
        wheelbase=None if d.base.wheelbase is None else d.base.wheelbase / s)
    X = copy.deepcopy(d.world_from_frame0)   # a Drake config struct, not a dataclass
    # (via the value: the translation may be written as a tagged !DeterministicVector)
    X.translation = [float(x) / s for x in d.world_from_frame0.GetDeterministicValue().translation()]
    offset = d.task.end_effector_offset
    task = dataclasses.replace(d.task, end_effector_offset=scale(offset[:3]) + [
        _angle(d, angle, "") for angle in offset[3:]])
    arm = d.arm_model
    if arm is not None:
        X_mount = copy.deepcopy(arm.mount_pose)
        X_mount.translation = [float(x) / s for x in arm.mount_pose.GetDeterministicValue().translation()]
        arm = dataclasses.replace(arm, mount_pose=X_mount, joints=list(arm.joints), notes=list(arm.notes),
                                  resolved_packages=list(arm.resolved_packages),
                                  resolved_locked=list(arm.resolved_locked))
    return dataclasses.replace(d, length_unit="m", angle_unit="rad", joints=joints, links=links,
                               base=base, world_from_frame0=X, task=task, arm_model=arm)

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
import typing
from pathlib import Path

from pydrake.common.schema import Transform
from pydrake.common.yaml import yaml_load_typed
from pydrake.multibody.tree import RotationalInertia

from drake_mm.schema_check import InputError, check_structure, raising_as, read_untyped, require_finite

MODELS_DIR = Path(__file__).resolve().parent.parent / "models"

# Divisors to metres: dividing (not multiplying by 0.001) keeps 237 mm exactly 0.237 m.
LENGTH_UNITS = {"m": 1.0, "cm": 100.0, "mm": 1000.0}
ANGLE_UNITS = {"rad": 1.0, "deg": math.pi / 180.0}
JOINT_TYPES = ("revolute", "prismatic")
DH_CONVENTIONS = ("standard", "modified")
# Base kinds that `constraints` implements; car-like is reserved for later work.
BASE_KINDS = ("differential_drive", "omnidirectional")
TASK_KINDS = ("planar_posture", "position")
VISUAL_SIZES = {"box": 3, "cylinder": 2, "sphere": 1}


class DescriptionError(InputError):
    """A malformed robot description; the message names file, field and fix."""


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
    kind: str = "differential_drive"   # differential_drive | omnidirectional
    wheel_radius: typing.Optional[float] = None   # length_unit; informative for now
    axle_track: typing.Optional[float] = None     # length_unit; informative for now


@dataclasses.dataclass
class Task:
    """Task coordinates r = f(q) (eq. 4)."""
    kind: str = "planar_posture"   # planar_posture (x_e, y_e, psi_e) | position (x_e, y_e, z_e)
    end_effector_offset: typing.List[float] = dataclasses.field(
        default_factory=lambda: [0.0, 0.0, 0.0])   # point E in the last DH frame, length_unit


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
    # Where the description came from, for error messages (not a YAML field).
    source: typing.Optional[str] = None

    @property
    def num_positions(self) -> int:
        return len(self.joints)

    def link_for(self, joint_name: str) -> Link | None:
        return next((link for link in self.links if link.joint == joint_name), None)

    def base_joint_indices(self) -> list[int]:
        names = [j.name for j in self.joints]
        return [names.index(b) for b in self.base.joints]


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
    except (SyntaxError, ValueError, ZeroDivisionError, TypeError):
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
        if not path.is_file():
            raise DescriptionError(text, "", "file does not exist; give a path to a robot "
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
        text = path.read_text()
    source = source or "<robot description>"
    with raising_as(DescriptionError):
        check_structure(read_untyped(text, source) or None, RobotDescription, source)
        try:
            raw = yaml_load_typed(schema=RobotDescription, data=text, allow_yaml_with_no_schema=False)
        except Exception as e:  # Drake's loader: tags it does not know, bad rotations...
            raise DescriptionError(source, "", f"could not be loaded by Drake's YAML loader: {e}") from None
        raw.source = source
        validate(raw)
    return to_si(raw)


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


def validate(d: RobotDescription) -> None:
    """Semantic checks of a freshly loaded description (in its own units)."""
    src = d.source
    if not d.name:
        raise _err(d, "name", "missing; give the robot a name")
    if d.length_unit not in LENGTH_UNITS:
        raise _err(d, "length_unit", f"unknown unit {d.length_unit!r}; expected one of {list(LENGTH_UNITS)}")
    if d.angle_unit not in ANGLE_UNITS:
        raise _err(d, "angle_unit", f"unknown unit {d.angle_unit!r}; expected one of {list(ANGLE_UNITS)}")
    if d.dh_convention not in DH_CONVENTIONS:
        raise _err(d, "dh_convention", f"unknown convention {d.dh_convention!r}; expected one of "
                   f"{list(DH_CONVENTIONS)}")
    if not d.joints:
        raise _err(d, "joints", "missing; expected the DH table, one row per joint")
    names = []
    for i, j in enumerate(d.joints):
        f = f"joints[{i}]"
        if not j.name:
            raise _err(d, f"{f}.name", "missing; every joint needs a unique name")
        if j.name in names:
            raise _err(d, f"{f}.name", f"duplicate joint name {j.name!r}")
        names.append(j.name)
        if j.type not in JOINT_TYPES:
            raise _err(d, f"{f}.type", f"unknown joint type {j.type!r}; expected one of {list(JOINT_TYPES)}")
        _angle(d, j.alpha, f"{f}.alpha")
        _angle(d, j.theta, f"{f}.theta")
        require_finite(j.a, src, f"{f}.a")
        require_finite(j.d, src, f"{f}.d")

    # Base: the first three DH rows are x, y (prismatic) and heading (revolute).
    b = d.base
    if b.kind not in BASE_KINDS:
        raise _err(d, "base.kind", f"unknown constraint kind {b.kind!r}; expected one of {list(BASE_KINDS)}")
    if len(b.joints) != 3:
        raise _err(d, "base.joints", f"expected 3 joint names [x, y, heading], got {len(b.joints)}")
    for i, name in enumerate(b.joints):
        if name not in names:
            raise _err(d, f"base.joints[{i}]", f"unknown joint {name!r}; expected one of {names}")
    if b.joints != names[:3]:
        raise _err(d, "base.joints", f"the base joints must be the first three DH rows {names[:3]}, "
                   f"got {b.joints}")
    types = [d.joints[i].type for i in range(3)]
    if types != ["prismatic", "prismatic", "revolute"]:
        raise _err(d, "joints", f"the base rows must be prismatic, prismatic, revolute; got {types}")
    for field in ("wheel_radius", "axle_track"):
        value = getattr(b, field)
        if value is not None:
            require_finite(value, src, f"base.{field}", positive=True)

    seen = set()
    for i, link in enumerate(d.links):
        f = f"links[{i}]"
        if link.joint not in names:
            raise _err(d, f"{f}.joint", f"unknown joint {link.joint!r}; expected one of {names}")
        if link.joint in seen:
            raise _err(d, f"{f}.joint", f"a second link for joint {link.joint!r}; give one per joint")
        seen.add(link.joint)
        if link.mass is None:
            raise _err(d, f"{f}.mass", "missing; expected the link mass in kg")
        require_finite(link.mass, src, f"{f}.mass", positive=True)
        if (link.box is None) == (link.inertia is None):
            raise _err(d, f"{f}", "expected exactly one of 'box' [lx, ly, lz] or 'inertia' "
                       "[Ixx, Iyy, Izz, Ixy, Ixz, Iyz]")
        if link.box is not None:
            require_finite(link.box, src, f"{f}.box", size=3, positive=True)
        else:
            require_finite(link.inertia, src, f"{f}.inertia", size=6)
            Ixx, Iyy, Izz, Ixy, Ixz, Iyz = link.inertia
            if not RotationalInertia(Ixx, Iyy, Izz, Ixy, Ixz, Iyz).CouldBePhysicallyValid():
                raise _err(d, f"{f}.inertia", "is not physically valid: the moments must be "
                           "non-negative, the principal moments must satisfy the triangle "
                           "inequality (Ixx + Iyy >= Izz, ...)")
        require_finite(link.center_of_mass, src, f"{f}.center_of_mass", size=3)
        for k, vis in enumerate(link.visuals):
            vf = f"{f}.visuals[{k}]"
            if vis.shape not in VISUAL_SIZES:
                raise _err(d, f"{vf}.shape", f"unknown shape {vis.shape!r}; expected one of {list(VISUAL_SIZES)}")
            require_finite(vis.size, src, f"{vf}.size", size=VISUAL_SIZES[vis.shape], positive=True)
            require_finite(vis.position, src, f"{vf}.position", size=3)
            require_finite(vis.rpy_deg, src, f"{vf}.rpy_deg", size=3)
            require_finite(vis.color, src, f"{vf}.color", size=4, nonnegative=True)
            if max(vis.color) > 1:
                raise _err(d, f"{vf}.color", "expected RGBA values in [0, 1]")
    # Every body from the heading on needs mass, or the reduced mass matrix is singular.
    for name in names[2:]:
        if name not in seen:
            raise _err(d, "links", f"joint {name!r} has no link; add one with its mass and box or inertia")

    if d.task.kind not in TASK_KINDS:
        raise _err(d, "task.kind", f"unknown task {d.task.kind!r}; expected one of {list(TASK_KINDS)}")
    require_finite(d.task.end_effector_offset, src, "task.end_effector_offset", size=3)
    require_finite(list(d.world_from_frame0.translation), src, "world_from_frame0.translation", size=3)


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
        axle_track=None if d.base.axle_track is None else d.base.axle_track / s)
    X = copy.deepcopy(d.world_from_frame0)   # a Drake config struct, not a dataclass
    X.translation = [float(x) / s for x in d.world_from_frame0.translation]
    task = dataclasses.replace(d.task, end_effector_offset=scale(d.task.end_effector_offset))
    return dataclasses.replace(d, length_unit="m", angle_unit="rad", joints=joints, links=links,
                               base=base, world_from_frame0=X, task=task)

"""The robot description's dataclasses: the schema a description file is loaded into.

A description is the paper's view of a wheeled mobile manipulator (Section 3):
one Denavit-Hartenberg chain whose first joints are the base's (x, y prismatic,
heading revolute, Table 1), link inertial data (Table 2), the wheel constraint
kind (eq. 12) and the task coordinates (eq. 4). Each field's comment says its unit;
Drake's `yaml_load_typed` fills them, `description/checks` checks them, and
`plant_builder` turns a description into a MultibodyPlant.
"""

import dataclasses
import math
import typing

from pydrake.common.schema import Transform

from drake_mm.io.errors import InputError

# Divisors to metres: dividing (not multiplying by 0.001) keeps 237 mm exactly 0.237 m.
LENGTH_UNITS = {"m": 1.0, "cm": 100.0, "mm": 1000.0}
ANGLE_UNITS = {"rad": 1.0, "deg": math.pi / 180.0}
JOINT_TYPES = ("revolute", "prismatic")
DH_CONVENTIONS = ("standard", "modified")
# Base kinds that `constraints` implements (a user's own A(q): constraints.CustomConstraint, Python only).
# differential_drive_wheels (the wheel angles in q, drake_mm/model/wheel_rolling.py) only from robot_file.wheel_coordinates.
BASE_KINDS = ("differential_drive", "omnidirectional", "car_like", "differential_drive_wheels")
# Number of wheel constraints k of each kind (n − k actuators).
BASE_CONSTRAINTS = {"differential_drive": 1, "omnidirectional": 0, "car_like": 2, "differential_drive_wheels": 3}
TASK_KINDS = ("planar_posture", "position", "pose")
TASK_SIZES = {"planar_posture": 3, "position": 3, "pose": 6}   # rows of r per task frame of each kind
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
# The package name of models/ in 'package://drake_mm/<file>' (models/package.xml).
PACKAGE_NAME = "drake_mm"


class DescriptionError(InputError):
    """A malformed robot description; the message names file, field and fix."""


class ArmFileNote(UserWarning):
    """What the loader changed in a stock arm file to mount it (also in arm_model.notes)."""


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
    # [lower, upper] of the joint variable, in length_unit (prismatic) or angle_unit (revolute);
    # -.inf / .inf for one side; none: unlimited.
    limits: typing.Optional[typing.List[float]] = None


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
    # A differential drive's wheel envelope, the same for both drive wheels (the QP bounds it, every run
    # reports it): |ω_L|, |ω_R| in rad/s and each wheel's torque in N·m (SI whatever length_unit says).
    wheel_speed_limit: typing.Optional[float] = None
    wheel_torque_limit: typing.Optional[float] = None


@dataclasses.dataclass
class TaskFrame:
    """One end-effector frame of a task over several frames (Task.frames)."""
    # Labels its rows (`left.x_e`, ...) in logs, plots and summaries; the frame's name when empty.
    name: str = ""
    # A frame (link) of the arm or robot file, or a DH row's name (the frame that row ends in);
    # empty: the robot's end-effector frame (arm_model/robot_file end_effector_frame, else the last DH frame).
    frame: str = ""
    kind: str = "position"   # position | pose (planar_posture is a single-frame task: Task.kind)
    end_effector_offset: typing.List[Angle] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])

    @property
    def size(self) -> int:
        """Its rows of r: 3, or 6 for a pose."""
        return TASK_SIZES[self.kind]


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
    # Or several end-effector frames (two hands): r stacks each frame's rows in this order, and then
    # `kind` and `end_effector_offset` above stay unset (each frame has its own).
    frames: typing.List[TaskFrame] = dataclasses.field(default_factory=list)


@dataclasses.dataclass
class Actuators:
    """Optional limits per actuator, in the order of η (e.g. v, φ̇, arm joints):
    torque_limits in N (forward force) or N·m, velocity_limits in m/s or rad/s.

    An arm or robot file's joints bring their own (`<limit velocity effort>`): the loader fills
    their entries from the file where a list is not given or an entry is null; a number here
    overrides the file's (.inf: no limit). After loading every entry is a number (inf: none), and
    a list without a finite one is None: no actuator has that limit."""
    torque_limits: typing.Optional[typing.List[typing.Optional[float]]] = None
    velocity_limits: typing.Optional[typing.List[typing.Optional[float]]] = None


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
    `packages` (drake_mm/io/file_access.py). Its joints (each 1-dof revolute or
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
    # Each of `joints`' [lower, upper] position limits from the file (m or rad; ±inf where it gives none,
    # e.g. a URDF continuous joint).
    position_limits: typing.List[typing.Tuple[float, float]] = dataclasses.field(default_factory=list,
                                                                                metadata={"yaml": False})
    # Each of `joints`' velocity (m/s or rad/s) and effort (N or N·m) limit from the file (URDF
    # <limit velocity effort>, SDFormat <axis><limit><velocity><effort>); inf where it gives none.
    velocity_limits: typing.List[float] = dataclasses.field(default_factory=list, metadata={"yaml": False})
    effort_limits: typing.List[float] = dataclasses.field(default_factory=list, metadata={"yaml": False})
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
    """A whole mobile manipulator from its own URDF or SDFormat file (drake_mm/model/robot_file.py).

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
    def num_actuators(self) -> int:
        """m = n − k, the size of η and τ: k wheel constraints of the base kind (BASE_CONSTRAINTS)."""
        return self.num_positions - BASE_CONSTRAINTS[self.base.kind]

    @property
    def position_names(self) -> list[str]:
        """q's names: the DH rows, then the arm file's joints."""
        return [name for name, _ in self.position_joints]

    @property
    def position_joints(self) -> list[tuple[str, str]]:
        """(name, type) of every position: the DH rows, then the arm file's joints."""
        rows = [(j.name, j.type) for j in self.joints]
        return rows + (list(self.arm_model.joints) if self.arm_model is not None else [])

    def position_limits(self):
        """(lower, upper): each coordinate of q's limits in SI (m, rad), ±inf where it has none: the DH
        rows' `limits`, then the arm file's joints as the file limits them. Call on the loaded (SI)
        description."""
        import numpy as np   # the description layer's dataclasses need no numpy otherwise
        lower, upper = np.full(self.num_positions, -np.inf), np.full(self.num_positions, np.inf)
        for i, joint in enumerate(self.joints):
            if joint.limits is not None:
                lower[i], upper[i] = joint.limits
        if self.arm_model is not None:
            for k, (lo, hi) in enumerate(self.arm_model.position_limits):
                lower[len(self.joints) + k], upper[len(self.joints) + k] = lo, hi
        return lower, upper

    def with_position_limits(self, limits) -> "RobotDescription":
        """A copy whose q has these (lower, upper) limits (SI, one pair per coordinate): the DH rows'
        `limits` and the arm file's joints' limits replaced; this description is left as it is."""
        rows = len(self.joints)
        joints = [dataclasses.replace(j, limits=[float(lo), float(hi)]) for j, (lo, hi) in zip(self.joints, limits)]
        arm = self.arm_model if self.arm_model is None else dataclasses.replace(
            self.arm_model, position_limits=[(float(lo), float(hi)) for lo, hi in limits[rows:]])
        return dataclasses.replace(self, joints=joints, arm_model=arm)

    def task_frames(self) -> list[TaskFrame]:
        """The task's frames, named: Task.frames, or the one frame that `task.kind` and
        `task.end_effector_offset` describe (named "" so that its rows keep their plain names)."""
        if not self.task.frames:
            return [TaskFrame(name="", frame="", kind=self.task.kind,
                              end_effector_offset=list(self.task.end_effector_offset))]
        return [dataclasses.replace(f, name=f.name or f.frame or self.end_effector_frame_name())
                for f in self.task.frames]

    def end_effector_frame_name(self) -> str:
        """The frame a task frame with no `frame` uses: the file's end_effector_frame, else the last DH row."""
        for part in (self.robot_file, self.arm_model):
            if part is not None and part.end_effector_frame:
                return part.end_effector_frame
        return self.joints[-1].name if self.joints else "end_effector"

    def link_for(self, joint_name: str) -> Link | None:
        return next((link for link in self.links if link.joint == joint_name), None)


def has_wheels(description) -> bool:
    """A differential drive whose wheel radius and axle track are known (wheel speeds, torques)."""
    base = description.base
    return base.kind == "differential_drive" and bool(base.wheel_radius) and bool(base.axle_track)

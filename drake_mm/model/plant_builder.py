"""MultibodyPlants from one robot description, in two formulations.

- "planar" (the default): the base body on a PlanarJoint (x, y,
  heading) plus the arm's 1-dof joints.
- "dh" (the paper's literal chain, Section 3): prismatic, prismatic, revolute,
  then the arm, every row a Drake joint, the first two bodies massless.

Both put DH frame {i} at the body frame of body i and use the description's
joint order for q, so q and v mean the same in both. For these joints q̇ = v.

A car_like base's steering row (row 4, `base.steering_joint`) is a branch, not
a link of the chain: its parent frame is the front-axle frame {3}·Tx(wheelbase)
on the heading body, its body carries the steered wheel's inertia, and the
next DH row hangs on frame {3} again. The heading frame's x axis must be the
driving direction (at q = 0, world x), which `steering_parent_offset` checks.
"""

import dataclasses

import numpy as np
from pydrake.geometry import Box, Cylinder, Sphere
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import (
    FixedOffsetFrame,
    PlanarJoint,
    PrismaticJoint,
    RevoluteJoint,
    RotationalInertia,
    SpatialInertia,
    UnitInertia,
)

from drake_mm.description.arm_section import arm_roots
from drake_mm.model.arm_file import add_arm_file, configure_parser
from drake_mm.description.types import DescriptionError, RobotDescription
from drake_mm.model.dh import dh_transform, joint_frames, snap_rotation

PLANT_KINDS = ("planar", "dh")


@dataclasses.dataclass
class RobotHandles:
    """What a plant builder added; frames looked up once, by name."""
    plant: MultibodyPlant
    plant_kind: str         # "planar" or "dh" (PLANT_KINDS)
    model_instance: object
    bodies: list            # bodies[i] carries DH frame {i+1}; None for no body
    joints: list            # Drake joints in plant order
    end_effector_frame: object   # the task's first frame E
    base_body: object       # the body carrying the heading frame (frame {3})
    # One frame per task frame (RobotDescription.task_frames), the first is end_effector_frame.
    task_frames: list = dataclasses.field(default_factory=list)


def world_from_frame0(description: RobotDescription) -> RigidTransform:
    X = description.world_from_frame0.GetDeterministicValue()
    return RigidTransform(snap_rotation(X.rotation()), X.translation())


def _spatial_inertia(link) -> SpatialInertia:
    p_BoBcm = np.asarray(link.center_of_mass, dtype=float)
    if link.box is not None:
        I_Bcm = UnitInertia.SolidBox(*link.box) * link.mass
    else:
        Ixx, Iyy, Izz, Ixy, Ixz, Iyz = link.inertia
        I_Bcm = RotationalInertia(Ixx, Iyy, Izz, Ixy, Ixz, Iyz)
    return SpatialInertia.MakeFromCentralInertia(link.mass, p_BoBcm, I_Bcm)


def _shape(visual):
    if visual.shape == "box":
        return Box(*visual.size)
    if visual.shape == "cylinder":
        return Cylinder(visual.size[0], visual.size[1])
    return Sphere(visual.size[0])


def _add_body(plant, description, joint_name, model_instance):
    link = description.link_for(joint_name)
    inertia = _spatial_inertia(link) if link is not None else SpatialInertia.Zero()
    body = plant.AddRigidBody(f"link_{joint_name}", model_instance, inertia)
    if link is not None and plant.geometry_source_is_registered():
        for k, vis in enumerate(link.visuals):
            X_BG = RigidTransform(RollPitchYaw(np.radians(vis.rpy_deg)), vis.position)
            plant.RegisterVisualGeometry(body, X_BG, _shape(vis), f"{joint_name}_visual_{k}",
                                         np.asarray(vis.color))
    return body


def _add_dh_joint(plant, convention, row, parent_frame, child_body):
    """Adds the Drake joint for one DH row between parent frame {i-1} and body i."""
    X_PJ, X_JC = joint_frames(convention, row.alpha, row.a, row.theta, row.d)
    frame_p = plant.AddFrame(FixedOffsetFrame(f"{row.name}_parent", parent_frame, X_PJ))
    frame_c = plant.AddFrame(FixedOffsetFrame(f"{row.name}_child", child_body.body_frame(), X_JC.inverse()))
    cls = RevoluteJoint if row.type == "revolute" else PrismaticJoint
    return plant.AddJoint(cls(row.name, frame_p, frame_c, [0.0, 0.0, 1.0]))


def planar_base_frames(description: RobotDescription):
    """Poses that turn DH rows 1-3 into one PlanarJoint with (x, y, θ) = (q1, q2, q3).

    With q1, q2 translating along fixed unit axes u1, u2 and q3 rotating about u3
    through the point p3, the heading frame is X_W3 = X_WF · [Rz(q3), (q1, q2, 0)] · X_F3(0)
    when F has origin p3 (at q = 0) and axes (u1, u2, u1 × u2), provided u1 ⊥ u2,
    u3 = u1 × u2 (the heading turns about the plane's normal) and that normal is
    world up (a flat floor, Section 5).

    Returns:
        (X_WF, X_M3): the joint frame on the world and the heading frame {3}
        in the joint's child frame M.
    """
    rows = description.joints[:3]
    X_W = [world_from_frame0(description)]   # X_W,J_i at q = 0 for each joint frame
    X_prev = X_W[0]
    axes, X_J = [], []
    for row in rows:
        X_PJ, X_JC = joint_frames(description.dh_convention, row.alpha, row.a, row.theta, row.d)
        X_WJ = X_prev @ X_PJ
        X_J.append(X_WJ)
        axes.append(X_WJ.rotation().col(2))
        X_prev = X_WJ @ X_JC
    u1, u2, u3 = axes
    normal = np.cross(u1, u2)
    problem = None
    if abs(u1 @ u2) > 1e-9:
        problem = "the two prismatic base axes are not perpendicular"
    elif np.linalg.norm(normal - u3) > 1e-9:
        problem = ("the heading axis z is not u_x × u_y of the prismatic axes (reverse a "
                   "prismatic axis or the heading axis)")
    elif abs(normal[2] - 1.0) > 1e-9:
        problem = "the base does not move on the horizontal floor (world x-y plane)"
    if problem:
        raise DescriptionError(description.source, "joints[0:3] / world_from_frame0",
                               f"{problem}; the x and y rows must translate along perpendicular "
                               "horizontal axes and the heading row rotate about world up")
    R_WF = snap_rotation(RotationMatrix(np.column_stack([u1, u2, normal])))
    X_WF = RigidTransform(R_WF, X_J[2].translation())
    # At q = 0 the joint child frame M coincides with F, so X_M3 = X_F3(0).
    X_M3 = X_WF.inverse() @ X_prev
    return X_WF, X_M3


def tool_frame(offset) -> RigidTransform:
    """X_LE: the end-effector frame E in its frame L (the last DH frame, the arm file's end-effector
    frame or a task frame's `frame`), from an end_effector_offset (SI): a translation, or one with
    roll-pitch-yaw."""
    offset = np.asarray(offset, dtype=float)
    if offset.size == 3:
        return RigidTransform(offset)
    return RigidTransform(snap_rotation(RollPitchYaw(offset[3:]).ToRotationMatrix()), offset[:3])


def steering_index(description: RobotDescription) -> int | None:
    """Index of the car_like steering row in q (3), or None for other bases."""
    return 3 if description.base.kind == "car_like" else None


def steering_parent_offset(description: RobotDescription) -> RigidTransform:
    """X_{3,F}: the front-axle frame F in the heading frame {3}; F's z is the steering axis."""
    X_W3 = literal_chain_pose(description, np.zeros(description.num_positions), upto=3)[-1]
    R = X_W3.rotation().matrix()
    if np.linalg.norm(R[:, 0] - [1.0, 0.0, 0.0]) > 1e-9 or np.linalg.norm(R[:, 2] - [0.0, 0.0, 1.0]) > 1e-9:
        raise DescriptionError(description.source, "joints[0:3]", "a car_like base needs the heading frame "
                               "{3} with x along the driving direction (world x at q = 0) and z up")
    return RigidTransform([description.base.wheelbase, 0.0, 0.0])


def add_robot(plant: MultibodyPlant, description: RobotDescription, plant_kind: str = "planar",
              model_instance_name: str | None = None) -> RobotHandles:
    """Adds the robot to an unfinalized plant; registers visuals if the plant has a SceneGraph.

    Args:
        plant: continuous-time plant; gravity is Drake's default (-9.81 m/s² along world z).
        plant_kind: "planar" (PlanarJoint base) or "dh" (literal DH chain).
    """
    if plant_kind not in PLANT_KINDS:
        raise ValueError(f"plant kind {plant_kind!r}: expected one of {PLANT_KINDS}")
    d = description
    instance = plant.AddModelInstance(model_instance_name or d.name)
    rows = d.joints
    steer = steering_index(d)
    bodies, joints = [], []

    def add_arm_row(i, row, parent):
        """Adds row i; returns the parent frame of the next row."""
        body = _add_body(plant, d, row.name, instance)
        if i == steer:   # a branch at the front axle; the chain goes on from frame {3}
            front = plant.AddFrame(FixedOffsetFrame("front_axle", parent, steering_parent_offset(d)))
            joints.append(_add_dh_joint(plant, d.dh_convention, row, front, body))
            bodies.append(body)
            return parent
        joints.append(_add_dh_joint(plant, d.dh_convention, row, parent, body))
        bodies.append(body)
        return body.body_frame()

    if plant_kind == "dh":
        parent = plant.AddFrame(FixedOffsetFrame("frame0", plant.world_frame(), world_from_frame0(d)))
        for i, row in enumerate(rows):
            parent = add_arm_row(i, row, parent)
    else:
        X_WF, X_M3 = planar_base_frames(d)
        base = _add_body(plant, d, rows[2].name, instance)
        frame_F = plant.AddFrame(FixedOffsetFrame("base_plane", plant.world_frame(), X_WF))
        frame_M = plant.AddFrame(FixedOffsetFrame("base_joint_child", base.body_frame(), X_M3.inverse()))
        joints.append(plant.AddJoint(PlanarJoint("base", frame_F, frame_M)))
        bodies = [None, None, base]
        parent = base.body_frame()
        for i, row in enumerate(rows[3:], start=3):
            parent = add_arm_row(i, row, parent)
    file_instances = []
    if d.arm_model is not None:
        parent, file_instances = _add_arm_model(plant, d, bodies, joints, instance)
    frames = []
    for k, task_frame in enumerate(d.task_frames()):
        # The first keeps the name "end_effector" (viewers and users look it up); the others are numbered.
        name = "end_effector" if k == 0 else f"end_effector_{k}"
        frame_L = parent if not task_frame.frame else _task_parent(plant, d, k, task_frame.frame, rows, bodies,
                                                                   file_instances)
        frames.append(plant.AddFrame(FixedOffsetFrame(name, frame_L, tool_frame(task_frame.end_effector_offset),
                                                      instance)))
    return RobotHandles(plant=plant, plant_kind=plant_kind, model_instance=instance, bodies=bodies,
                        joints=joints, end_effector_frame=frames[0], base_body=bodies[2], task_frames=frames)


def _task_parent(plant, d: RobotDescription, k: int, name: str, rows, bodies, file_instances):
    """The frame task.frames[k].frame names: a frame of the arm or robot file, or the frame a DH row ends in."""
    found = [plant.get_frame(i) for m in file_instances for i in plant.GetFrameIndices(m)
             if plant.get_frame(i).name() == name]
    if len(found) == 1:
        return found[0]
    row_names = [row.name for row in rows]
    if not found and name in row_names and bodies[row_names.index(name)] is not None:
        return bodies[row_names.index(name)].body_frame()
    known = sorted({plant.get_frame(i).name() for m in file_instances for i in plant.GetFrameIndices(m)
                    if plant.get_frame(i).name() == plant.get_frame(i).body().name()})
    known += [n for n, body in zip(row_names, bodies) if body is not None]
    raise DescriptionError(d.source, f"task.frames[{k}].frame", f"is {name!r}, " +
                           ("ambiguous (several frames)" if found else "not a frame of the robot") +
                           f"; expected one of {known}")


def _add_arm_model(plant, d: RobotDescription, bodies, joints, instance):
    """Parses the arm file (its own model instance, '<robot>::<file's model>'), welds its root
    link to the mount body at X_mount, appends its joints in description order and returns
    its end-effector frame and the file's model instances."""
    arm = d.arm_model
    names = [j.name for j in d.joints]
    mount = bodies[names.index(arm.mount_joint)]
    parser = configure_parser(Parser(plant, plant.GetModelInstanceName(instance)))
    parts = add_arm_file(plant, parser, arm.path, arm.resolved_packages,   # model/arm_check parsed it
                         dict(arm.resolved_locked), readable=arm_roots(d))
    instances, root = parts.instances, parts.root
    X = arm.mount_pose.GetDeterministicValue()
    plant.WeldFrames(mount.body_frame(), root.body_frame(), RigidTransform(snap_rotation(X.rotation()),
                                                                          X.translation()))
    by_name = {plant.get_joint(i).name(): plant.get_joint(i) for m in instances for i in plant.GetJointIndices(m)}
    joints.extend(by_name[name] for name, _ in arm.joints)
    (ee,) = [plant.get_frame(i) for m in instances for i in plant.GetFrameIndices(m)
             if plant.get_frame(i).name() == arm.end_effector_frame]
    return ee, instances


# Below these a joint moves (next to) nothing and the mass matrix is singular or nearly so.
MIN_MOVED_MASS_KG = 1e-9
MIN_MOVED_INERTIA_KG_M2 = 1e-12


def welded_group(plant, body) -> list:
    """`body` and every body welded to it (directly or through other welds)."""
    welds = [plant.get_joint(i) for i in plant.GetJointIndices() if plant.get_joint(i).num_positions() == 0]
    group, todo = {body.index()}, [body.index()]
    while todo:
        b = todo.pop()
        for w in welds:
            for x, y in ((w.parent_body().index(), w.child_body().index()),
                         (w.child_body().index(), w.parent_body().index())):
                if x == b and y not in group and y != plant.world_body().index():
                    group.add(y)
                    todo.append(y)
    return sorted(group, key=int)


def check_moving_inertias(description: RobotDescription) -> None:
    """Every joint must move some inertia: a revolute joint's link (with the links welded to it)
    a moment of inertia about the joint axis, a prismatic one a mass, the base both.

    That is sufficient for a positive definite mass matrix (the articulated inertia about a
    joint's axis is at least its own link's); a zero mass or inertia would otherwise pass
    and fail in Drake's mass-matrix factorization during the first steps of a run.

    Raises:
        DescriptionError naming the link (links[i], or the arm file's link) and the joint.
    """
    d = description
    plant = MultibodyPlant(time_step=0.0)
    handles = add_robot(plant, d)
    plant.Finalize()
    context = plant.CreateDefaultContext()
    dh_links = {f"link_{link.joint}": i for i, link in enumerate(d.links)}
    for joint in handles.joints:
        if joint.num_positions() == 0:
            continue
        body = joint.child_body()
        group = welded_group(plant, body)
        M = plant.CalcSpatialInertia(context, joint.frame_on_child(), group)
        mass = M.get_mass()
        I = M.CalcRotationalInertia().CopyToFullMatrix3()   # about the joint's origin, on its axis
        if joint.type_name() == "prismatic":
            moved, what = mass, "mass"
            ok = mass > MIN_MOVED_MASS_KG
        else:
            axis = np.array([0.0, 0.0, 1.0]) if joint.type_name() == "planar" else joint.revolute_axis()
            moved, what = float(axis @ I @ axis), "moment of inertia about the joint axis"
            ok = moved > MIN_MOVED_INERTIA_KG_M2 and (joint.type_name() != "planar" or mass > MIN_MOVED_MASS_KG)
        if ok:
            continue
        name = body.name()
        if name in dh_links:
            field, link = f"links[{dh_links[name]}]", f"the link of joint {name[len('link_'):]!r}"
            fix = "a positive mass and a box or inertia that is not zero about the joint axis"
        else:
            # A robot_file robot's arm_model is made from robot_file: name the section the user wrote.
            whole = d.arm_model.field == "robot_file" and d.robot_file is not None
            field = f"{d.arm_model.field}.file"
            link = f"link {name!r} of {(d.robot_file.file if whole else d.arm_model.file)!r}"
            fix = "a positive <mass> and an <inertia> that is not zero about the joint axis in its <inertial>"
        welded = len(group) - 1
        moved_by = "the base's planar joint" if joint.type_name() == "planar" else f"joint {joint.name()!r}"
        raise DescriptionError(d.source, field, f"{link} (moved by {moved_by}"
                               f"{f', with the {welded} link(s) welded to it' if welded else ''}) has {what} "
                               f"{moved:.3g} (mass {mass:.3g} kg): the mass matrix would be singular; expected {fix}")


def position_indices(handles: RobotHandles) -> np.ndarray:
    """Plant position index of each description joint (the plant must be finalized)."""
    idx = []
    for joint in handles.joints:
        idx.extend(range(joint.position_start(), joint.position_start() + joint.num_positions()))
    return np.asarray(idx, dtype=int)


def literal_chain_pose(description: RobotDescription, q, upto: int | None = None) -> list[RigidTransform]:
    """X_W{i} for i = 0..n by multiplying DH matrices (an independent reference).

    A car_like steering row is a branch: its pose is listed (frame {3}·Tx(L)·row),
    but the next row multiplies on frame {3}, so the last pose is still the chain's end
    whenever an arm row follows the steering row.
    """
    X = world_from_frame0(description)
    poses = [X]
    steer = steering_index(description)
    rows = description.joints if upto is None else description.joints[:upto]
    for i, (row, qi) in enumerate(zip(rows, q)):
        X_row = dh_transform(description.dh_convention, row.type, row.alpha, row.a, row.theta, row.d, qi)
        if i == steer:
            poses.append(X @ steering_parent_offset(description) @ X_row)
            continue
        X = X @ X_row
        poses.append(X)
    return poses

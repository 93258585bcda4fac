"""A robot's plant with each group of welded bodies lumped into one body, for the closed form.

A real robot's file welds many links to the ones that move: TIAGo's 79 bodies move on 11
joints (casters, wheels held, antennas, sensors, the head and the hand's fingers). Drake's
symbolic plant keeps every one of them, and each adds its own terms to the kinematic tree's
expressions: TIAGo's g[6] printed to 466 million characters. A weld is rigid, so lumping is
exact: the group's spatial inertias summed about the body that its moving joint carries
(`SpatialInertia.Shift`/`ReExpress`, in double, before any symbol enters) give the same
D(q) and g(q), and every joint and frame the model reads is re-attached to that body at
its (constant) pose. Bodies welded to the world drop out: nothing moves them.
"""

from __future__ import annotations

import dataclasses

from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import (
    BodyIndex,
    FixedOffsetFrame,
    PlanarJoint,
    PrismaticJoint,
    RevoluteJoint,
    SpatialInertia,
)

from drake_mm.model.plant_builder import RobotHandles

LUMPED_JOINT_TYPES = ("revolute", "prismatic", "planar")


@dataclasses.dataclass
class LumpedPlant:
    """The lumped float plant and what it came from.

    Attributes:
        plant: finalized MultibodyPlant with one body per welded group that moves.
        handles: the robot's handles with `model_instance` the lumped plant's (frames by name).
        bodies: how many bodies the original plant has (without the world).
        groups: {lumped body name: names of the original bodies lumped into it}.
    """
    plant: MultibodyPlant
    handles: RobotHandles
    bodies: int
    groups: dict


def _groups(plant) -> dict:
    """{body index: index of the root of its welded group} (the world's group maps to the world)."""
    root = {plant.world_body().index(): plant.world_body().index()}
    inboard = {}
    for i in plant.GetJointIndices():
        joint = plant.get_joint(i)
        inboard[joint.child_body().index()] = joint
    for i in range(1, plant.num_bodies()):
        index = BodyIndex(i)
        chain = []
        b = index
        while b not in root:
            chain.append(b)
            joint = inboard.get(b)
            if joint is None:
                raise ValueError(f"body {plant.get_body(b).name()!r} has no inboard joint")
            if joint.num_positions() != 0:
                root[b] = b
                break
            b = joint.parent_body().index()
        for c in chain:
            root[c] = root[b]
    return root


def lump_welded_bodies(plant: MultibodyPlant, handles: RobotHandles) -> LumpedPlant:
    """The plant with each welded group one body (see the module doc); positions in the same order.

    Raises:
        ValueError: a moving joint of a type other than revolute, prismatic or planar.
    """
    context = plant.CreateDefaultContext()
    root = _groups(plant)
    world = plant.world_body().index()
    lumped = MultibodyPlant(time_step=0.0)
    lumped.mutable_gravity_field().set_gravity_vector(plant.gravity_field().gravity_vector())
    instance = lumped.AddModelInstance("lumped")
    members: dict = {}
    for i in range(1, plant.num_bodies()):
        members.setdefault(root[BodyIndex(i)], []).append(BodyIndex(i))
    new_body = {world: lumped.world_body()}
    groups = {}
    for r, indices in members.items():
        if r == world:
            continue
        frame_R = plant.get_body(r).body_frame()
        M_RRo_R = SpatialInertia.Zero()
        for b in indices:
            body = plant.get_body(b)
            X_RB = plant.CalcRelativeTransform(context, frame_R, body.body_frame())
            M_BBo_B = body.default_spatial_inertia()
            # About R's origin, in R: re-expressed, then shifted from Bo to Ro (p_BoRo = -p_RoBo).
            M_RRo_R += M_BBo_B.ReExpress(X_RB.rotation()).Shift(-X_RB.translation())
        name = plant.get_body(r).name()
        new_body[r] = lumped.AddRigidBody(name, instance, M_RRo_R)
        groups[name] = [plant.get_body(b).name() for b in indices]

    def moved(frame) -> tuple:
        """(lumped body, X_RF) of a frame of the original plant."""
        r = root[frame.body().index()]
        R = plant.world_frame() if r == world else plant.get_body(r).body_frame()
        return new_body[r], plant.CalcRelativeTransform(context, R, frame)

    def attach(frame, name):
        body, X_RF = moved(frame)
        return lumped.AddFrame(FixedOffsetFrame(name, body.body_frame(), X_RF, instance))

    joint_indices = sorted(plant.GetJointIndices(), key=lambda i: plant.get_joint(i).position_start())
    for i in joint_indices:
        joint = plant.get_joint(i)
        if joint.num_positions() == 0:
            continue
        kind = joint.type_name()
        F = attach(joint.frame_on_parent(), f"{joint.name()}_F")
        M = attach(joint.frame_on_child(), f"{joint.name()}_M")
        if kind == "revolute":
            new = RevoluteJoint(joint.name(), F, M, joint.revolute_axis(), 0.0)
        elif kind == "prismatic":
            new = PrismaticJoint(joint.name(), F, M, joint.translation_axis())
        elif kind == "planar":
            new = PlanarJoint(joint.name(), F, M)
        else:
            raise ValueError(f"joint {joint.name()!r} is a {kind} joint; the lumped plant has "
                             f"{', '.join(LUMPED_JOINT_TYPES)} joints")
        lumped.AddJoint(new)
    for k in plant.GetJointActuatorIndices():
        actuator = plant.get_joint_actuator(k)
        copy = lumped.AddJointActuator(actuator.name(), lumped.GetJointByName(actuator.joint().name(), instance))
        copy.set_default_rotor_inertia(actuator.default_rotor_inertia())
        copy.set_default_gear_ratio(actuator.default_gear_ratio())
    ee = plant.GetFrameByName("end_effector", handles.model_instance)
    attach(ee, "end_effector")
    lumped.Finalize()
    for i in joint_indices:
        joint = plant.get_joint(i)
        if joint.num_positions() and lumped.GetJointByName(joint.name(), instance).position_start() \
                != joint.position_start():
            raise ValueError(f"joint {joint.name()!r}: the lumped plant orders positions differently")
    return LumpedPlant(plant=lumped, handles=dataclasses.replace(handles, model_instance=instance),
                       bodies=plant.num_bodies() - 1, groups=groups)


__all__ = ["LUMPED_JOINT_TYPES", "LumpedPlant", "lump_welded_bodies"]

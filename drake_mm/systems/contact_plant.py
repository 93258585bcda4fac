"""The contact formulation: a differential-drive robot whose rolling comes from friction.

The paper's model (and the projection and reduced formulations) assume ideal rolling: the
constraint force A λ is whatever keeps Aᵀq̇ = 0. Here the wheels are bodies on revolute joints
that touch a floor with Coulomb friction, so the base rolls only as far as friction lets it.

    discrete MultibodyPlant (SAP, `contact.time_step`)
      base          a free body (RpyFloatingJoint on the planar joint's own frames F and M, so
                    its (x, y, yaw) are the planar model's (x, y, φ) exactly, roll = pitch = 0 and
                    z = 0 at rest; yaw does not wrap at ±π)
      drive wheels  two bodies on revolute joints at ±b/2 across the axle midpoint M (axle_track b,
                    wheel_radius r from the robot file), actuated; collision geometry a sphere of
                    radius r (point contact: its lowest point is the wheel's contact point whatever
                    the roll; a cylinder's flat edge would make the point jump across the tread) or
                    a compliant cylinder (hydroelastic: a contact patch)
      casters       four ideal ball casters: frictionless spheres under the corners of the base,
                    which turn passively in any direction
      floor         world z = 0 (a 1 km square slab; a half space for hydroelastic wheels), with
                    friction (static, dynamic)
      arm           as plant_builder.add_robot builds it, its joints actuated; gravity on

`ContactStateConverter` maps the contact plant's state to the planar model's (q, q̇) (what the
unchanged ModelAtStateEvaluator, RAC and inverse dynamics read) and measures each wheel's slip;
`WheelTorqueMapper` turns the controller's τ = (F, T_φ, arm torques) into wheel torques with the
differential drive's mapping (DifferentialDrive.wheel_torques) and the arm's joint torques.
"""

import dataclasses

import numpy as np
from pydrake.geometry import (AddCompliantHydroelasticProperties, AddContactMaterial,
                              AddRigidHydroelasticProperties, Box, Cylinder, HalfSpace, ProximityProperties,
                              Sphere)
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import (AddMultibodyPlantSceneGraph, ContactModel, CoulombFriction,
                                     DiscreteContactApproximation)
from pydrake.multibody.tree import FixedOffsetFrame, RevoluteJoint, RpyFloatingJoint, SpatialInertia, UnitInertia

from drake_mm.model.constraints import DifferentialDrive
from drake_mm.systems.leaf_system import LeafSystemWithoutContinuousState
from drake_mm.model.plant_builder import add_robot, planar_base_frames
from drake_mm.systems.plant_cache import declare_plant_context_cache
from drake_mm.scenario.contact_config import ContactConfig, FrictionConfig

# Hydroelastic wheel: its mesh is a polygon inscribed in the circle, whose flats stand
# r (1 − cos(π/N)) above the floor; with edges of 0.03 r (N ≈ 210) that is 11 µm, well under the sink.
HYDRO_HINT = 0.03
SAP_NEAR_RIGID_THRESHOLD = 1e-3   # "a small but non-zero number" (MultibodyPlant's docs) for hard cases
# Ball casters: a sphere this fraction of the drive wheels' radius, under each end of the base.
CASTER_RADIUS_FRACTION = 0.3
# Sprung casters: this fraction of the wheels' point stiffness, so that (as on a real base) the
# drive wheels carry most of the weight (2/(2 + 4·0.125) = 80 %) and the four casters keep the base
# from tipping; as stiff as the wheels they would take 2/3 of it, and the wheels' traction with it.
CASTER_STIFFNESS_FRACTION = 0.125
NUM_CASTERS = 4
WHEEL_NAMES = ("wheel_left", "wheel_right")   # DifferentialDrive.wheel_speeds/torques order
FLOOR_SIZE, FLOOR_THICKNESS = 1000.0, 1.0   # m: the floor, a slab whose top is world z = 0


@dataclasses.dataclass
class ContactHandles:
    """What build_contact_plant added to the plant."""
    plant: object
    base_joint: object           # RpyFloatingJoint: (roll, pitch, yaw, x, y, z) of M in F
    wheel_joints: list           # left, right
    wheel_bodies: list
    arm_joints: list             # description order (position_names[3:])
    wheel_radius: float
    axle_track: float


def _axle_directions(description):
    """(forward, left, up) of the base at q = 0 in the base body's frame, and the axle midpoint M
    (the point whose lateral velocity eq. 12 sets to zero) in it, and M's height above the floor."""
    X_WF, X_M3 = planar_base_frames(description)
    X_WB = X_WF @ X_M3                   # at q = 0 the joint's child frame M coincides with F
    R_BW = X_WB.rotation().inverse()
    forward, up = R_BW @ X_WF.rotation().col(0), R_BW @ np.array([0.0, 0.0, 1.0])
    p_BM = X_M3.inverse().translation()
    return forward, np.cross(up, forward), up, p_BM, float(X_WF.translation()[2])


def _partner_stiffness(pair: float, floor: float) -> float:
    """The stiffness a body's geometry needs for `pair` against the floor's: Drake puts the two
    in series, k = k₁k₂/(k₁ + k₂)."""
    return pair * floor / (floor - pair)


def _coulomb(friction: FrictionConfig) -> CoulombFriction:
    return CoulombFriction(friction.static, friction.static if friction.dynamic is None else friction.dynamic)


def _proximity(friction: FrictionConfig, stiffness: float | None = None) -> ProximityProperties:
    props = ProximityProperties()
    AddContactMaterial(point_stiffness=stiffness, friction=_coulomb(friction), properties=props)
    return props


def build_contact_plant(builder, description, config: ContactConfig):
    """Adds the discrete contact plant (and its SceneGraph) to `builder`, finalized.

    Returns:
        (plant, scene_graph, ContactHandles)
    """
    base = description.base
    r, b = float(base.wheel_radius), float(base.axle_track)
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=config.time_step)
    plant.set_discrete_contact_approximation(DiscreteContactApproximation.kSap)
    # SAP's near-rigid regime caps a contact's stiffness by its body's effective mass over the step;
    # a light wheel would get ~1/30 of wheel_stiffness and leave the casters with the weight.
    plant.set_sap_near_rigid_threshold(SAP_NEAR_RIGID_THRESHOLD)
    plant.set_contact_model(ContactModel.kHydroelasticWithFallback if config.wheel_contact == "hydroelastic"
                            else ContactModel.kPoint)
    handles = add_robot(plant, description)
    planar, arm_joints = handles.joints[0], handles.joints[1:]
    frame_F, frame_M = planar.frame_on_parent(), planar.frame_on_child()
    plant.RemoveJoint(planar)   # the same frames, now free: the base stands on its wheels
    base_joint = plant.AddJoint(RpyFloatingJoint("base", frame_F, frame_M))
    body = handles.base_body
    forward, left, up, p_BM, height = _axle_directions(description)

    # The wheel's joint frame J: x forward, z along the axle (left), so a positive rate rolls forward.
    R_BJ = RotationMatrix(np.column_stack([forward, np.cross(left, forward), left]))
    m, w = config.wheel_mass, config.wheel_width
    inertia = SpatialInertia.MakeFromCentralInertia(m, np.zeros(3), UnitInertia.SolidCylinder(r, w, [0, 0, 1]) * m)
    # The floor twice as stiff as a wheel's contact, the wheel too: the pair has wheel_stiffness.
    floor_stiffness = 2.0 * config.wheel_stiffness
    friction = _proximity(config.friction, _partner_stiffness(config.wheel_stiffness, floor_stiffness))
    wheel_joints, wheel_bodies = [], []
    for name, side in zip(WHEEL_NAMES, (1.0, -1.0)):
        p_BW = p_BM + side * 0.5 * b * left + (r - height) * up   # its centre r above the floor
        wheel = plant.AddRigidBody(name, handles.model_instance, inertia)
        joint = plant.AddJoint(RevoluteJoint(name, plant.AddFrame(_offset(f"{name}_axle", body, R_BJ, p_BW)),
                                             wheel.body_frame(), [0.0, 0.0, 1.0]))
        plant.AddJointActuator(name, joint)
        if config.wheel_contact == "hydroelastic":
            props = _proximity(config.friction)
            AddCompliantHydroelasticProperties(resolution_hint=HYDRO_HINT * r, hydroelastic_modulus=config.hydroelastic_modulus,
                                               properties=props)
            plant.RegisterCollisionGeometry(wheel, RigidTransform(), Cylinder(r, w), f"{name}_collision", props)
        else:
            plant.RegisterCollisionGeometry(wheel, RigidTransform(), Sphere(r), f"{name}_collision", friction)
        wheel_joints.append(joint)
        wheel_bodies.append(wheel)
    for joint in arm_joints:
        plant.AddJointActuator(joint.name(), joint)

    rc = CASTER_RADIUS_FRACTION * r
    ahead, across = _caster_reach(description, b)
    for name, along, aside in (("caster_front_left", 1, 1), ("caster_front_right", 1, -1),
                               ("caster_rear_left", -1, 1), ("caster_rear_right", -1, -1)):
        p_BC = p_BM + along * (ahead - rc) * forward + aside * (across - rc) * left + (rc - height) * up
        plant.RegisterCollisionGeometry(body, RigidTransform(p_BC), Sphere(rc), name, _proximity(
            FrictionConfig(0.0, 0.0), _partner_stiffness(CASTER_STIFFNESS_FRACTION * config.wheel_stiffness,
                                                          floor_stiffness)))
    floor = _proximity(config.friction, floor_stiffness)
    if config.wheel_contact == "hydroelastic":
        AddRigidHydroelasticProperties(properties=floor)
        # The exact rigid floor for hydroelastic contact (no mesh to tessellate).
        plant.RegisterCollisionGeometry(plant.world_body(), RigidTransform(), HalfSpace(), "floor", floor)
    else:   # a slab: Drake warns that half spaces take no part in deformable contact
        plant.RegisterCollisionGeometry(plant.world_body(), RigidTransform([0.0, 0.0, -0.5 * FLOOR_THICKNESS]),
                                        Box(FLOOR_SIZE, FLOOR_SIZE, FLOOR_THICKNESS), "floor", floor)
    plant.Finalize()
    return plant, scene_graph, ContactHandles(plant=plant, base_joint=base_joint, wheel_joints=wheel_joints,
                                              wheel_bodies=wheel_bodies, arm_joints=list(arm_joints),
                                              wheel_radius=r, axle_track=b)


def _offset(name, body, R, p):
    return FixedOffsetFrame(name, body.body_frame(), RigidTransform(R, p))


def _caster_reach(description, axle_track: float):
    """(ahead, across): the corners of the base around the axle midpoint, where the casters go:
    the base box's half length and half width when the robot file gives one (its x along the
    heading), else half the axle track both ways."""
    link = description.link_for(description.joints[2].name)
    if link is not None and link.box is not None:
        return 0.5 * float(link.box[0]), 0.5 * float(link.box[1])
    return 0.5 * axle_track, 0.5 * axle_track


def planar_state_indices(handles: ContactHandles):
    """Indices that pick the planar model's q = (x, y, φ, arm) out of the contact plant's q̇ (= N(q) v)
    and its positions: the RpyFloatingJoint's (x, y, yaw) and the arm joints."""
    s = handles.base_joint.position_start()
    idx = [s + 3, s + 4, s + 2] + [j.position_start() for j in handles.arm_joints]
    return np.asarray(idx, dtype=int)


def initial_contact_state(handles: ContactHandles, q0, eta0):
    """The contact plant's (q, v) for the planar model's q0 and actuator velocities η0: the base
    resting on the floor (roll = pitch = z = 0) and the wheels turning as rolling needs."""
    plant = handles.plant
    q, v = np.zeros(plant.num_positions()), np.zeros(plant.num_velocities())
    ps, vs = handles.base_joint.position_start(), handles.base_joint.velocity_start()
    q[ps + 2], q[ps + 3], q[ps + 4] = q0[2], q0[0], q0[1]
    speed, turn = eta0[0], eta0[1]
    v[vs + 2] = turn                                               # ω_FM, expressed in F
    v[vs + 3], v[vs + 4] = speed * np.cos(q0[2]), speed * np.sin(q0[2])   # v_FM, expressed in F
    for joint, rate in zip(handles.wheel_joints,
                           DifferentialDrive.wheel_speeds(eta0, handles.wheel_radius, handles.axle_track)):
        v[joint.velocity_start()] = rate
    for k, joint in enumerate(handles.arm_joints):
        q[joint.position_start()] = q0[3 + k]
        v[joint.velocity_start()] = eta0[2 + k]
    return q, v


class ContactStateConverter(LeafSystemWithoutContinuousState):
    """The contact plant's state as the planar model's, and the wheels' slip.

    Input `contact_state`: the contact plant's (q, v). Outputs:
      `state`: (q, q̇) of the planar model (x, y, φ, arm): the base's (x, y, yaw) and their rates
        (q̇ = N(q) v, so φ̇ is the yaw rate even when the base tilts), the arm joints'.
      `lateral_slip`, `longitudinal_slip`: (left, right) velocity (m/s) of each wheel's material
        point at its contact with the floor (the floor point under the wheel's centre), along the
        horizontal axle direction and along the horizontal rolling direction. Rolling without
        slipping makes both zero.
    """

    def __init__(self, handles: ContactHandles):
        super().__init__()
        plant = handles.plant
        self._plant, self._handles = plant, handles
        self._indices = planar_state_indices(handles)
        self._input = self.DeclareVectorInputPort(name="contact_state",
                                                  size=plant.num_positions() + plant.num_velocities())
        nq = plant.num_positions()
        ticket = self.input_port_ticket(self._input.get_index())

        def set_state(context, plant_context):
            plant.SetPositionsAndVelocities(plant_context, self._input.Eval(context))

        self._plant_context = declare_plant_context_cache(self, plant, [ticket], set_state)
        self._nq = nq
        n = len(self._indices)
        self.DeclareVectorOutputPort("state", 2 * n, self._calc_state, {ticket})
        self._slip = self.DeclareCacheEntry(description="wheel_slip", value_producer=_vector_producer(
            self._calc_slip, 4), prerequisites_of_calc={ticket})
        self.DeclareVectorOutputPort("lateral_slip", 2, lambda c, out: out.SetFromVector(
            self._slip.Eval(c)[:2]), {self._slip.ticket()})
        self.DeclareVectorOutputPort("longitudinal_slip", 2, lambda c, out: out.SetFromVector(
            self._slip.Eval(c)[2:]), {self._slip.ticket()})

    def _calc_state(self, context, output):
        x = self._input.Eval(context)
        plant_context = self._plant_context.Eval(context)
        qdot = self._plant.MapVelocityToQDot(plant_context, x[self._nq:])
        output.SetFromVector(np.concatenate([x[:self._nq][self._indices], qdot[self._indices]]))

    def _calc_slip(self, context, slip):
        plant_context = self._plant_context.Eval(context)
        for k, wheel in enumerate(self._handles.wheel_bodies):
            X_WW = wheel.EvalPoseInWorld(plant_context)
            V = wheel.EvalSpatialVelocityInWorld(plant_context)
            h = X_WW.translation()[2]
            w, v = V.rotational(), V.translational()
            # v + ω × (−h ẑ): the wheel's material point at the floor point under its centre.
            vx, vy = v[0] - h * w[1], v[1] + h * w[0]
            axle = X_WW.rotation().col(2)
            lx, ly = axle[0], axle[1]
            norm = np.hypot(lx, ly)
            lx, ly = lx / norm, ly / norm   # the axle, horizontal; rolling direction = axle × ẑ
            slip[k], slip[2 + k] = vx * lx + vy * ly, vx * ly - vy * lx


def _vector_producer(calc, size):
    from pydrake.common.value import AbstractValue
    from pydrake.systems.framework import ValueProducer

    def fill(context, value):
        calc(context, value.get_mutable_value())

    return ValueProducer(allocate=lambda: AbstractValue.Make(np.zeros(size)), calc=fill)


def motor_envelope(torque, rate, stall_torque: float, no_load_speed: float):
    """The torque a DC wheel motor can give at `rate` (rad/s): |τ| ≤ τ_s, and driving (τ ω > 0)
    at most τ_s (1 − |ω|/ω₀) (back-EMF at the drive's voltage limit), so a wheel spinning on a
    slick floor stops at the no-load speed ω₀ instead of without bound. Braking is not limited
    by the speed. Elementwise on arrays."""
    torque, rate = np.asarray(torque, float), np.asarray(rate, float)
    driving = np.maximum(0.0, stall_torque * (1.0 - np.abs(rate) / no_load_speed))
    upper = np.where(rate >= 0.0, driving, stall_torque)
    lower = np.where(rate <= 0.0, -driving, -stall_torque)
    return np.clip(torque, lower, upper)


class WheelTorqueMapper(LeafSystemWithoutContinuousState):
    """τ = (F, T_φ, arm torques) of the planar model → the contact plant's actuation.

    Inputs `generalized_force`: the planar model's actuation τ (size n − 1; F in N along the
    heading, T_φ in N·m about up); `contact_state`: the contact plant's (q, v), for the wheel rates.
    Output `actuation`: (τ_left, τ_right) = DifferentialDrive.wheel_torques(τ) (the power-balancing
    mapping) within each wheel motor's envelope (`motor_envelope`; well inside it whenever the wheels
    roll at the paper example's speeds), and the arm torques on the arm joints' actuators, in the
    plant's actuator order.
    """

    def __init__(self, handles: ContactHandles, config: ContactConfig):
        super().__init__()
        plant = handles.plant
        self._r, self._b = handles.wheel_radius, handles.axle_track
        self._motor = (config.wheel_stall_torque, config.wheel_no_load_speed)
        order = {plant.get_joint_actuator(i).joint().index(): k
                 for k, i in enumerate(plant.GetJointActuatorIndices())}
        self._wheel_slots = [order[j.index()] for j in handles.wheel_joints]
        self._arm_slots = [order[j.index()] for j in handles.arm_joints]
        self._wheel_rates = plant.num_positions() + np.array([j.velocity_start() for j in handles.wheel_joints])
        self._size = plant.num_actuators()
        self._input = self.DeclareVectorInputPort(name="generalized_force", size=2 + len(handles.arm_joints))
        self._state = self.DeclareVectorInputPort(name="contact_state",
                                                  size=plant.num_positions() + plant.num_velocities())
        self.DeclareVectorOutputPort("actuation", self._size, self._calc)

    def _calc(self, context, output):
        tau = self._input.Eval(context)
        rates = self._state.Eval(context)[self._wheel_rates]
        u = np.zeros(self._size)
        u[self._wheel_slots] = motor_envelope(DifferentialDrive.wheel_torques(tau, self._r, self._b), rates,
                                              *self._motor)
        u[self._arm_slots] = tau[2:]
        output.SetFromVector(u)

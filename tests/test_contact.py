"""formulation: contact (issue 16): wheels on a floor, rolling earned by friction.

Each system against an independent oracle (power balance for the wheel torques, a rotation
integrated by its exponential for the yaw rate, rigid-body velocities for the slip, statics for
the sink into the floor); whole runs against the ideal formulations and the issue's targets.
"""

import json
import math
import time

import numpy as np
import pytest
from conftest import scenario_error
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.math import RollPitchYaw, RotationMatrix
from pydrake.multibody.tree import BodyIndex
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from drake_mm.model.constraints import DifferentialDrive
from drake_mm.scenario.contact_config import ContactConfig
from drake_mm.systems.contact_plant import CASTER_STIFFNESS_FRACTION, NUM_CASTERS, ContactStateConverter, WheelTorqueMapper, build_contact_plant, initial_contact_state, motor_envelope
from drake_mm.viz.meshcat import start_meshcat
from drake_mm.model.description_cache import cached_description
from drake_mm.scenario.config import ScenarioError
from drake_mm.scenario.loading import load_scenario
from drake_mm.sim.run import run_scenario

PAPER = "paper_5dof"
# A 0.5 m/s² class reference: the paper example's line as a quintic over 3.5 s (peak 0.49 m/s²).
AGGRESSIVE = "reference: {kind: quintic, duration: 3.5}"


@pytest.fixture(scope="module")
def contact_plant():
    description = cached_description(PAPER)
    builder = DiagramBuilder()
    plant, _, handles = build_contact_plant(builder, description, ContactConfig())
    return description, plant, handles, builder.Build()


def _context_at(plant, q, v):
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, q)
    plant.SetVelocities(context, v)
    return context


def _convert(handles, q, v):
    converter = ContactStateConverter(handles)
    context = converter.CreateDefaultContext()
    converter.GetInputPort("contact_state").FixValue(context, np.concatenate([q, v]))
    return {name: converter.GetOutputPort(name).Eval(context)
            for name in ("state", "lateral_slip", "longitudinal_slip")}


def test_wheel_torques_balance_power_and_keep_arm_torques(contact_plant):
    _, plant, handles, _ = contact_plant
    mapper = WheelTorqueMapper(handles, ContactConfig())
    context = mapper.CreateDefaultContext()
    tau = np.array([3.0, -0.4, 0.02, -0.01])   # F (N), T_φ (N·m), arm
    mapper.GetInputPort("generalized_force").FixValue(context, tau)
    mapper.GetInputPort("contact_state").FixValue(context, np.zeros(plant.num_positions() + plant.num_velocities()))
    u = mapper.GetOutputPort("actuation").Eval(context)
    r, b = handles.wheel_radius, handles.axle_track
    # Power balance at any (v, φ̇): F v + T φ̇ = τ_L ω_L + τ_R ω_R with ω = (v ∓ φ̇ b/2)/r.
    names = [plant.get_joint_actuator(i).joint().name() for i in plant.GetJointActuatorIndices()]
    by_name = dict(zip(names, u))
    for v, w in ((0.7, 0.0), (0.0, 1.3), (-0.2, 0.5)):
        wheel_power = by_name["wheel_left"] * (v - w * b / 2) / r + by_name["wheel_right"] * (v + w * b / 2) / r
        assert wheel_power == pytest.approx(tau[0] * v + tau[1] * w, rel=1e-12)
    assert [by_name[j.name()] for j in handles.arm_joints] == pytest.approx(tau[2:])


def test_motor_envelope_limits_driving_torque_by_speed():
    # τ_s = 5, ω₀ = 25: at rest all of it, at 20 rad/s forward only 1 N·m forward, braking always 5.
    assert motor_envelope([3.0, -7.0], [0.0, 0.0], 5.0, 25.0) == pytest.approx([3.0, -5.0])
    assert motor_envelope([3.0, -3.0], [20.0, 20.0], 5.0, 25.0) == pytest.approx([1.0, -3.0])
    assert motor_envelope([3.0, 3.0], [30.0, -30.0], 5.0, 25.0) == pytest.approx([0.0, 3.0])


def test_rolling_state_converts_to_planar_state_without_slip(contact_plant):
    description, plant, handles, _ = contact_plant
    q0, eta0 = np.array([0.4, -0.3, 2.5, 0.3, -0.6]), np.array([0.8, -1.1, 0.2, 0.4])
    q, v = initial_contact_state(handles, q0, eta0)
    out = _convert(handles, q, v)
    S = DifferentialDrive(5, description.position_names).configuration_kinematics(q0)
    assert out["state"] == pytest.approx(np.concatenate([q0, S @ eta0]), abs=1e-12)
    assert out["lateral_slip"] == pytest.approx([0.0, 0.0], abs=1e-12)
    assert out["longitudinal_slip"] == pytest.approx([0.0, 0.0], abs=1e-12)


def test_slip_of_a_sideways_base_and_a_spinning_wheel(contact_plant):
    _, plant, handles, _ = contact_plant
    phi, u = 0.7, 0.25
    q, v = initial_contact_state(handles, np.array([0.0, 0.0, phi, 0.0, 0.0]), np.zeros(4))
    vs = handles.base_joint.velocity_start()
    v[vs + 3], v[vs + 4] = -u * math.sin(phi), u * math.cos(phi)   # to the left, at u
    assert _convert(handles, q, v)["lateral_slip"] == pytest.approx([u, u], abs=1e-12)
    q, v = initial_contact_state(handles, np.zeros(5), np.zeros(4))
    v[handles.wheel_joints[1].velocity_start()] = 4.0   # the right wheel spins forward, the base at rest
    out = _convert(handles, q, v)
    # Its contact point moves backward at r ω (the centre is r above the floor).
    assert out["longitudinal_slip"] == pytest.approx([0.0, -4.0 * handles.wheel_radius], abs=1e-12)
    assert out["lateral_slip"] == pytest.approx([0.0, 0.0], abs=1e-12)


def test_yaw_rate_of_a_tilted_base_matches_its_rotation_integrated(contact_plant):
    _, plant, handles, _ = contact_plant
    q, v = initial_contact_state(handles, np.array([0.1, 0.2, 0.9, 0.3, 0.6]), np.zeros(4))
    ps, vs = handles.base_joint.position_start(), handles.base_joint.velocity_start()
    q[ps:ps + 3] = [0.05, -0.08, 0.9]
    w_F = np.array([0.3, -0.2, 0.7])
    v[vs:vs + 3] = w_F
    rate = _convert(handles, q, v)["state"][5 + 2]
    # R(t + h) = exp([ω]× h) R(t) for ω expressed in F; yaw from the rotation, central difference.
    R = RollPitchYaw(q[ps:ps + 3]).ToRotationMatrix()
    angle = np.linalg.norm(w_F)

    def yaw_after(h):
        return RollPitchYaw(RotationMatrix(AngleAxis(angle * h, w_F / angle)).multiply(R)).yaw_angle()
    h = 1e-6
    assert rate == pytest.approx((yaw_after(h) - yaw_after(-h)) / (2 * h), rel=1e-6)


def test_base_rests_on_the_floor_with_the_sink_statics_predict(contact_plant):
    # W = 2 k_w δ + 4 k_c δ at the axle midpoint (the casters sit symmetric about it).
    _, plant, handles, diagram = contact_plant
    simulator = Simulator(diagram)
    context = plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    q, _ = initial_contact_state(handles, np.zeros(5), np.zeros(4))
    plant.SetPositions(context, q)
    plant.get_actuation_input_port().FixValue(context, np.zeros(plant.num_actuators()))
    simulator.AdvanceTo(2.0)   # the contact rings down in about a second
    z = plant.GetPositions(context)[handles.base_joint.position_start() + 5]
    mass = sum(plant.get_body(BodyIndex(i)).default_mass() for i in range(1, plant.num_bodies()))   # not the world
    k = ContactConfig().wheel_stiffness
    assert -z == pytest.approx(mass * 9.81 / (k * (2 + NUM_CASTERS * CASTER_STIFFNESS_FRACTION)), rel=0.02)
    planar = _convert(handles, plant.GetPositions(context), plant.GetVelocities(context))["state"]
    # It stays where it was put (x moves by the pitch, ~2e-5 rad, times M's height above the floor).
    assert np.max(np.abs(planar[:5])) < 1e-5


@pytest.fixture(scope="module")
def paper_runs():
    """The paper example (10 s): ideal (projection) and contact at μ = 1, two time steps."""
    ideal = run_scenario(load_scenario(PAPER, "{log_period: 0.01}"), replay=False)
    runs = {}
    for dt in (0.001, 0.004):
        start = time.process_time()
        result = run_scenario(load_scenario(PAPER, f"{{formulation: contact, contact: {{time_step: {dt}}}}}"),
                              replay=False)
        runs[dt] = (result, time.process_time() - start)
    return ideal, runs


def _path_difference(ideal, contact) -> float:
    t = ideal.log["t"]
    xy = np.column_stack([np.interp(t, contact.log["t"], contact.log["r"][:, k]) for k in range(2)])
    return float(np.max(np.linalg.norm(xy - ideal.log["r"][:, :2], axis=1)))


def test_high_friction_follows_the_ideal_formulation(paper_runs):
    ideal, runs = paper_runs
    fine, _ = runs[0.001]
    s = fine.summary
    assert s["status"] == "ok" and s["formulation"] == "contact"
    assert s["final_task_error_norm"] <= 1e-3
    assert s["max_lateral_slip_speed"] <= 1e-3
    # The base's lateral slip Aᵀq̇ (constraint_residual) is small too, and the end effector stays
    # within 1 mm of the ideal run's path.
    assert s["max_constraint_residual"] <= 1e-3
    assert _path_difference(ideal, fine) <= 1e-3
    assert s["steps"] == 10000


def test_the_difference_shrinks_with_the_time_step(paper_runs):
    ideal, runs = paper_runs
    fine, coarse = runs[0.001][0].summary, runs[0.004][0].summary
    assert coarse["final_task_error_norm"] <= 1e-3
    # The base's lateral creep is SAP's regularized stiction, about proportional to the step.
    assert fine["max_lateral_slip_speed"] < 0.5 * coarse["max_lateral_slip_speed"]
    assert _path_difference(ideal, runs[0.001][0]) <= _path_difference(ideal, runs[0.004][0])


def test_what_remains_is_the_wheels_inertia(paper_runs):
    # The path difference that does not shrink with the step comes from the wheels' mass and spin
    # inertia, which the ideal model leaves out: a tenth of the mass leaves about a quarter of it.
    ideal, runs = paper_runs
    light = run_scenario(load_scenario(PAPER, "{formulation: contact, contact: {wheel_mass: 0.01}}"), replay=False)
    assert _path_difference(ideal, light) < 0.4 * _path_difference(ideal, runs[0.001][0])


def test_ten_second_contact_run_costs_at_most_ten_seconds(paper_runs):
    # CPU time of this process (the machine is shared; wall time is in the summary).
    _, runs = paper_runs
    assert runs[0.001][1] <= 10.0


def test_low_friction_and_aggressive_reference_slip_and_run_ok(tmp_path):
    scenario = load_scenario(PAPER, f"{{formulation: contact, contact: {{friction: {{static: 0.05}}}}, "
                                    f"{AGGRESSIVE}, duration: 4.0}}")
    result = run_scenario(scenario, tmp_path, replay=False)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == "ok"
    assert "wheel_slip.png" in summary["files"] and (tmp_path / "wheel_slip.png").stat().st_size > 10000
    assert summary["max_lateral_slip_speed"] > 0.01
    assert summary["slip_distance"] > 0.01
    with np.load(tmp_path / "log.npz") as log:
        assert log["wheel_lateral_slip"].shape == (len(log["t"]), 2)
        assert np.max(np.abs(log["wheel_lateral_slip"])) == pytest.approx(summary["max_lateral_slip_speed"])
    assert result.log["wheel_longitudinal_slip"].shape[1] == 2


def test_ideal_formulations_report_no_slip_measurement():
    summary = run_scenario(load_scenario(PAPER, "{duration: 0.2}"), replay=False).summary
    assert summary["max_lateral_slip_speed"] is None and summary["slip_distance"] is None


def test_outputs_leave_a_contact_run_unchanged(tmp_path):
    text = "{formulation: contact, duration: 0.3}"
    plain = run_scenario(load_scenario(PAPER, text), tmp_path / "plain", replay=False)
    replay = run_scenario(load_scenario(PAPER, text), tmp_path / "replay")
    resampled = run_scenario(load_scenario(PAPER, text[:-1] + ", log_period: 0.05}"), replay=False)
    meshcat = start_meshcat(host="localhost", port=0, quiet=True)
    live = run_scenario(load_scenario(PAPER, text), meshcat=meshcat, live=True, realtime_rate=0.0, replay=False)
    assert meshcat.HasPath("/drake/contact_forces")   # the live view drew the contact forces
    assert (tmp_path / "replay" / "replay.html").exists()
    for key, value in plain.log.items():
        assert np.array_equal(replay.log[key], value), key
        assert np.array_equal(live.log[key], value), key
    for key in ("final_task_error_norm", "max_lateral_slip_speed", "slip_distance", "steps"):
        assert resampled.summary[key] == plain.summary[key], key
    assert "wheel_lateral_slip" in resampled.log and len(resampled.log["t"]) == 7


def test_hydroelastic_wheels_roll():
    summary = run_scenario(load_scenario(PAPER, "{formulation: contact, duration: 1.0, "
                                         "contact: {wheel_contact: hydroelastic}}"), replay=False).summary
    assert summary["status"] == "ok"
    assert summary["max_lateral_slip_speed"] < 1e-2 and summary["slip_distance"] < 1e-2


def test_payload_mismatch_reaches_the_contact_plant_only():
    from drake_mm.station.station import make_station
    station = make_station(load_scenario(PAPER, "{formulation: contact, model_mismatch: {mass_scale: [1, 1, 10]}}"))
    link = station.plant.GetBodyByName("link_theta5")
    assert link.default_mass() == pytest.approx(1.0)
    assert station.controller_plant.GetBodyByName("link_theta5").default_mass() == pytest.approx(0.1)


@pytest.mark.parametrize("text, field", [
    ("{contact: {time_step: 0.1}}", "contact.time_step"),
    ("{contact: {time_step: 0}}", "contact.time_step"),
    ("{contact: {friction: {static: -1}}}", "contact.friction.static"),
    ("{contact: {friction: {static: 0.2, dynamic: 0.5}}}", "contact.friction.dynamic"),
    ("{contact: {wheel_contact: mesh}}", "contact.wheel_contact"),
    ("{contact: {wheel_mass: 0}}", "contact.wheel_mass"),
    ("{contact: {wheel_no_load_speed: .nan}}", "contact.wheel_no_load_speed"),
    ("{contact: {stiffness: 3}}", "contact.stiffness"),
])
def test_bad_contact_fields_name_the_field(text, field):
    assert scenario_error(PAPER, text).field == field


@pytest.mark.parametrize("robot", ["puma560_omni", "car_like_6dof"])
def test_contact_needs_a_differential_drive(robot):
    with pytest.raises(ScenarioError, match="differential-drive") as e:
        load_scenario(robot, "{formulation: contact}")
    assert e.value.field == "formulation"

"""Tasks over several end-effector frames (task.frames): r, J, B and Ḃη stack each frame's rows.

Against independent references: the one-frame robot on the same file (the rows of a frame equal
the rows of a robot whose only task frame it is), finite differences of the stacked pose, the
compiled per-state kernel against the per-frame Python path; the PR2's two-hand reach converges,
its log, summary, plots and replay name and draw each hand.
"""

from pathlib import Path

import numpy as np
import pytest
from conftest import along, load_example_robot, random_q

import drake_mm
from drake_mm.description.types import DescriptionError
from drake_mm.model.robot import rotation_log
from drake_mm.viz.overlays import OVERLAY_PATH

ROOT = Path(__file__).resolve().parents[1]
PUMA = (ROOT / "models" / "puma560_diffdrive.yaml").read_text()
PUMA_TASK = """task:
  kind: pose                          # r = (x, y, z, roll, pitch, yaw) of the end-effector frame
  end_effector_offset: [0, 0, 50]     # 50 mm along z6 from the wrist centre (nominal tool)
"""


def _puma_with_task(tmp_path, task: str, name="puma_frames") -> Path:
    """puma560_diffdrive.yaml (lengths in mm) with its task section replaced by `task`."""
    assert PUMA_TASK in PUMA
    path = tmp_path / f"{name}.yaml"
    path.write_text(PUMA.replace("name: puma560_diffdrive", f"name: {name}").replace(PUMA_TASK, task))
    return path


TOOL_AND_ELBOW = """task:
  frames:
    - {name: tool, kind: pose, end_effector_offset: [0, 0, 50]}
    - {name: elbow, frame: j3, kind: position, end_effector_offset: [0, 0, 100]}
"""


@pytest.fixture(scope="module")
def puma_two_frames(tmp_path_factory):
    return drake_mm.load_robot(_puma_with_task(tmp_path_factory.mktemp("frames"), TOOL_AND_ELBOW))


def _frame_derivative(robot, k, kind, q, dq, h=1e-6):
    """d/ds of task frame k along q + s dq in J's coordinates (a pose: velocity, angular velocity)."""
    a, b = robot.end_effector_poses(q + h * dq)[k], robot.end_effector_poses(q - h * dq)[k]
    v = (a.translation() - b.translation()) / (2 * h)
    if kind == "position":
        return v
    return np.concatenate([v, rotation_log(a.rotation() @ b.rotation().inverse()) / (2 * h)])


def test_rows_are_named_per_frame_and_sized_by_kind(puma_two_frames):
    robot = puma_two_frames
    assert robot.plant_model.task_size == 9 and robot.plant_model.task_kind == "frames"
    assert robot.task_names == ["tool.x_e", "tool.y_e", "tool.z_e", "tool.roll_e", "tool.pitch_e", "tool.yaw_e",
                                "elbow.x_e", "elbow.y_e", "elbow.z_e"]
    assert robot.task_error_names[3:6] == ["tool.axis_angle_x", "tool.axis_angle_y", "tool.axis_angle_z"]
    assert robot.task_units == ["m"] * 3 + ["rad"] * 3 + ["m"] * 3


def test_a_frame_rows_equal_the_one_frame_robot(puma_two_frames, rng):
    """The tool frame is the bundled robot's own task: its rows of r, J and Ḃη are that robot's, bit for bit."""
    one = drake_mm.load_robot("puma560_diffdrive")
    for _ in range(3):
        q = random_q(rng, one.num_positions, None)
        eta = rng.uniform(-1, 1, one.num_actuators)
        np.testing.assert_array_equal(puma_two_frames.task_pose(q)[:6], one.task_pose(q))
        np.testing.assert_array_equal(puma_two_frames.task_jacobian(q)[:6], one.task_jacobian(q))
        np.testing.assert_array_equal(puma_two_frames.posture_kinematics_bias(q, eta)[:6],
                                      one.posture_kinematics_bias(q, eta))


def test_stacked_jacobian_and_rate_term_against_finite_differences(puma_two_frames, rng):
    robot = puma_two_frames
    n = robot.num_positions
    for _ in range(4):
        q = random_q(rng, n, None)
        eta = rng.uniform(-1, 1, robot.num_actuators)
        J_fd = np.vstack([np.stack([_frame_derivative(robot, k, kind, q, e) for e in np.eye(n)], axis=-1)
                          for k, kind in enumerate(("pose", "position"))])
        np.testing.assert_allclose(robot.task_jacobian(q), J_fd, atol=1e-8)
        # The elbow is the frame of DH row j3 with 100 mm along its z: its position is the row's frame's.
        X_W3 = robot.handles.bodies[5].body_frame().CalcPoseInWorld(robot._context_at(q))
        np.testing.assert_allclose(robot.task_pose(q)[6:], X_W3 @ np.array([0.0, 0.0, 0.1]), atol=1e-15)
        qdot = robot.configuration_kinematics(q) @ eta
        dB = along(robot.posture_kinematics, q, qdot)
        np.testing.assert_allclose(robot.posture_kinematics_bias(q, eta), dB @ eta, atol=1e-7)


def test_compiled_model_at_state_equals_the_per_frame_path(puma_two_frames, rng):
    robot = puma_two_frames
    q = random_q(rng, robot.num_positions, None)
    eta = rng.uniform(-1, 1, robot.num_actuators)
    qdot = robot.configuration_kinematics(q) @ eta
    context = robot._context_at(q, qdot)
    values = robot.plant_model.evaluate(context, q, qdot)
    np.testing.assert_allclose(values.r, robot.task_pose(q), rtol=0, atol=1e-15)
    np.testing.assert_allclose(values.B, robot.posture_kinematics(q), rtol=0, atol=1e-14)
    np.testing.assert_allclose(values.Bdot_eta, robot.posture_kinematics_bias(q, eta), rtol=0, atol=1e-13)


def test_task_error_and_reference_rates_are_per_frame(puma_two_frames, rng):
    robot = puma_two_frames
    one = drake_mm.load_robot("puma560_diffdrive")
    r, rd = rng.uniform(-1, 1, 9), rng.uniform(-1, 1, 9)
    e = robot.task_error(rd, r)
    np.testing.assert_array_equal(e[:6], one.task_error(rd[:6], r[:6]))
    np.testing.assert_array_equal(e[6:], rd[6:] - r[6:])
    rdot, rddot = rng.uniform(-1, 1, 9), rng.uniform(-1, 1, 9)
    got = robot.plant_model.task_reference_rates(rd, rdot, rddot)
    want = one.plant_model.task_reference_rates(rd[:6], rdot[:6], rddot[:6])
    for g, w, raw in zip(got, want, (rdot, rddot)):
        np.testing.assert_array_equal(g[:6], w)
        np.testing.assert_array_equal(g[6:], raw[6:])


@pytest.mark.parametrize("task, field, says", [
    ("task:\n  frames:\n    - {kind: planar_posture}\n", "task.frames[0].kind", "unknown task frame kind"),
    ("task:\n  frames:\n    - {name: a, kind: position}\n    - {name: a, frame: j3, kind: position}\n",
     "task.frames[1]", "second frame labelled 'a'"),
    ("task:\n  frames:\n    - {frame: no_such_link, kind: position}\n", "task.frames[0].frame", "not a frame"),
    ("task:\n  kind: pose\n  frames:\n    - {kind: position}\n", "task", "beside frames"),
    ("task:\n  frames:\n    - {kind: position, end_effector_offset: [0, 0]}\n",
     "task.frames[0].end_effector_offset", "has 2 values"),
])
def test_bad_task_frames_are_one_line_errors(tmp_path, task, field, says):
    with pytest.raises(DescriptionError) as caught:
        drake_mm.load_robot(_puma_with_task(tmp_path, task))
    message = str(caught.value)
    assert f"{field}:" in message and says in message and "\n" not in message, message


@pytest.fixture(scope="module")
def two_hands():
    return load_example_robot("pr2_two_hands", "pr2_description")


def test_pr2_two_hands_rows_are_the_one_hand_robots(two_hands, rng):
    """Right pose rows = the bundled pr2's task; left position rows = the left gripper's frame origin."""
    right = drake_mm.load_robot("pr2")
    q = rng.uniform(-0.5, 0.5, 18)
    np.testing.assert_array_equal(two_hands.task_pose(q)[:6], right.task_pose(q))
    np.testing.assert_array_equal(two_hands.task_jacobian(q)[:6], right.task_jacobian(q))
    left = two_hands.plant.GetFrameByName("l_gripper_tool_frame")
    np.testing.assert_allclose(two_hands.task_pose(q)[6:], left.CalcPoseInWorld(two_hands._context_at(q)).translation(),
                               atol=1e-15)
    J_fd = np.stack([_frame_derivative(two_hands, 1, "position", q, e) for e in np.eye(18)], axis=-1)
    np.testing.assert_allclose(two_hands.task_jacobian(q)[6:], J_fd, atol=1e-8)


def test_pr2_two_hand_reach_converges_and_is_drawn_per_hand(two_hands, tmp_path):
    from drake_mm.scenario.loading import load_scenario
    from drake_mm.sim.run import run_scenario
    from drake_mm.viz.meshcat import start_meshcat
    meshcat = start_meshcat(port=0, quiet=True)
    # The scenario's 8 s: the torso rides its URDF rate limit (0.013 m/s) for 2.4 s of the reach, so at 6 s the
    # error is still 2.9e-6 (1.6e-9 at 8 s, measured).
    scenario = load_scenario(ROOT / "diagrams" / "pr2_two_hands.yaml")
    result = run_scenario(scenario, out_dir=tmp_path / "run", meshcat=meshcat)
    s = result.summary
    assert s["status"] == "ok" and s["final_task_error_norm"] < 1e-6, s
    assert s["task_names"][6:] == ["left.x_e", "left.y_e", "left.z_e"] and len(s["final_task_error"]) == 9
    np.testing.assert_allclose(result.log["r"][-1], scenario.reference.goal, atol=1e-6)
    q = result.log["q"]
    assert q[-1, 0] > 0.5   # the base drove toward goals beyond the arms' reach
    for hand in ("right", "left"):
        for part in ("reference/goal", "r_des/point", "ee_path/segment_0"):
            assert meshcat.HasPath(f"{OVERLAY_PATH}/{hand}/{part}"), (hand, part)
    assert meshcat.HasPath(f"{OVERLAY_PATH}/right/base_trail/segment_0")
    assert not meshcat.HasPath(f"{OVERLAY_PATH}/left/base_trail")   # one trail: the base is one
    # The plots read each hand's columns by name: the plane view's paths, the overview's error sizes.
    from drake_mm.viz.plot_data import load_run
    from drake_mm.viz.plot_figures import _error_norms, _frame_columns
    run = load_run(tmp_path / "run")
    assert _frame_columns(run) == [("right", 0, 1), ("left", 6, 7)]
    norms = _error_norms(run)
    assert [label for label, _, _ in norms] == ["right", "left"] and norms[1][2] is None   # the left hand: no angle
    np.testing.assert_allclose(norms[1][1], np.linalg.norm(result.log["task_error"][:, 6:], axis=1))

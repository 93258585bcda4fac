"""The reach warning: a valid scenario whose goal the robot very likely cannot track in time.

It warns (ScenarioWarning) and never fails: the bounds are generous estimates, and a
user may mean to watch the robot fall behind. It needs the robot's kinematics (the start
pose f(q0), the base's height), so it takes the Robot the station builds anyway rather
than building one while a scenario is loaded: loading knows no plant.
"""

import warnings

import numpy as np

from drake_mm.scenario.config import Scenario, ScenarioWarning

# For the goal warning: an average speed a wheeled base plausibly reaches (m/s).
PLAUSIBLE_BASE_SPEED = 2.0
# The fields warn_if_goal_looks_unreachable reads.
REACH_FIELDS = {"robot", "initial_positions", "reference"}


def warn_if_goal_looks_unreachable(scenario: Scenario, robot, source: str | None = None) -> None:
    """Warns (ScenarioWarning, never fails) about goals the robot very likely cannot track.

    A mobile manipulator's workspace is unbounded in x-y (the base drives), so
    the checks are about time and height, with generous bounds:
    - x-y: the end effector moves at most (base travel) + (arm swing); we warn
      when the goal is farther from the start than PLAUSIBLE_BASE_SPEED (2 m/s,
      a fast indoor base) times the segment's duration plus twice the arm's reach.
    - z, for a 'position' or 'pose' task with only revolute arm joints: the base keeps
      frame {3} at a fixed height, and the arm cannot reach farther than the sum
      of its |a_i| + |d_i| and the end-effector offset from it.
    The start is reference.start, or the pose f(q0) the run starts from.

    Args:
        robot: the scenario's robot (model.Robot: the controller's, nominal one).
        source: what the message names; default the pass that set the goal (scenario.reach_source).
    """
    ref = scenario.reference
    src = source or scenario.reach_source or scenario.source or "<scenario>"
    description = robot.description
    q0 = np.zeros(robot.num_positions) if scenario.initial_positions is None else np.asarray(
        scenario.initial_positions, float)
    start = robot.task_pose(q0) if ref.start is None else np.asarray(ref.start, float)
    if ref.kind == "waypoints":
        targets = [(f"reference.points[{i}]", np.asarray(p, float), T, f"reference.durations[{i}]")
                   for i, (p, T) in enumerate(zip(ref.points, ref.durations))]
    else:
        targets = [("reference.goal", np.asarray(ref.goal, float), ref.duration, "reference.duration")]
    arm_reach = sum(abs(j.a) + abs(j.d) for j in description.joints[3:])
    if description.arm_model is not None:   # the file's joint offsets and the mount (an upper bound)
        arm_reach += description.arm_model.reach
    revolute_arm = all(t == "revolute" for _, t in description.position_joints[3:])
    frames = description.task_frames()
    for k, frame in enumerate(frames):   # each end-effector frame's position rows (x, y[, z]) on their own
        rows = robot.plant_model.task_rows(k)
        reach = arm_reach + float(np.linalg.norm(np.asarray(frame.end_effector_offset[:3], float)))
        base_height = None
        if frame.kind in ("position", "pose") and revolute_arm:
            X_W3 = robot.handles.base_body.EvalPoseInWorld(robot.plant.CreateDefaultContext())
            base_height = float(X_W3.translation()[2])
        which = f" ({frame.name}'s rows)" if len(frames) > 1 else ""
        _warn_per_frame(src, [(f + which, x[rows], T, d) for f, x, T, d in targets], start[rows], reach,
                        base_height)


def _warn_per_frame(src, targets, start, reach, base_height) -> None:
    previous = start
    for field, target, T, duration_field in targets:
        distance = float(np.linalg.norm(target[:2] - previous[:2]))
        limit = PLAUSIBLE_BASE_SPEED * T + 2 * reach
        if distance > limit:
            where = "the start" if previous is start else "the previous waypoint"
            warnings.warn(f"{src}: {field}: is {distance:.3g} m from {where} in x-y, more than a "
                          f"base at {PLAUSIBLE_BASE_SPEED:g} m/s plus the arm's swing covers in {duration_field} "
                          f"= {T:g} s; expected at most {limit:.3g} m, or a longer duration", ScenarioWarning,
                          stacklevel=4)
        if base_height is not None and abs(target[2] - base_height) > reach + 1e-9:
            warnings.warn(f"{src}: {field}: z = {target[2]:g} m is out of the arm's reach; expected z within "
                          f"{base_height:g} ± {reach:.3g} m (the base keeps the arm at a fixed height)",
                          ScenarioWarning, stacklevel=4)
        previous = target

__all__ = ["warn_if_goal_looks_unreachable", "PLAUSIBLE_BASE_SPEED", "REACH_FIELDS"]

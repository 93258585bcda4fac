"""Meshcat views of a run that never change its numbers.

A viewer inside the simulated diagram steers it: MeshcatVisualizer's periodic
publish events end integrator steps. So the robot is drawn by a separate,
visualization-only diagram (its own plant + SceneGraph + MeshcatVisualizer)
that is given positions: live from the simulator's monitor, throttled by wall
time, and after the run from the per-step log, recorded into Meshcat's
animation (replay.html). The wheels of a differential-drive base turn too:
their angles are ∫ ω dt of the logged wheel rates (the paper's unicycle has
no wheel bodies).
"""

import time

import numpy as np
from pydrake.geometry import Box, MeshcatVisualizer, MeshcatVisualizerParams, Rgba, Role
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.framework import DiagramBuilder

from drake_mm.constraints import DifferentialDrive
from drake_mm.description import RobotDescription
from drake_mm.plant_builder import add_robot
from drake_mm.run_log import distinct_times, has_wheels, hermite

WHEELS_PATH = "drake_mm/wheels"
REPLAY_FRAME_RATE = 30.0     # frames per second of replay.html
MAX_REPLAY_FRAMES = 3000     # long runs get a lower frame rate: replay.html stays a few MB
LIVE_FRAME_RATE = 30.0       # live redraws per second of wall time


def wheel_angles(t, eta, wheel_radius: float, axle_track: float) -> np.ndarray:
    """(left, right) wheel angles (rad) at the log's times: ∫ ω dt by the trapezoid rule."""
    rates = np.column_stack(DifferentialDrive.wheel_speeds(np.asarray(eta).T, wheel_radius, axle_track))
    steps = 0.5 * (rates[1:] + rates[:-1]) * np.diff(t)[:, None]
    return np.vstack([np.zeros((1, 2)), np.cumsum(steps, axis=0)])


class _WheelSpokes:
    """A spoke through each drive wheel, a little wider than it, so its rotation shows."""

    def __init__(self, meshcat, description: RobotDescription, heading_frame):
        base = description.base
        self._meshcat, self._r, self._frame = meshcat, base.wheel_radius, heading_frame
        self._hubs, width = self._wheel_hubs(description, base.axle_track, base.wheel_radius)
        for side in ("left", "right"):
            meshcat.SetObject(f"{WHEELS_PATH}/{side}", Box(0.012, width + 0.004, 1.9 * base.wheel_radius),
                              Rgba(0.95, 0.95, 0.95, 1))

    @staticmethod
    def _wheel_hubs(description, axle_track, wheel_radius):
        """Hub positions in the heading frame {3} (left, right) and the wheel width: those of the
        description's wheel cylinders when it draws some, else on the axle at ±b/2 on the floor."""
        link = description.link_for(description.base.joints[2])
        cylinders = [v for v in (link.visuals if link else []) if v.shape == "cylinder" and abs(v.position[1]) > 0]
        if len(cylinders) >= 2:
            left = max(cylinders, key=lambda v: v.position[1])
            right = min(cylinders, key=lambda v: v.position[1])
            return (np.array(left.position), np.array(right.position)), max(left.size[1], right.size[1])
        return (np.array([0.0, axle_track / 2, np.nan]), np.array([0.0, -axle_track / 2, np.nan])), 0.04

    def draw(self, plant_context, angles, time_in_recording=None):
        X_W3 = self._frame.CalcPoseInWorld(plant_context)
        for side, hub, angle in (("left", self._hubs[0], angles[0]), ("right", self._hubs[1], angles[1])):
            center = X_W3.translation() + X_W3.rotation().matrix() @ np.nan_to_num(hub)
            if np.isnan(hub[2]):
                center[2] = self._r   # no drawn wheel: the axle at wheel-radius height above the floor
            # The wheel turns about the base's lateral axis y3.
            X = RigidTransform(X_W3.rotation() @ RotationMatrix.MakeYRotation(angle), center)
            if time_in_recording is None:
                self._meshcat.SetTransform(f"{WHEELS_PATH}/{side}", X)
            else:
                self._meshcat.SetTransform(f"{WHEELS_PATH}/{side}", X, time_in_recording)


class RobotView:
    """Draws a robot description's geometry in `meshcat` at given positions q.

    Args:
        duration: the run's length (s), to choose the replay's frame rate (at most
            MAX_REPLAY_FRAMES frames).
    """

    def __init__(self, description: RobotDescription, meshcat, duration: float = 10.0):
        self.meshcat = meshcat
        self.frame_rate = min(REPLAY_FRAME_RATE, MAX_REPLAY_FRAMES / max(duration, 1e-9))
        builder = DiagramBuilder()
        plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
        handles = add_robot(plant, description)
        plant.Finalize()
        self._visualizer = MeshcatVisualizer.AddToBuilder(
            builder, scene_graph, meshcat,
            MeshcatVisualizerParams(role=Role.kIllustration, publish_period=1.0 / self.frame_rate))
        self._diagram = builder.Build()
        self._plant = plant
        self._context = self._diagram.CreateDefaultContext()
        self._plant_context = plant.GetMyMutableContextFromRoot(self._context)
        self._description = description
        self._wheels = _WheelSpokes(meshcat, description, handles.base_body.body_frame()) \
            if has_wheels(description) else None
        self._wheel_angles = np.zeros(2)
        self._last_live = (-np.inf, None)   # (wall time, sim time) of the last live draw

    def draw(self, t: float, q, wheel_angles=None, recording: bool = False) -> None:
        self._context.SetTime(t)
        self._plant.SetPositions(self._plant_context, q)
        self._diagram.ForcedPublish(self._context)
        if self._wheels is not None and wheel_angles is not None:
            self._wheels.draw(self._plant_context, wheel_angles, t if recording else None)

    def draw_live(self, t: float, q, eta) -> None:
        """At most LIVE_FRAME_RATE redraws per wall second; the wheels integrate η between them."""
        now = time.perf_counter()
        last_wall, last_t = self._last_live
        if now - last_wall < 1.0 / LIVE_FRAME_RATE:
            return
        if self._wheels is not None and last_t is not None:
            base = self._description.base
            rates = np.array(DifferentialDrive.wheel_speeds(eta, base.wheel_radius, base.axle_track))
            self._wheel_angles = self._wheel_angles + (t - last_t) * rates
        self._last_live = (now, t)
        self.draw(t, q, self._wheel_angles)

    def record(self, log: dict) -> None:
        """Records the logged motion (per-step `t`, `q`, `v`, `eta`) as Meshcat's animation and
        publishes it (live viewers get the animation player; `meshcat.StaticHtml()` embeds it)."""
        t, q = np.asarray(log["t"]), np.asarray(log["q"])
        if len(t) == 0:
            return
        keep = distinct_times(t)
        times = self._frame_times(t)
        if keep.sum() > 1:
            # Cubic Hermite through the steps with the exact q̇ at each: smooth at any frame rate.
            frames = hermite(t[keep], q[keep], np.asarray(log["v"])[keep], times)
        else:
            times, frames = t[-1:], q[-1:]
        angles = None
        if self._wheels is not None and len(t) > 1:
            base = self._description.base
            a = wheel_angles(t, log["eta"], base.wheel_radius, base.axle_track)
            angles = np.column_stack([np.interp(times, t, a[:, k]) for k in range(2)])
        self._visualizer.StartRecording(set_transforms_while_recording=False)
        # A hair past each grid time, so Meshcat's frame index (time × rate, rounded down) is k.
        nudge = 1e-9 / self.frame_rate
        for k, (s, qk) in enumerate(zip(times, frames)):
            self.draw(s + nudge, qk, None if angles is None else angles[k], recording=True)
        self._visualizer.StopRecording()
        self._visualizer.PublishRecording()
        # And the final pose as the scene itself (what a viewer shows outside the animation).
        self.draw(times[-1], frames[-1], None if angles is None else angles[-1])

    def _frame_times(self, t) -> np.ndarray:
        period = 1.0 / self.frame_rate
        # Frames on the animation's own grid (k / frame rate), so each lands on one frame.
        first, last = np.ceil(t[0] / period - 1e-9), np.floor(t[-1] / period + 1e-9)
        grid = np.arange(first, last + 1) * period
        return grid if len(grid) else t[-1:]

"""Meshcat views of a run that never change its numbers.

A viewer inside the simulated diagram steers it: MeshcatVisualizer's periodic
publish events end integrator steps. So the robot is drawn by a separate,
visualization-only diagram (its own plant + SceneGraph + MeshcatVisualizer)
that is given positions: live from the simulator's monitor, throttled by wall
time, and after the run from the per-step log, recorded into Meshcat's
animation (replay.html). The wheels of a differential-drive base turn too:
their angles are ∫ ω dt of the logged wheel rates (the paper's unicycle has
no wheel bodies). Around the robot (viz/overlays.py): the camera framed on the
whole run's workspace, the reference path and goal, the r_d marker, the
end-effector path and a fading base trail, framed on the robot's own geometry. A
link a user expects to see that is drawn by nothing (no `visuals`, an arm file's
link without <visual>, not welded to a drawn one, not a massless frame) gets a
stand-in no larger than the robot, said once per description in a StandInVisualNote
warning. A mesh visual Meshcat does not draw (an .stl of an SDFormat file: drake_mm converts a
URDF's, description/meshes.py) is left out of the view: Drake's Meshcat skips drawing it with a
warning but still embeds its bytes in replay.html (a 300 MB STL made a 421 MB replay).
"""

import time
import warnings

import numpy as np
from pathlib import Path

from pydrake.geometry import (Box, Capsule, Convex, GeometryInstance, MakePhongIllustrationProperties, Mesh, Meshcat,
                              MeshcatVisualizer, MeshcatVisualizerParams, Rgba, Role)
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.multibody.tree import BodyIndex
from pydrake.systems.framework import DiagramBuilder

from drake_mm.model.constraints import DifferentialDrive
from drake_mm.description.meshes import DRAWN_SUFFIXES
from drake_mm.description.types import RobotDescription, has_wheels
from drake_mm.model.plant_builder import add_robot
from drake_mm.viz.interpolation import distinct_times, hermite
from drake_mm.viz.overlays import (OVERLAY_PATH, VERTICAL_FOV_DEG, GeometryBoxes, RunOverlays, camera_pose,
                                   segment_pose)

WHEELS_PATH = "drake_mm/wheels"
REPLAY_FRAME_RATE = 30.0     # frames per second of replay.html
MAX_REPLAY_FRAMES = 3000     # long runs get a lower frame rate: replay.html stays a few MB
LIVE_FRAME_RATE = 30.0       # live redraws per second of wall time
FLOOR_LIFT = 0.003           # the base trail's height above the floor (m): drawn over the grid
CAMERA_SAMPLES = 60          # frames whose robot geometry bounds the camera framing
STAND_IN_COLOR = np.array([0.3, 0.45, 0.75, 1.0])
MIN_CAPSULE_LENGTH = 0.01    # m: shorter links are drawn as their inertia box
# A body lighter than this fraction of the robot is a frame (a sensor's, a tool's), not a part to draw.
NEGLIGIBLE_MASS_FRACTION = 1e-3


class StandInVisualNote(UserWarning):
    """Links without visual geometry are drawn as stand-ins (their inertia box or a capsule)."""


_NOTED: set = set()   # descriptions (and ("undrawn", description)) whose note was given, once per process


class UndrawnMeshNote(UserWarning):
    """Mesh visuals in a format Meshcat does not draw are left out of the view (not embedded either)."""


def remove_undrawn_meshes(plant, scene_graph, description: RobotDescription) -> list[str]:
    """Takes the illustration role from every mesh visual Meshcat does not draw (see the module doc);
    returns their file names, said once per description in an UndrawnMeshNote."""
    inspector = scene_graph.model_inspector()
    removed = []
    for gid in inspector.GetAllGeometryIds(Role.kIllustration):
        shape = inspector.GetShape(gid)
        if isinstance(shape, (Mesh, Convex)) and shape.source().is_path() and \
                Path(shape.source().path()).suffix.lower() not in DRAWN_SUFFIXES:
            scene_graph.RemoveRole(plant.get_source_id(), gid, Role.kIllustration)
            removed.append(Path(shape.source().path()).name)
    if removed and ("undrawn", description.source) not in _NOTED:
        _NOTED.add(("undrawn", description.source))
        warnings.warn(f"{description.source}: {len(removed)} mesh visual(s) in a format Meshcat does not draw "
                      f"({', '.join(sorted(set(removed))[:5])}) left out of the view and of replay.html; convert "
                      f"them to {', '.join(DRAWN_SUFFIXES)}", UndrawnMeshNote, stacklevel=3)
    return removed


def inertia_box(spatial_inertia) -> tuple[np.ndarray, RigidTransform] | None:
    """(size, X_BBox): the uniform solid box with the body's mass and central inertia (along its
    principal axes, at its centre of mass), each side at least 1 cm; None for a massless body."""
    mass = spatial_inertia.get_mass()
    if not mass > 1e-9:
        return None
    com = spatial_inertia.get_com()
    I = spatial_inertia.Shift(com).CalcRotationalInertia().CopyToFullMatrix3()
    moments, axes = np.linalg.eigh(I)
    if np.linalg.det(axes) < 0:
        axes[:, 2] = -axes[:, 2]
    total = moments.sum()
    # Solid box: I_i = m (l_j² + l_k²) / 12, so l_i² = 6 (I_j + I_k − I_i) / m.
    size = np.sqrt(np.maximum(6.0 * (total - 2.0 * moments) / mass, 0.0))
    return np.maximum(size, 0.01), RigidTransform(RotationMatrix(axes), com)


def robot_extent(boxes: GeometryBoxes, plant_context) -> float:
    """The diagonal (m) of the axis-aligned box around `boxes` (the robot's own visual geometry) at
    the plant context's positions; 0 for a robot that draws nothing."""
    corners = boxes.corners(plant_context)
    return float(np.linalg.norm(np.ptp(corners, axis=0))) if len(corners) else 0.0


def add_stand_in_visuals(plant, scene_graph, handles, description: RobotDescription,
                         own: GeometryBoxes | None = None) -> tuple[list[str], list]:
    """Draws the bodies a user expects to see that draw nothing: a capsule from a body's inboard
    joint to each outboard joint (and the tool frame) when they are MIN_CAPSULE_LENGTH apart, else
    (and always for the base) its inertia box, never larger than the robot's own extent (a box's
    diagonal at most `robot_extent`'s, when the robot draws anything).

    No stand-in for a body that a body welded to it draws (a sensor frame on a drawn head, a tool
    frame on a drawn hand), nor for one of negligible mass (below NEGLIGIBLE_MASS_FRACTION of the
    robot's: a frame holder such as base_footprint, or a sensor link whose placeholder inertia
    would make a metre-sized box). `plant` is finalized; the stand-ins are registered with
    `scene_graph` on the plant's body frames; `own` is the robot's own geometry's GeometryBoxes,
    if already found.

    Returns:
        (the names of the bodies given stand-ins, the stand-in geometries' ids).
    """
    drawn, ids = [], []
    bodies = [plant.get_body(BodyIndex(i)) for i in range(1, plant.num_bodies())]
    total_mass = sum(b.default_mass() for b in bodies)
    has_visuals = {b.index() for b in bodies if plant.GetVisualGeometriesForBody(b)}
    plant_context = plant.CreateDefaultContext()
    largest = robot_extent(own or GeometryBoxes(plant, scene_graph), plant_context)
    joints = [plant.get_joint(i) for i in plant.GetJointIndices()]
    tool = handles.end_effector_frame
    for body in bodies:
        welded = {b.index() for b in plant.GetBodiesWeldedTo(body)} | {body.index()}
        if welded & has_visuals or not body.default_mass() > NEGLIGIBLE_MASS_FRACTION * total_mass:
            continue
        inboard = [j for j in joints if j.child_body().index() == body.index()]
        start = inboard[0].frame_on_child().GetFixedPoseInBodyFrame().translation() if inboard else np.zeros(3)
        ends = [j.frame_on_parent().GetFixedPoseInBodyFrame().translation() for j in joints
                if j.parent_body().index() == body.index()]
        if tool.body().index() == body.index():
            ends.append(tool.GetFixedPoseInBodyFrame().translation())
        ends = [e for e in ends if np.linalg.norm(e - start) >= MIN_CAPSULE_LENGTH]
        is_base = body.index() == handles.base_body.index()
        shapes = []
        if ends and not is_base:
            radius = max(0.01, 0.06 * max(np.linalg.norm(e - start) for e in ends))
            for e in ends:
                X, length = segment_pose(start, e)
                shapes.append((Capsule(radius, length), X))
        else:
            box = inertia_box(body.default_spatial_inertia())
            if box is None:   # no mass to size a box from
                continue
            size, X_BBox = box
            if largest > 0 and np.linalg.norm(size) > largest:
                size = size * (largest / np.linalg.norm(size))
            shapes.append((Box(*size), X_BBox))
        frame_id = plant.GetBodyFrameIdOrThrow(body.index())
        for k, (shape, X_BG) in enumerate(shapes):
            instance = GeometryInstance(X_BG, shape, f"{body.name()}_stand_in_{k}")
            instance.set_illustration_properties(MakePhongIllustrationProperties(STAND_IN_COLOR))
            ids.append(scene_graph.RegisterGeometry(plant.get_source_id(), frame_id, instance))
        drawn.append(body.name())
    if drawn and description.source not in _NOTED:
        _NOTED.add(description.source)
        warnings.warn(f"{description.source}: link(s) without visuals ({', '.join(drawn)}) are drawn as "
                      "stand-ins (the base and short links as their inertia box, the others as a capsule "
                      "between their joints); give them `visuals` (or <visual> in the arm file) to draw "
                      "them yourself", StandInVisualNote, stacklevel=3)
    return drawn, ids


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
        reference: the scenario's r_d(t) (PiecewisePolynomial) to draw the reference path, its
            waypoints and goal from; None draws them from the logged r_d (and nothing live).
    """

    def __init__(self, description: RobotDescription, meshcat, duration: float = 10.0, reference=None):
        self.meshcat = meshcat
        self.frame_rate = min(REPLAY_FRAME_RATE, MAX_REPLAY_FRAMES / max(duration, 1e-9))
        builder = DiagramBuilder()
        plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
        handles = add_robot(plant, description)
        plant.Finalize()
        self.undrawn_meshes = remove_undrawn_meshes(plant, scene_graph, description)
        # The camera frames the robot's own geometry; the stand-ins only when it has none.
        self._framed = GeometryBoxes(plant, scene_graph)
        self.stand_ins, self.stand_in_ids = add_stand_in_visuals(plant, scene_graph, handles, description, self._framed)
        if not self._framed.boxes:
            self._framed = GeometryBoxes(plant, scene_graph)
        self._scene_graph, self._handles = scene_graph, handles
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
        # One set of overlays per task frame (each its own path and target); the first draws the base trail.
        frames = description.task_frames()
        scale, rows = self._robot_size(), np.cumsum([0] + [f.size for f in frames])
        self.frame_overlays = [RunOverlays(meshcat, f.kind, reference, scale=scale,
                                           path=OVERLAY_PATH if len(frames) == 1 else f"{OVERLAY_PATH}/{f.name}",
                                           rows=None if len(frames) == 1 else slice(rows[k], rows[k + 1]),
                                           base_trail=k == 0) for k, f in enumerate(frames)]
        self.overlays = self.frame_overlays[0]

    def _robot_size(self) -> float:
        """The diagonal of the robot's bounding box at q = 0 (m): sets marker and tube sizes."""
        return robot_extent(self._framed, self._plant_context) or 0.5

    def _points(self):
        """(base trail point on the floor, each task frame's end-effector point (k, 3)) at the plant
        context's positions."""
        base = self._handles.base_body.EvalPoseInWorld(self._plant_context).translation().copy()
        base[2] = FLOOR_LIFT
        ee = np.array([frame.CalcPoseInWorld(self._plant_context).translation()
                       for frame in self._handles.task_frames])
        return base, ee

    def frame_camera(self, frames, extra_points=()) -> None:
        """Frames Meshcat's camera on the robot's geometry at positions `frames` (rows of q) and on
        `extra_points` (paths, targets)."""
        rows = np.atleast_2d(frames)
        pick = np.unique(np.linspace(0, len(rows) - 1, min(len(rows), CAMERA_SAMPLES)).round().astype(int))
        clouds = []
        for qk in rows[pick]:
            self._plant.SetPositions(self._plant_context, qk)
            clouds.append(self._framed.corners(self._plant_context))
        clouds.extend(np.atleast_2d(p) for p in extra_points if len(p))
        points = np.vstack(clouds)
        if len(points):
            camera, target = camera_pose(points)
            self.meshcat.SetCamera(Meshcat.PerspectiveCamera(fov=VERTICAL_FOV_DEG, near=0.01, far=1000.0))
            self.meshcat.SetCameraPose(camera, target)

    def draw(self, t: float, q, wheel_angles=None, recording: bool = False) -> None:
        self._context.SetTime(t)
        self._plant.SetPositions(self._plant_context, q)
        self._diagram.ForcedPublish(self._context)
        if self._wheels is not None and wheel_angles is not None:
            self._wheels.draw(self._plant_context, wheel_angles, t if recording else None)

    def draw_live(self, t: float, q, eta) -> None:
        """At most LIVE_FRAME_RATE redraws per wall second; the wheels integrate η between them.
        The first draw frames the camera on q and the reference path and draws the reference."""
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
        base, ee = self._points()
        reference = self.overlays.reference
        if last_t is None:
            for overlays, p in zip(self.frame_overlays, ee):
                overlays.draw_reference(p[2])
            # The run's workspace is not known yet: the robot where it starts and where r_d goes.
            self.frame_camera(q, [o.reference_points(p[2]) for o, p in zip(self.frame_overlays, ee)])
        for overlays, p in zip(self.frame_overlays, ee):
            pose = None if reference is None else overlays.r_des_pose(reference.value(t)[:, 0], p[2])
            overlays.draw_live(t, base, p, pose, now)

    def record(self, log: dict) -> None:
        """Records the logged motion (per-step `t`, `q`, `v`, `eta`) as Meshcat's animation and
        publishes it (live viewers get the animation player; `meshcat.StaticHtml()` embeds it)."""
        # A failed run's last rows may be non-finite: the replay shows the motion up to them.
        finite = np.all(np.isfinite(np.asarray(log["q"])), axis=1) & np.all(np.isfinite(np.asarray(log["v"])), axis=1)
        upto = len(finite) if finite.all() else int(np.argmin(finite))
        log = {k: np.asarray(log[k])[:upto] for k in ("t", "q", "v", "eta", "r_des") if k in log}
        t, q = log["t"], log["q"]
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
        r_des = np.asarray(log["r_des"]) if "r_des" in log else None
        if r_des is not None and len(times) > 1:
            # The reference is piecewise smooth and exact at the steps: linear between them is plenty.
            r_des = np.column_stack([np.interp(times, t[keep], r_des[keep, k]) for k in range(r_des.shape[1])])
        elif r_des is not None:
            r_des = r_des[-1:]
        self._visualizer.StartRecording(set_transforms_while_recording=False)
        # A hair past each grid time, so Meshcat's frame index (time × rate, rounded down) is k.
        nudge = 1e-9 / self.frame_rate
        tasks = len(self.frame_overlays)
        base_points, ee_points = np.zeros((len(times), 3)), np.zeros((len(times), tasks, 3))
        for k, (s, qk) in enumerate(zip(times, frames)):
            self.draw(s + nudge, qk, None if angles is None else angles[k], recording=True)
            base_points[k], ee_points[k] = self._points()
        for j, overlays in enumerate(self.frame_overlays):
            heights = ee_points[:, j, 2]
            overlays.draw_reference(heights[0], r_des)
            if r_des is not None:
                overlays.record(times, base_points, ee_points[:, j], r_des, heights, nudge)
        self._visualizer.StopRecording()
        self._visualizer.PublishRecording()
        self.frame_camera(frames, [ee_points.reshape(-1, 3)] + [
            o.reference_points(ee_points[0, j, 2], r_des) for j, o in enumerate(self.frame_overlays)])
        # And the final pose as the scene itself (what a viewer shows outside the animation).
        self.draw(times[-1], frames[-1], None if angles is None else angles[-1])
        if r_des is not None:
            for j, overlays in enumerate(self.frame_overlays):
                self.meshcat.SetTransform(f"{overlays.path}/r_des", overlays.r_des_pose(r_des[-1], ee_points[-1, j, 2]))

    def _frame_times(self, t) -> np.ndarray:
        period = 1.0 / self.frame_rate
        # Frames on the animation's own grid (k / frame rate), so each lands on one frame.
        first, last = np.ceil(t[0] / period - 1e-9), np.floor(t[-1] / period + 1e-9)
        grid = np.arange(first, last + 1) * period
        return grid if len(grid) else t[-1:]

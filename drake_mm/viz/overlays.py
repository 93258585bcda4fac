"""What the viewer draws besides the robot: camera framing, paths, targets, a fading trail.

All of it is drawn from positions the viewer is given (the per-step log after
the run, the monitor's state live), into Meshcat only: nothing here touches the
simulated diagram. In a recording the trail and the end-effector path appear
as the robot reaches them (a "visible" keyframe per segment), the trail fades
with age (a "material.opacity" keyframe pair per segment) and the r_d marker
moves (a transform per frame), so Meshcat's animation player scrubs them with
the robot.
"""

import math

import numpy as np
from pydrake.geometry import Box, CalcObb, Cylinder, Rgba, Sphere
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

OVERLAY_PATH = "drake_mm/overlays"
BASE_TRAIL_COLOR = Rgba(0.15, 0.4, 0.95, 0.99)    # < 1: a transparent material, so its opacity can fade
EE_PATH_COLOR = Rgba(0.95, 0.55, 0.05, 1.0)
REFERENCE_COLOR = Rgba(0.1, 0.7, 0.25, 0.4)   # a translucent tube around the end-effector path
TARGET_COLOR = Rgba(0.1, 0.75, 0.25, 1.0)
TRAIL_FADE_S = 2.0             # a base-trail segment fades from 1 to TRAIL_MIN_OPACITY in this time
TRAIL_MIN_OPACITY = 0.2        # ... and stays this visible: the whole path remains readable
MAX_SEGMENTS = 400             # per path: a long run gets coarser segments, not a bigger file
VERTICAL_FOV_DEG = 45.0        # narrower than Meshcat's default 75°: less distortion up close
ASSUMED_ASPECT = 4.0 / 3.0     # framing fits a 4:3 window; wider windows only add room at the sides
CAMERA_ELEVATION_DEG = 55.0


def task_points(task_kind: str, r, ee_height) -> np.ndarray:
    """World points (N, 3) of task coordinates r (N, p): (x, y) at the end effector's height for a
    planar posture (its third row is the heading ψ), the first three rows otherwise."""
    r = np.atleast_2d(np.asarray(r, float))
    if task_kind == "planar_posture":
        z = np.broadcast_to(np.asarray(ee_height, float), (len(r),))
        return np.column_stack([r[:, 0], r[:, 1], z])
    return r[:, :3].copy()


def task_rotation(task_kind: str, r) -> RotationMatrix | None:
    """The orientation r asks for: Rz(ψ) (planar posture), R(roll, pitch, yaw) (pose), none (position)."""
    if task_kind == "planar_posture":
        return RotationMatrix.MakeZRotation(float(r[2]))
    if task_kind == "pose":
        return RotationMatrix(RollPitchYaw(np.asarray(r[3:6], float)))
    return None


def decimate(points, times, max_segments: int = MAX_SEGMENTS, min_length: float = 0.01):
    """Indices of the points kept for a path of at most `max_segments` segments, each at least
    `min_length` long (or longer, for long paths), always keeping the first and the last."""
    points = np.asarray(points, float)
    if len(points) == 0:
        return np.zeros(0, int)
    steps = np.linalg.norm(np.diff(points, axis=0), axis=1)
    total = float(np.sum(steps))
    spacing = max(min_length, total / max_segments)
    keep, travelled = [0], 0.0
    for k, s in enumerate(steps, start=1):
        travelled += s
        if travelled >= spacing:
            keep.append(k)
            travelled = 0.0
    if keep[-1] != len(points) - 1 and len(points) > 1:
        keep.append(len(points) - 1)
    return np.asarray(keep, int)


def segment_pose(a, b) -> tuple[RigidTransform, float]:
    """Pose of a z-axis cylinder (or a box of length along z) from point a to b, and its length."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    d = b - a
    length = float(np.linalg.norm(d))
    if length < 1e-12:
        return RigidTransform((a + b) / 2), 0.0
    z = d / length
    # x across the segment and horizontal where possible, so a flat box lies flat on the floor.
    x = np.cross([0.0, 0.0, 1.0], z)
    if np.linalg.norm(x) < 1e-9:
        x = np.array([1.0, 0.0, 0.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return RigidTransform(RotationMatrix(np.column_stack([x, y, z])), (a + b) / 2), length


class GeometryBoxes:
    """The oriented bounding boxes of a plant's illustration geometry, each found once (a mesh's from
    its file: Drake reads an .obj to bound it), to give their world corners at any positions."""

    _SIGNS = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)

    def __init__(self, plant, scene_graph):
        inspector = scene_graph.model_inspector()
        self.boxes = []   # (body, X_BO of the box, its half widths; None: a point at the geometry's origin)
        for gid in inspector.GetAllGeometryIds():
            if inspector.GetIllustrationProperties(gid) is None:
                continue
            body = plant.GetBodyFromFrameId(inspector.GetFrameId(gid))
            if body is None:
                continue
            X_BG = inspector.GetPoseInFrame(gid)
            try:
                obb = CalcObb(inspector.GetShape(gid))
            except RuntimeError:   # a mesh Drake cannot hull (.dae): its origin stands for it
                obb = None
            self.boxes.append((body, X_BG, None) if obb is None else (body, X_BG @ obb.pose(), obb.half_width()))

    def corners(self, plant_context) -> np.ndarray:
        """World corners (8 per box, 1 per point) at the plant context's positions, (N, 3)."""
        corners = []
        for body, X_BO, half in self.boxes:
            X_WO = body.EvalPoseInWorld(plant_context) @ X_BO
            if half is None:
                corners.append(X_WO.translation()[None, :])
            else:
                corners.append(X_WO.translation() + (self._SIGNS * half) @ X_WO.rotation().matrix().T)
        return np.vstack(corners) if corners else np.zeros((0, 3))


def camera_pose(points, elevation_deg: float = CAMERA_ELEVATION_DEG, margin: float = 0.88):
    """(camera position, target) that frame every point in Meshcat's default camera.

    The camera looks at the centre of the points' bounding box across their main horizontal
    direction (so the motion runs left to right on the screen), from `elevation_deg` above the
    floor, as close as it can while every point stays inside `margin` of the field of view.
    """
    points = np.asarray(points, float).reshape(-1, 3)
    points = points[np.all(np.isfinite(points), axis=1)]
    if len(points) == 0:
        points = np.zeros((1, 3))
    lo, hi = points.min(axis=0), points.max(axis=0)
    target = (lo + hi) / 2
    xy = points[:, :2] - target[:2]
    spread = xy.T @ xy
    if np.allclose(spread, 0):
        along = np.array([1.0, 0.0])
    else:
        w, vecs = np.linalg.eigh(spread)
        along = vecs[:, -1]
        # The main direction only counts when it is one: a round workspace keeps the +x view.
        if w[-1] < 1.5 * w[0]:
            along = np.array([1.0, 0.0])
        if along[0] < 0:
            along = -along
    side = np.array([along[1], -along[0]])       # to the right of `along`: the camera looks from there
    el = math.radians(elevation_deg)
    back = np.array([side[0] * math.cos(el), side[1] * math.cos(el), math.sin(el)])
    forward = -back
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    tan_v = math.tan(math.radians(VERTICAL_FOV_DEG) / 2) * margin
    tan_h = math.tan(math.radians(VERTICAL_FOV_DEG) / 2) * ASSUMED_ASPECT * margin
    rel = points - target
    x, y, depth = rel @ right, rel @ up, rel @ forward

    def fits(d):
        ahead = depth + d
        return np.all(ahead > 1e-3) and np.all(np.abs(x) <= tan_h * ahead) and np.all(np.abs(y) <= tan_v * ahead)

    lo_d, hi_d = 1e-3, 1.0
    while not fits(hi_d) and hi_d < 1e6:
        hi_d *= 2.0
    for _ in range(50):
        mid = 0.5 * (lo_d + hi_d)
        lo_d, hi_d = (lo_d, mid) if fits(mid) else (mid, hi_d)
    return target + hi_d * back, target


class RunOverlays:
    """The paths, targets and trail of one run in `meshcat`, recorded or live.

    Args:
        task_kind: the task frame's kind (how its rows of r map to a point and an orientation).
        reference: the scenario's r_d(t) (a PiecewisePolynomial), or None (e.g. teleop): the
            reference is then drawn from the logged r_d.
        scale: a length that sets marker and tube sizes (m), e.g. the robot's size.
        path: where in the Meshcat tree (one per task frame when the task has several).
        rows: the rows of r (and r_d) that are this frame's; None: all.
        base_trail: draw the base's trail (one frame's overlays draw it).
    """

    def __init__(self, meshcat, task_kind: str, reference=None, scale: float = 0.5, path: str = OVERLAY_PATH,
                 rows: slice | None = None, base_trail: bool = True):
        self.meshcat, self.task_kind, self.reference = meshcat, task_kind, reference
        self.scale, self.path, self.rows, self.base_trail = scale, path, rows, base_trail
        self._tube = max(0.004, 0.012 * scale)
        self._live = None   # live state: last trail points, segment counts, wall-clock ages

    # ------------------------------------------------------------------ static parts
    def reference_points(self, ee_height, logged_r_des=None) -> np.ndarray:
        """The reference path as world points: the trajectory densely sampled, else the log's r_d."""
        if self.reference is not None:
            t0, t1 = self.reference.start_time(), self.reference.end_time()
            times = np.linspace(t0, t1, 400)
            r = np.array([self.reference.value(t)[:, 0] for t in times])
        elif logged_r_des is not None and len(logged_r_des):
            r = np.asarray(logged_r_des)
        else:
            return np.zeros((0, 3))
        return task_points(self.task_kind, self.own_rows(r), ee_height)

    def own_rows(self, r):
        """This frame's rows of r (N, p) or r (p,)."""
        r = np.asarray(r)
        return r if self.rows is None else r[..., self.rows]

    def draw_reference(self, ee_height, logged_r_des=None) -> None:
        """The reference path (thin green tubes), its waypoints and the goal (a translucent sphere)."""
        path = f"{self.path}/reference"
        self.meshcat.Delete(path)
        points = self.reference_points(ee_height, logged_r_des)
        if len(points) == 0:
            return
        keep = _corners_of(points)
        for k, (a, b) in enumerate(zip(points[keep[:-1]], points[keep[1:]])):
            X, length = segment_pose(a, b)
            if length > 0:
                self.meshcat.SetObject(f"{path}/segment_{k}", Cylinder(1.2 * self._tube, length), REFERENCE_COLOR)
                self.meshcat.SetTransform(f"{path}/segment_{k}", X)
        if self.reference is not None:
            breaks = self.reference.get_segment_times()
            r = np.array([self.reference.value(t)[:, 0] for t in breaks])
            for k, p in enumerate(task_points(self.task_kind, self.own_rows(r), ee_height)[1:-1]):
                self.meshcat.SetObject(f"{path}/waypoint_{k}", Sphere(1.6 * self._tube), REFERENCE_COLOR)
                self.meshcat.SetTransform(f"{path}/waypoint_{k}", RigidTransform(p))
        self.meshcat.SetObject(f"{path}/goal", Sphere(3.0 * self._tube), Rgba(0.1, 0.75, 0.25, 0.35))
        self.meshcat.SetTransform(f"{path}/goal", RigidTransform(points[-1]))
        # The current r_d: a sphere, with an arrow along the orientation asked for.
        marker = f"{self.path}/r_des"
        self.meshcat.SetObject(f"{marker}/point", Sphere(1.5 * self._tube), TARGET_COLOR)
        if self.task_kind != "position":
            arrow = 6.0 * self._tube
            self.meshcat.SetObject(f"{marker}/heading", Box(arrow, 0.5 * self._tube, 0.5 * self._tube), TARGET_COLOR)
            self.meshcat.SetTransform(f"{marker}/heading", RigidTransform([arrow / 2, 0.0, 0.0]))

    def r_des_pose(self, r_des, ee_height) -> RigidTransform:
        """Where the r_d marker goes for the whole task's r_d (p,) (this frame's rows picked here)."""
        r_des = self.own_rows(r_des)
        p = task_points(self.task_kind, np.asarray(r_des)[None, :], ee_height)[0]
        R = task_rotation(self.task_kind, r_des)
        return RigidTransform(p) if R is None else RigidTransform(R, p)

    # ------------------------------------------------------------------ recorded
    def record(self, times, base_points, ee_points, r_des, ee_heights, nudge: float) -> None:
        """Keyframes for the recording in progress (Meshcat.StartRecording): the r_d marker per frame,
        the base trail and the end-effector path segment by segment, shown as they are reached."""
        m = self.meshcat
        for s, rd, h in zip(times, r_des, ee_heights):
            m.SetTransform(f"{self.path}/r_des", self.r_des_pose(rd, h), s + nudge)
        self._record_path(f"{self.path}/ee_path", times, ee_points, EE_PATH_COLOR, self._tube * 0.6,
                          nudge, fade=False)
        if self.base_trail:
            self._record_path(f"{self.path}/base_trail", times, base_points, BASE_TRAIL_COLOR, self._tube,
                              nudge, fade=True)

    def _record_path(self, path, times, points, color, width, nudge, fade: bool) -> None:
        m = self.meshcat
        m.Delete(path)
        keep = decimate(points, times)
        t0 = times[0]
        for k, (i, j) in enumerate(zip(keep[:-1], keep[1:])):
            name = f"{path}/segment_{k}"
            self._add_segment(name, points[i], points[j], color, width, fade)
            obj = f"{name}/<object>"
            if times[j] > t0:
                m.SetProperty(obj, "visible", False, t0 + nudge)
            m.SetProperty(obj, "visible", True, times[j] + nudge)
            if fade:
                m.SetProperty(obj, "material.opacity", 1.0, times[j] + nudge)
                m.SetProperty(obj, "material.opacity", TRAIL_MIN_OPACITY, times[j] + TRAIL_FADE_S + nudge)

    def _add_segment(self, name, a, b, color, width, flat: bool) -> None:
        X, length = segment_pose(a, b)
        shape = Box(width * 2.0, 0.002, length + width) if flat else Cylinder(width, length + 1e-6)
        self.meshcat.SetObject(name, shape, color)
        self.meshcat.SetTransform(name, X)

    # ------------------------------------------------------------------ live
    def draw_live(self, t, base_point, ee_point, r_des_pose, now: float) -> None:
        """Extends the live trail and end-effector path (a segment every ~1 cm) and moves the
        r_d marker; trail segments older than TRAIL_FADE_S of wall time are dimmed once."""
        if self._live is None:
            self.meshcat.Delete(f"{self.path}/base_trail")
            self.meshcat.Delete(f"{self.path}/ee_path")
            self._live = {"base": (np.asarray(base_point), 0), "ee": (np.asarray(ee_point), 0), "ages": []}
        live = self._live
        spacing = max(0.01, 0.02 * self.scale)
        for key, point, path, color, width, flat in (
                ("base", base_point, "base_trail", BASE_TRAIL_COLOR, self._tube, True),
                ("ee", ee_point, "ee_path", EE_PATH_COLOR, 0.6 * self._tube, False)):
            if key == "base" and not self.base_trail:
                continue
            last, count = live[key]
            if np.linalg.norm(np.asarray(point) - last) >= spacing:
                self._add_segment(f"{self.path}/{path}/segment_{count}", last, point, color, width, flat)
                live[key] = (np.asarray(point), count + 1)
                if key == "base":
                    live["ages"].append((now, count))
        while live["ages"] and now - live["ages"][0][0] > TRAIL_FADE_S:
            _, k = live["ages"].pop(0)
            self.meshcat.SetProperty(f"{self.path}/base_trail/segment_{k}", "opacity", TRAIL_MIN_OPACITY)
        if r_des_pose is not None:
            self.meshcat.SetTransform(f"{self.path}/r_des", r_des_pose)


def _corners_of(points, tolerance: float = 1e-3) -> np.ndarray:
    """Indices where a sampled polyline leaves the straight line from the last kept point by more
    than `tolerance` (m), plus its ends: a straight reference is one tube, a curve a few dozen."""
    points = np.asarray(points, float)
    keep = [0]
    for k in range(1, len(points) - 1):
        a, b, c = points[keep[-1]], points[k], points[k + 1]
        ab, bc = b - a, c - b
        if np.linalg.norm(ab) < 1e-12:
            continue
        off = np.linalg.norm(np.cross(ab, bc)) / max(np.linalg.norm(ab), 1e-12)
        if off > tolerance:
            keep.append(k)
    if len(points) > 1:
        keep.append(len(points) - 1)
    return np.asarray(keep, int)

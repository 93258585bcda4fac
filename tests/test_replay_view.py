"""What replay.html and the live viewer show (issue 14, items 1 and 5): the camera framed on
the run, the paths, targets and trail, stand-ins for links drawn by nothing; checked in the
pixels of headless Chromium's rendering."""

import math
import os
import shutil
import subprocess
import warnings
from pathlib import Path

import numpy as np
import pytest
from conftest import has_example_robot_data
from pydrake.geometry import CalcObb, Mesh, Role
from pydrake.multibody.tree import SpatialInertia, UnitInertia

from drake_mm.cli.app import main
from drake_mm.viz.meshcat import start_meshcat
from drake_mm.model.robot import load_robot
from drake_mm.viz.overlays import ASSUMED_ASPECT, OVERLAY_PATH, VERTICAL_FOV_DEG, camera_pose, decimate, segment_pose, task_points
from drake_mm.viz.viewer import RobotView, StandInVisualNote, inertia_box

ROOT = Path(__file__).parents[1]
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
UNSHARE = shutil.which("unshare")


# ------------------------------------------------------------------ framing and geometry helpers

def _project(points, camera, target):
    """Pinhole projection (look-at, z up) written out independently: (x/depth, y/depth, depth)."""
    f = (target - camera) / np.linalg.norm(target - camera)
    r = np.cross(f, [0, 0, 1.0])
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    rel = points - camera
    depth = rel @ f
    return rel @ r / depth, rel @ u / depth, depth


@pytest.mark.parametrize("seed", range(5))
def test_camera_frames_every_point_tightly(seed):
    rng = np.random.default_rng(seed)
    points = rng.normal(size=(50, 3)) * [2.0, 0.5, 0.2] + [3.0, -1.0, 0.3]
    camera, target = camera_pose(points)
    x, y, depth = _project(points, camera, target)
    tan_v = math.tan(math.radians(VERTICAL_FOV_DEG) / 2)
    assert np.all(depth > 0)
    assert np.all(np.abs(y) <= tan_v) and np.all(np.abs(x) <= tan_v * ASSUMED_ASPECT)
    # Tight: some point reaches (nearly) the margin of the view, horizontally or vertically.
    assert max(np.max(np.abs(y)) / tan_v, np.max(np.abs(x)) / (tan_v * ASSUMED_ASPECT)) > 0.85
    assert camera[2] > target[2]   # from above the floor


def test_camera_looks_across_the_main_direction_of_motion():
    points = np.array([[0, 0, 0], [4.0, 4.0, 0], [2, 2, 0.5]])
    camera, target = camera_pose(points)
    np.testing.assert_allclose(target, [2, 2, 0.25])
    view = (target - camera)[:2]
    assert abs(view @ np.array([1, 1]) / np.linalg.norm(view)) < 1e-9   # perpendicular to the diagonal


def test_inertia_box_recovers_a_solid_box():
    size = np.array([0.3, 0.1, 0.05])
    M = SpatialInertia.MakeFromCentralInertia(2.0, [0.1, 0.2, 0.3], UnitInertia.SolidBox(*size) * 2.0)
    found, X = inertia_box(M)
    np.testing.assert_allclose(sorted(found), sorted(size), rtol=1e-9)
    np.testing.assert_allclose(X.translation(), [0.1, 0.2, 0.3])
    assert inertia_box(SpatialInertia.Zero()) is None


def test_segment_pose_spans_its_ends():
    a, b = np.array([0.1, 0.2, 0.3]), np.array([0.5, -0.1, 0.3])
    X, length = segment_pose(a, b)
    assert length == pytest.approx(0.5)
    np.testing.assert_allclose(X.translation() + X.rotation().col(2) * length / 2, b, atol=1e-12)
    assert abs(X.rotation().col(0)[2]) < 1e-12   # the width axis lies flat


def test_decimate_bounds_segments_and_keeps_the_ends():
    t = np.linspace(0, 10, 5001)
    points = np.column_stack([np.cos(t), np.sin(t), 0 * t]) * 20   # a long path: 200 m
    keep = decimate(points, t, max_segments=100)
    assert keep[0] == 0 and keep[-1] == len(t) - 1 and len(keep) <= 102
    assert task_points("planar_posture", [[1, 2, 3.0]], 0.25).tolist() == [[1, 2, 0.25]]
    assert task_points("pose", [[1, 2, 3, 0, 0, 0]], 9).tolist() == [[1, 2, 3]]


# ------------------------------------------------------------------ stand-ins and the overlays


def _no_visuals_description(tmp_path) -> Path:
    text = (ROOT / "models" / "paper_5dof.yaml").read_text()
    kept = [line for line in text.splitlines() if "shape:" not in line and "visuals:" not in line]
    path = tmp_path / "bare_5dof.yaml"
    path.write_text("\n".join(kept).replace("name: paper_5dof", "name: bare_5dof") + "\n")
    return path


def test_links_without_visuals_get_stand_ins_said_once(tmp_path):
    description = load_robot(str(_no_visuals_description(tmp_path))).description
    meshcat = start_meshcat(port=0, quiet=True)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        view = RobotView(description, meshcat, duration=1.0)
        RobotView(description, meshcat, duration=1.0)
    notes = [w for w in caught if issubclass(w.category, StandInVisualNote)]
    assert len(notes) == 1 and "bare_5dof.yaml" in str(notes[0].message)
    assert view.stand_ins == ["link_theta3", "link_theta4", "link_theta5"]
    inspector = view._scene_graph.model_inspector()
    assert inspector.num_geometries() >= 3
    # The paper robot draws every link itself: no stand-ins, no note.
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert RobotView(load_robot("paper_5dof").description, meshcat).stand_ins == []
    assert not [w for w in caught if issubclass(w.category, StandInVisualNote)]


def _paper_variant(tmp_path, name: str, edit) -> Path:
    """paper_5dof.yaml with its link lines edited by `edit(lines)`, saved as tmp_path/<name>.yaml."""
    lines = (ROOT / "models" / "paper_5dof.yaml").read_text().replace("name: paper_5dof", f"name: {name}").splitlines()
    path = tmp_path / f"{name}.yaml"
    path.write_text("\n".join(edit(lines)) + "\n")
    return path


def _drop_visuals(lines, joint):
    """The lines without the `visuals:` block of the link on `joint`."""
    out, skipping, in_link = [], False, False
    for line in lines:
        if line.startswith("  - joint:"):
            in_link, skipping = line.split()[2] == joint, False
        if in_link and line.strip() == "visuals:":
            skipping = True
            continue
        if skipping and line.startswith("      - {shape"):
            continue
        skipping = False
        out.append(line)
    return out


def test_a_massive_link_without_visuals_gets_a_stand_in_a_negligible_one_none(tmp_path):
    def edit(lines):
        lines = _drop_visuals(_drop_visuals(lines, "theta4"), "theta5")
        i = next(k for k, line in enumerate(lines) if line.startswith("  - joint: theta5"))
        lines[i + 1] = "    mass: 0.00001"   # a frame, 1e-6 of the robot's mass: nothing a user expects to see
        return lines
    view = RobotView(load_robot(str(_paper_variant(tmp_path, "thin_5dof", edit))).description,
                     start_meshcat(port=0, quiet=True), duration=1.0)
    assert view.stand_ins == ["link_theta4"]


def _box_diagonals(view):
    """{geometry name: its bounding box's diagonal (m)} and the diagonal around the robot's own geometry."""
    inspector = view._scene_graph.model_inspector()
    sizes, own = {}, []
    for gid in inspector.GetAllGeometryIds(Role.kIllustration):
        obb = CalcObb(inspector.GetShape(gid))
        if obb is None:
            continue
        sizes[inspector.GetName(gid)] = 2 * float(np.linalg.norm(obb.half_width()))
        if "_stand_in_" not in inspector.GetName(gid):
            X_WG = view._plant.GetBodyFromFrameId(inspector.GetFrameId(gid)).EvalPoseInWorld(view._plant_context) \
                @ inspector.GetPoseInFrame(gid) @ obb.pose()
            signs = np.array([[a, b, c] for a in (-1, 1) for b in (-1, 1) for c in (-1, 1)])
            own.append(X_WG.translation() + (signs * obb.half_width()) @ X_WG.rotation().matrix().T)
    own = np.vstack(own)
    return sizes, float(np.linalg.norm(own.max(axis=0) - own.min(axis=0)))


def test_a_stand_in_is_never_larger_than_the_robot(tmp_path):
    def edit(lines):   # the base draws nothing and has ten times the Pioneer's inertia box
        return [line.replace("box: [445, 393, 237]", "box: [4450, 3930, 2370]") for line in _drop_visuals(lines, "theta3")]
    view = RobotView(load_robot(str(_paper_variant(tmp_path, "huge_base_5dof", edit))).description,
                     start_meshcat(port=0, quiet=True), duration=1.0)
    assert view.stand_ins == ["link_theta3"]
    sizes, robot = _box_diagonals(view)
    assert 0.2 < robot < 0.5   # the two arm links
    (stand_in,) = [size for name, size in sizes.items() if "link_theta3_stand_in" in name]
    assert stand_in == pytest.approx(robot, rel=1e-6)   # shrunk from 6.4 m to the robot's extent


def _tiago_description():
    import sysconfig
    for root in {sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]}:
        if (Path(root) / "cmeel.prefix/share/example-robot-data/robots/tiago_description").is_dir():
            return load_robot("tiago").description
    pytest.skip("example-robot-data is not installed (pip install example-robot-data)")


def test_tiago_is_drawn_from_its_meshes_with_no_stand_ins():
    """Every TIAGo visual is an .stl (converted to .obj); its bodies without visuals are frames of
    negligible mass (base_footprint, xtion_*_frame, hand_safety_box) or welded to drawn ones."""
    description = _tiago_description()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        view = RobotView(description, start_meshcat(port=0, quiet=True), duration=0.2)
    assert view.stand_ins == [] and not [w for w in caught if issubclass(w.category, StandInVisualNote)]
    inspector = view._scene_graph.model_inspector()
    meshes = [inspector.GetShape(g) for g in inspector.GetAllGeometryIds(Role.kIllustration)
              if isinstance(inspector.GetShape(g), Mesh)]
    assert len(meshes) >= 40 and {Path(m.source().path()).suffix for m in meshes} == {".obj"}
    sizes, robot = _box_diagonals(view)
    assert 1.0 < robot < 2.0, robot   # 1.1 m tall on a 0.54 m base
    assert max(sizes.values()) <= robot


def test_record_draws_paths_targets_and_trail():
    from drake_mm.scenario.loading import load_scenario
    from drake_mm.sim.run import run_scenario
    meshcat = start_meshcat(port=0, quiet=True)
    run_scenario(load_scenario("paper_5dof", "{duration: 1.0}"), meshcat=meshcat)
    for part in ("reference/segment_0", "reference/goal", "r_des/point", "r_des/heading",
                 "ee_path/segment_0", "base_trail/segment_0", "base_trail/segment_5"):
        assert meshcat.HasPath(f"{OVERLAY_PATH}/{part}"), part


def test_live_view_draws_reference_and_trail():
    from drake_mm.scenario.loading import load_scenario
    from drake_mm.sim.simulator import prepare_simulator
    from drake_mm.station.closed_loop import build_closed_loop
    from drake_mm.viz.viewer import RobotView
    meshcat = start_meshcat(port=0, quiet=True)
    loop = build_closed_loop(load_scenario("paper_5dof", "{duration: 1.0}"))
    view = RobotView(loop.robot.description, meshcat, loop.scenario.duration, reference=loop.trajectory)
    simulator, monitor = prepare_simulator(loop, live=True, realtime_rate=1.0, view=view)
    simulator.Initialize()
    simulator.AdvanceTo(1.0)
    for part in ("reference/segment_0", "reference/goal", "r_des/point", "base_trail/segment_0",
                 "ee_path/segment_0"):
        assert meshcat.HasPath(f"{OVERLAY_PATH}/{part}"), part


# ------------------------------------------------------------------ item 5: a real browser


def _render(html: Path, shot: Path, budget_ms: int) -> np.ndarray:
    profile = shot.parent / f"profile_{shot.stem}"
    cmd = [UNSHARE, "-n", CHROMIUM, "--headless=new", "--no-sandbox", "--disable-gpu", "--use-gl=swiftshader",
           "--enable-unsafe-swiftshader", "--no-first-run", f"--user-data-dir={profile}",
           "--window-size=800,600", f"--virtual-time-budget={budget_ms}", f"--screenshot={shot}", html.as_uri()]
    result = subprocess.run(cmd, capture_output=True, text=True, timeout=90,
                            env={**os.environ, "HOME": str(shot.parent)})
    assert result.returncode == 0 and shot.exists(), result.stderr[-2000:]
    import matplotlib.image
    return matplotlib.image.imread(shot)[..., :3]


def _masks(image):
    r, g, b = image[..., 0], image[..., 1], image[..., 2]
    robot = (r > 0.3) & (r > 2.5 * g) & (r > 2.5 * b)                       # the red base
    trail = (b > 0.5) & (b > r + 0.25) & (b > g + 0.12)                       # the blue base trail
    path = (g > 0.45) & (g > b + 0.2) & (r > 0.3)                             # the end-effector path in its
    return robot, trail, path                                                 # green reference tube


@pytest.mark.skipif(CHROMIUM is None or UNSHARE is None, reason="needs chromium and unshare(1)")
def test_replay_frames_the_robot_and_draws_its_trail_in_chromium(tmp_path):
    out = tmp_path / "run"
    assert main(["simulate", "paper_5dof", "--scenario_text", "{duration: 4.0}", "--out", str(out),
                 "--no-meshcat"]) == 0
    html = out / "replay.html"
    assert html.stat().st_size < 4e6   # a few MB (a 10 s run: ~2.8 MB)
    end = _render(html, tmp_path / "end.png", 12000)        # the animation has finished: the last frame
    early = _render(html, tmp_path / "early.png", 1500)     # during its first seconds
    height, width = end.shape[:2]
    robot, trail, path = _masks(end)
    rows, cols = np.nonzero(robot)
    assert robot.sum() > 0.03 * robot.size, f"the robot covers {robot.mean():.1%} of the frame"
    box_w, box_h = (cols.max() - cols.min()) / width, (rows.max() - rows.min()) / height
    assert box_w > 0.15 and box_h > 0.15, (box_w, box_h)
    # Framed, not cropped: the robot is inside the frame with room around it.
    assert cols.min() > 5 and rows.min() > 25 and cols.max() < width - 5 and rows.max() < height - 5
    # The base trail runs from the start to the robot, well across the frame; the end-effector path too.
    trail_cols = np.nonzero(trail.any(axis=0))[0]
    assert trail.sum() > 300 and trail_cols.max() - trail_cols.min() > 0.15 * width, trail.sum()
    assert path.sum() > 300, path.sum()
    # The trail grows with the animation: shorter in its first seconds.
    assert _masks(early)[1].sum() < 0.8 * trail.sum()


def _tiago_masks(image):
    """(the robot's pixels: its white shells, black arm and orange base ring; the stand-ins' blue)
    below Meshcat's control bar (the top 25 rows)."""
    image = image[25:]
    r, g, b = image[..., 0], image[..., 1], image[..., 2]
    lo, hi = image.min(axis=2), image.max(axis=2)
    white, black = lo > 0.8, hi < 0.12
    orange = (r > 0.6) & (r > g + 0.2) & (g > b + 0.1)
    blue = (b > r + 0.2) & (b > g + 0.1)
    return white | black | orange, blue


@pytest.mark.skipif(CHROMIUM is None or UNSHARE is None, reason="needs chromium and unshare(1)")
def test_tiago_replay_shows_its_meshes_in_chromium(tmp_path):
    _tiago_description()
    out = tmp_path / "run"
    assert main(["simulate", "tiago", "--scenario_text", "{duration: 0.2}", "--out", str(out), "--no-meshcat"]) == 0
    # ~100k triangles in software WebGL: a short virtual time (the run is 0.2 s) keeps it to seconds.
    image = _render(out / "replay.html", tmp_path / "tiago.png", 500)
    robot, blue = _tiago_masks(image)
    height, width = robot.shape
    rows, cols = np.nonzero(robot)
    # Before .stl was drawn: two blue 2.45 m stand-in cubes filled the frame and no robot part showed.
    assert blue.mean() < 0.01, f"stand-in blue covers {blue.mean():.1%} of the frame"
    assert 0.08 < robot.mean() < 0.6, f"the robot covers {robot.mean():.1%} of the frame"
    # Framed on the robot, whole: a good part of the frame tall, inside it with room around.
    assert (rows.max() - rows.min()) / height > 0.4 and (cols.max() - cols.min()) / width > 0.2
    assert cols.min() > 5 and rows.min() > 5 and cols.max() < width - 5 and rows.max() < height - 5


def test_a_run_that_turns_non_finite_is_replayed_up_to_there():
    from drake_mm.scenario.loading import load_scenario
    from drake_mm.sim.run import run_scenario
    result = run_scenario(load_scenario("paper_5dof", "{duration: 0.5}"))
    log = {k: v.copy() for k, v in result.log.items()}
    log["q"][-3:] = np.nan   # as a diverging run's last rows
    meshcat = start_meshcat(port=0, quiet=True)
    view = RobotView(load_robot("paper_5dof").description, meshcat, duration=0.5)
    view.record(log)
    assert meshcat.HasPath(f"{OVERLAY_PATH}/base_trail/segment_0")
    camera, target = camera_pose(np.array([[np.nan, 0, 0], [1.0, 1.0, 0.0], [0.0, 0.0, 0.5]]))
    assert np.all(np.isfinite(camera)) and np.all(np.isfinite(target))


def _pr2_masks(image):
    """The PR2's pixels below Meshcat's control bar: its white shells and its blue and red parts
    (the green ones are left out: the reference tubes and goals are green too)."""
    image = image[25:]
    r, g, b = image[..., 0], image[..., 1], image[..., 2]
    white = image.min(axis=2) > 0.75
    blue = (b > r + 0.3) & (b > g + 0.3)
    red = (r > g + 0.3) & (r > b + 0.3)
    return white | blue | red


@pytest.mark.skipif(CHROMIUM is None or UNSHARE is None, reason="needs chromium and unshare(1)")
def test_pr2_two_hand_replay_shows_its_meshes_in_chromium(tmp_path):
    """Every PR2 visual is an .stl: undrawn (Meshcat skips .stl), the frame would show the goals only."""
    if not has_example_robot_data("pr2_description"):
        pytest.skip("example-robot-data is not installed (pip install example-robot-data)")
    out = tmp_path / "run"
    assert main(["simulate", "pr2_two_hands", "--scenario_text", "{duration: 0.2}", "--out", str(out),
                 "--no-meshcat", "-q"]) == 0
    robot = _pr2_masks(_render(out / "replay.html", tmp_path / "pr2.png", 500))
    height, width = robot.shape
    rows, cols = np.nonzero(robot)
    assert 0.08 < robot.mean() < 0.6, f"the robot covers {robot.mean():.1%} of the frame"
    assert (rows.max() - rows.min()) / height > 0.4 and (cols.max() - cols.min()) / width > 0.2
    assert cols.min() > 5 and rows.min() > 5 and cols.max() < width - 5 and rows.max() < height - 5

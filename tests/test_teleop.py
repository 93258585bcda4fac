"""`drake-mm teleop`: the task-space target from Meshcat sliders, headless on a localhost Meshcat."""

import json
import numpy as np
import pytest

from drake_mm.cli import app as cli
from drake_mm.viz.meshcat import start_meshcat
from drake_mm.cli.teleop import gamepad_target, STOP_BUTTON, Teleop, TeleopReference, load_teleop_scenario


@pytest.fixture(scope="module")
def meshcat():
    return start_meshcat(host="localhost", port=0, quiet=True)


def _clear(meshcat):
    meshcat.DeleteAddedControls()


def test_sliders_move_the_end_effector_to_the_target(meshcat):
    _clear(meshcat)
    teleop = Teleop(load_teleop_scenario("paper_5dof", "{formulation: reduced}"), meshcat)
    loop = teleop.loop
    r0 = loop.robot.task_pose(loop.q0)
    assert teleop.slider_names == ["target x_e [m]", "target y_e [m]", "target psi_e [rad]"]
    assert np.allclose([meshcat.GetSliderValue(n) for n in teleop.slider_names], r0, atol=1e-3)
    goal = r0 + np.array([0.1, -0.08, 0.25])
    for name, value in zip(teleop.slider_names, goal):
        meshcat.SetSliderValue(name, float(value))
    result = teleop.run(duration=3.0, realtime_rate=0.0)
    assert result.status == "ok" and result.sim_time == pytest.approx(3.0)
    assert np.allclose(result.target, goal, atol=1e-3)   # the slider step rounds to 1e-4
    t, r = result.log["t"], result.log["r"]
    error = np.linalg.norm(r - result.target, axis=1)
    assert error[0] > 0.2
    at = lambda s: error[np.searchsorted(t, s)]   # noqa: E731
    assert at(0.5) < error[0] and at(1.0) < at(0.5) and at(2.0) < at(1.0)   # decreasing
    assert error[-1] < 2e-3
    # r_d is the filtered target: smooth, starting at r0 and at rest
    assert np.allclose(result.log["r_des"][0], r0)


def test_a_slider_moved_while_running_in_real_time(meshcat):
    """Paced at real time (1.0): the run takes its duration in wall time, and follows a slider set mid-run."""
    _clear(meshcat)
    teleop = Teleop(load_teleop_scenario("paper_5dof", "{formulation: reduced}"), meshcat)
    name = teleop.slider_names[0]
    x0 = meshcat.GetSliderValue(name)

    def move_slider(t):   # Meshcat is used from its own thread only: between simulation chunks
        if t >= 0.3:
            meshcat.SetSliderValue(name, x0 + 0.05)
    result = teleop.run(duration=1.5, realtime_rate=1.0, chunk=0.1, callback=move_slider)
    assert result.status == "ok"
    assert result.wall_time >= 1.3   # paced (it computes ~10× faster than real time)
    assert result.target[0] == pytest.approx(x0 + 0.05, abs=1e-3)
    t, r = result.log["t"], result.log["r"]
    assert abs(r[np.searchsorted(t, 0.25), 0] - x0) < 1e-3   # not moved before the slider was
    assert r[-1, 0] - x0 > 0.03                               # moved most of the way by 1.5 s


def test_an_endless_run_stops_cleanly(meshcat):
    """duration None runs until stopped (Ctrl-C, the Meshcat button or, here, the callback)."""
    _clear(meshcat)
    teleop = Teleop(load_teleop_scenario("paper_5dof", "{formulation: reduced}"), meshcat)
    assert STOP_BUTTON in meshcat.GetButtonNames()
    result = teleop.run(duration=None, realtime_rate=0.0, callback=lambda t: t < 0.5)
    assert result.status == "stopped" and result.sim_time == pytest.approx(0.5, abs=0.11)


def test_unfiltered_reference_is_the_target(meshcat):
    """filter_omega 0: r_d is the slider target itself from the first update on (t = 0), at rest."""
    _clear(meshcat)
    teleop = Teleop(load_teleop_scenario("paper_5dof", "{formulation: reduced}"), meshcat, filter_omega=0.0)
    assert isinstance(teleop.reference, TeleopReference)
    name = teleop.slider_names[1]
    y0 = meshcat.GetSliderValue(name)
    meshcat.SetSliderValue(name, y0 + 0.02)
    result = teleop.run(duration=0.1, realtime_rate=0.0)
    assert result.target[1] == pytest.approx(y0 + 0.02, abs=1e-4)   # the slider step rounds to 1e-4
    t, r_des = result.log["t"], result.log["r_des"]
    assert len(t) > 2
    np.testing.assert_allclose(r_des[t > 0], np.tile(result.target, (np.count_nonzero(t > 0), 1)), atol=1e-12)
    np.testing.assert_array_equal(result.log["rdot_des"], 0.0)   # a step, not a filtered ramp


def test_cli_teleop_runs_headless_and_exits(meshcat, capsys):
    _clear(meshcat)
    code = cli.main(["teleop", "paper_5dof", "--duration", "0.3", "--realtime-rate", "0",
                     "--meshcat-port", "0", "--scenario_text", "{formulation: reduced}"])
    out, err = capsys.readouterr()
    assert code == 0
    assert "http://localhost:" in err
    summary = json.loads(out)
    assert summary["status"] == "ok" and summary["final_target_error_norm"] < 2e-3   # sliders untouched


def test_gamepad_sticks_move_the_target():
    """The gamepad mapping as a function (a real gamepad cannot be attached headless)."""
    r0, lo, hi = [0.2, 0.1, 0.5], [-1.0] * 3, [1.0] * 3
    axes = [1.0, -1.0, 0.05, 0.0]   # left stick right and up; right stick inside the dead zone
    step = 0.3 / 50.0               # GAMEPAD_SPEED at full stick, one 50 Hz update period
    target = gamepad_target(r0, axes, [0.0], r0, 1 / 50.0, lo, hi)
    assert np.allclose(target, [0.2 + step, 0.1 + step, 0.5])
    assert np.allclose(gamepad_target(target, axes, [1.0], r0, 1 / 50.0, lo, hi), r0)   # button 0: reset
    assert np.allclose(gamepad_target([0.99, 0, 0], axes, [0.0], r0, 1.0, lo, hi), [1.0, 0.3, 0])  # clipped


@pytest.mark.parametrize("target", ["models/paper_5dof.yaml", "diagrams/paper_5dof.yaml", "paper_5dof_urdf_arm"])
def test_cli_teleop_takes_robot_and_scenario_files(meshcat, capsys, target):
    """A robot description file or a scenario file, as `simulate` takes (paths from the repo root)."""
    from drake_mm.io.resources import data_dir
    folder, _, name = target.partition("/")
    path = str(data_dir(folder) / name) if name else target
    _clear(meshcat)
    code = cli.main(["teleop", path, "--duration", "0.3", "--realtime-rate", "0", "--meshcat-port", "0",
                     "--scenario_text", "{formulation: reduced}"])
    out, err = capsys.readouterr()
    assert code == 0, err
    assert json.loads(out)["status"] == "ok"


def test_teleop_of_a_pose_robot_file_has_six_sliders_and_gains(meshcat):
    from drake_mm.io.resources import models_dir
    _clear(meshcat)
    scenario = load_teleop_scenario(str(models_dir() / "puma560_omni.yaml"))
    assert scenario.controller.K0 == [16.0] * 6 and scenario.controller.K1 == [8.0] * 6
    teleop = Teleop(scenario, meshcat)
    assert len(teleop.slider_names) == 6 and teleop.slider_names[3] == "target roll_e [rad]"


def test_teleop_target_kinds_and_errors(tmp_path, capsys):
    from drake_mm.io.resources import diagrams_dir, models_dir
    from drake_mm.scenario.loading import target_kind as teleop_target_kind
    assert teleop_target_kind("paper_5dof") == "scenario"            # a bundled scenario of that name first
    assert teleop_target_kind("paper_5dof_urdf_arm") == "robot"
    assert teleop_target_kind(str(models_dir() / "car_like_6dof.yaml")) == "robot"
    assert teleop_target_kind(str(diagrams_dir() / "car_like_6dof.yaml")) == "scenario"
    for bad in (str(tmp_path / "missing.yaml"), "no_such_robot"):
        assert cli.main(["teleop", bad, "--duration", "0.1"]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and bad in err


def test_the_projection_formulation_runs_with_the_filter_state_in_the_diagram(meshcat):
    """The diagram's state holds the reference filter's (r_d, ṙ_d) after the plant's (q, q̇): the
    monitor's constraint check reads the plant's own state (it once took the whole vector)."""
    _clear(meshcat)
    teleop = Teleop(load_teleop_scenario("paper_5dof", "{formulation: projection}"), meshcat)
    result = teleop.run(duration=0.3, realtime_rate=0.0)
    assert result.status == "ok" and result.sim_time == pytest.approx(0.3)
    assert np.max(np.abs(result.log["constraint_residual"])) < 1e-6


def test_a_singular_target_fails_the_run_and_a_bug_is_raised(meshcat):
    _clear(meshcat)
    # A plain pseudo-inverse towards a lateral target drives B singular: the integrator gives up.
    text = "{controller: {null_space: {objective: none}, damped_least_squares: {threshold: 0.0}}}"
    teleop = Teleop(load_teleop_scenario("paper_5dof", text), meshcat)
    for name, value in zip(teleop.slider_names, [0.248, 0.676, 0.9]):
        meshcat.SetSliderValue(name, value)
    result = teleop.run(duration=10.0, realtime_rate=0.0)
    assert result.status == "failed" and "step" in result.reason and 0 < result.sim_time < 10.0
    _clear(meshcat)
    teleop = Teleop(load_teleop_scenario("paper_5dof", "{formulation: reduced}"), meshcat)
    with pytest.raises(TypeError):   # not a "failed" run: a bug in the code the loop calls
        teleop.run(duration=1.0, realtime_rate=0.0, callback=lambda t: t + None)

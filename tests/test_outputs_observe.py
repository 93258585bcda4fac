"""Outputs observe the run, never shape it: replay, live viewer and log_period leave the
steps, the evaluations and every logged number unchanged (issue 10, item 1), and the peak
error between steps. The projection formulation's drift correction: test_physics_in_diagram.py."""

import io
import json
import math
import zipfile

import numpy as np
import pytest

from drake_mm.cli.app import main
from drake_mm.viz.meshcat import start_meshcat
from drake_mm.sim.log import peak_error_norm, sample_times
from drake_mm.scenario.loading import bundled_scenario_names, load_scenario
from drake_mm.sim.run import run_scenario
from drake_mm.viz.viewer import MAX_REPLAY_FRAMES, RobotView

def _has_example_robot_data() -> bool:
    import site
    from pathlib import Path
    return any((Path(p) / "cmeel.prefix/share/example-robot-data/robots/tiago_description").is_dir()
               for p in site.getsitepackages())


# Every bundled scenario (tiago reads its URDF from example-robot-data, the stock_arms extra).
SCENARIOS = [name for name in bundled_scenario_names() if name != "tiago" or _has_example_robot_data()]


def _run_cli(out, scenario, text, *flags):
    code = main(["simulate", scenario, "--scenario_text", text, "--out", str(out), *flags])
    summary = json.loads((out / "summary.json").read_text())
    return code, summary, (out / "log.npz").read_bytes()


def _arrays(npz_bytes):
    with np.load(io.BytesIO(npz_bytes)) as f:
        return {k: f[k] for k in f.files}


@pytest.mark.parametrize("scenario,text", [(name, "{duration: 0.4}") for name in SCENARIOS]
                         + [("paper_5dof", "{duration: 0.2, formulation: contact}")])
def test_replay_and_live_viewer_leave_the_log_identical(tmp_path, scenario, text):
    _, plain, plain_log = _run_cli(tmp_path / "plain", scenario, text, "--no-replay")
    _, replay, replay_log = _run_cli(tmp_path / "replay", scenario, text)
    _, live, live_log = _run_cli(tmp_path / "live", scenario, text, "--live", "--realtime-rate", "0",
                                 "--meshcat-port", "0")
    assert (tmp_path / "replay" / "replay.html").stat().st_size > 10000
    assert not (tmp_path / "plain" / "replay.html").exists()
    for other in (replay, live):
        for key in ("steps", "derivative_evaluations", "final_task_error_norm", "peak_task_error_norm",
                    "max_constraint_residual", "status"):
            assert other[key] == plain[key], key
    assert _arrays(replay_log).keys() == _arrays(plain_log).keys()
    for k, v in _arrays(plain_log).items():
        nan_ok = v.dtype.kind == "f"   # (the name columns are strings)
        assert np.array_equal(_arrays(replay_log)[k], v, equal_nan=nan_ok), k
        assert np.array_equal(_arrays(live_log)[k], v, equal_nan=nan_ok), k


def test_explicit_euler_run_is_the_same_with_a_replay(tmp_path):
    # Fixed steps: a periodic viewer event used to cut them (one run ok, the other failed).
    text = "{duration: 0.5, simulator_config: {integration_scheme: explicit_euler, max_step_size: 0.003, " \
           "use_error_control: false}}"
    _, plain, plain_log = _run_cli(tmp_path / "a", "paper_5dof", text, "--no-replay")
    _, replay, replay_log = _run_cli(tmp_path / "b", "paper_5dof", text)
    assert plain["status"] == replay["status"] and plain["steps"] == replay["steps"]
    assert plain_log == replay_log


def test_log_period_resamples_without_changing_the_run():
    per_step = run_scenario(load_scenario("paper_5dof", "{duration: 2.0}"))
    sampled = run_scenario(load_scenario("paper_5dof", "{duration: 2.0, log_period: 0.05}"))
    for key in ("steps", "derivative_evaluations", "final_task_error_norm", "peak_task_error_norm",
                "max_constraint_residual"):
        assert sampled.summary[key] == per_step.summary[key], key
    t = sampled.log["t"]
    np.testing.assert_allclose(t, np.arange(41) * 0.05, atol=1e-12)
    assert sampled.summary["log_samples"] == 41 and per_step.summary["log_samples"] == per_step.summary["steps"] + 1
    # The resampled q lies on the per-step trajectory (cubic Hermite with the exact q̇ at the steps).
    ref = per_step.log
    for k in range(ref["q"].shape[1]):
        np.testing.assert_allclose(sampled.log["q"][:, k], np.interp(t, ref["t"], ref["q"][:, k]), atol=2e-4)
    np.testing.assert_allclose(sampled.log["q"][-1], ref["q"][-1], rtol=0, atol=1e-15)
    # r_d is exact at the samples, and r, the error follow from the resampled q.
    assert np.max(np.abs(sampled.log["task_error"] - (sampled.log["r_des"] - sampled.log["r"]))) < 1e-12


def test_sample_times_keep_the_end():
    np.testing.assert_allclose(sample_times(0.0, 1.0, 0.25), [0, 0.25, 0.5, 0.75, 1.0])
    np.testing.assert_allclose(sample_times(0.0, 1.1, 0.5), [0, 0.5, 1.0, 1.1])
    np.testing.assert_allclose(sample_times(2.0, 3.0, 0.5), [2.0, 2.5, 3.0])


def test_replay_frames_are_bounded_for_long_runs():
    from drake_mm.model.robot import load_robot
    meshcat = start_meshcat(port=0, quiet=True)
    view = RobotView(load_robot("paper_5dof").description, meshcat, duration=600.0)
    frames = view._frame_times(np.array([0.0, 600.0]))
    assert len(frames) <= MAX_REPLAY_FRAMES + 1 and frames[-1] == pytest.approx(600.0)
    short = RobotView(load_robot("paper_5dof").description, meshcat, duration=10.0)
    assert short.frame_rate == 30.0


# ------------------------------------------------------------------ peak error between steps

def test_peak_error_is_found_between_steps():
    """The line's error is e(t) = ė0 t e^{−4t} (K0 = 16, K1 = 8) up to its end: peak |ė0|/(4e)."""
    result = run_scenario(load_scenario("paper_5dof", "{formulation: reduced}"))
    log = result.log
    start, goal = log["r_des"][0], np.array([1.2, 0.6, 1.2])
    analytic = np.linalg.norm((goal - start) / 5.0) / (4 * math.e)
    assert abs(result.summary["peak_task_error_norm"] - analytic) < 2e-6
    # Every 20th step of an accurate run (runge_kutta3 @ 1e-6: long steps on an exact trajectory):
    # its samples miss the peak; the Hermite refinement between them finds it.
    from drake_mm.model.robot import load_robot
    log = run_scenario(load_scenario("paper_5dof", "{formulation: reduced, simulator_config: "
                                                   "{integration_scheme: runge_kutta3, accuracy: 1e-6}}")).log
    before_end = log["t"] < 4.9   # (no step straddles the line's end, where ė jumps)
    sparse = {k: v[before_end][::20] for k, v in log.items()}
    at_steps = np.max(np.linalg.norm(sparse["task_error"], axis=1))
    refined = peak_error_norm(load_robot("paper_5dof"), sparse)
    assert abs(at_steps - analytic) > 2e-5 and abs(refined - analytic) < 0.1 * abs(at_steps - analytic)


def test_npz_is_a_zip_of_named_arrays(tmp_path):
    _, _, data = _run_cli(tmp_path / "z", "paper_5dof", "{duration: 0.1}", "--no-replay")
    names = zipfile.ZipFile(io.BytesIO(data)).namelist()
    assert "rdot_des.npy" in names and "constraint_residual.npy" in names

"""Runs that go wrong still deliver; actuator limits saturate cleanly; Ctrl-C is a clean stop."""

import json
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from drake_mm.description.paths import bundled_robot_path
from drake_mm.scenario.loading import load_scenario
from drake_mm.sim.run import run_scenario


def test_integrator_failure_keeps_everything_up_to_the_failure(singular_lateral_run):
    # A plain pseudo-inverse on a lateral goal drives B singular (test_closed_loop explains).
    result, out = singular_lateral_run, singular_lateral_run.out_dir
    s = result.summary
    assert s["status"] == "failed" and "step" in s["reason"]
    assert 0 < s["failure_time_s"] < 10 and s["sim_time_s"] == s["failure_time_s"]
    log = np.load(out / "log.npz")
    assert len(log["t"]) > 10 and log["t"][-1] <= s["failure_time_s"]
    assert np.all(np.isfinite(log["q"])) and np.all(np.isfinite(log["tau"]))
    assert json.loads((out / "summary.json").read_text())["status"] == "failed"
    assert (out / "posture_error.png").stat().st_size > 1000


def test_non_finite_actuation_stops_the_run_with_a_reason(tmp_path):
    result = run_scenario(load_scenario("paper_5dof", "{initial_velocities: [1e200, 1e200, 0, 0]}"), tmp_path)
    s = result.summary
    assert s["status"] == "failed"
    assert "non-finite" in s["reason"]
    assert s["failure_time_s"] == 0.0
    # summary.json stays valid JSON (no NaN literals).
    json.loads((tmp_path / "summary.json").read_text(), parse_constant=lambda c: pytest.fail(f"JSON has {c}"))


def test_ctrl_c_interrupts_cleanly(tmp_path):
    out = tmp_path / "interrupted"
    proc = subprocess.Popen([sys.executable, "-m", "drake_mm.cli", "simulate", "paper_5dof", "--scenario_text",
                             "{duration: 100000.0}", "--out", str(out), "--no-meshcat", "--no-replay"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    # The CLI locks the output directory before it builds the diagram: wait for it (imports take seconds
    # on a busy machine), then let the run simulate for a while.
    deadline = time.monotonic() + 120.0
    while not out.exists() and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.1)
    time.sleep(4.0)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 1, stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted" and "Ctrl-C" in summary["reason"]
    assert 0 < summary["sim_time_s"] < 100000   # long enough not to finish first (~300 s of it per s)
    log = np.load(out / "log.npz")
    assert len(log["t"]) > 1 and log["t"][-1] <= summary["sim_time_s"]
    assert "Traceback" not in stderr


@pytest.fixture
def limited_robot(tmp_path):
    path = tmp_path / "limited.yaml"
    path.write_text(bundled_robot_path("paper_5dof").read_text()
                    + "\nactuators:\n  torque_limits: [6.0, 0.6, 0.05, 0.02]\n"
                      "  velocity_limits: [0.25, 0.8, 1.0, 1.0]\n")
    return path


def test_actuator_limits_saturate_without_nan(limited_robot, paper_run):
    result = run_scenario(load_scenario("paper_5dof", f"{{robot: {limited_robot}}}"))
    s, log = result.summary, result.log
    assert s["status"] == "ok", s["reason"]
    assert np.all(np.isfinite(log["tau"])) and np.all(np.isfinite(log["q"]))
    assert np.all(np.abs(log["tau"]) <= np.array([6.0, 0.6, 0.05, 0.02]) + 1e-12)
    assert 0.05 < s["saturation_time_s"] < s["sim_time_s"]
    # The velocity damper keeps η within its limits (up to the damper's overshoot of one step).
    assert np.all(np.abs(log["eta"]) <= np.array([0.25, 0.8, 1.0, 1.0]) * 1.01)
    # Limits make the line harder to follow, but the error still converges once the line ends.
    assert s["peak_task_error_norm"] > paper_run.summary["peak_task_error_norm"]
    assert s["final_task_error_norm"] < 1e-3


def test_saturation_time_is_measured_against_the_robots_limits(tmp_path):
    """No limits: 0 s. Limits above anything the run asks for: still 0 s. A torque limit at half
    the unlimited run's peak: the time the log's τ spends on it, which must be positive; so a
    report that skipped the measurement, or a run that lost the robot's limits, fails here."""
    scenario = "{duration: 1.0}"
    unlimited = run_scenario(load_scenario("paper_5dof", scenario))
    assert unlimited.summary["saturation_time_s"] == 0.0
    peak_tau = np.max(np.abs(unlimited.log["tau"]), axis=0)
    peak_eta = np.max(np.abs(unlimited.log["eta"]), axis=0)

    def limited_run(name, torque_limits, velocity_limits):
        path = tmp_path / f"{name}.yaml"
        path.write_text(bundled_robot_path("paper_5dof").read_text()
                        + f"\nactuators:\n  torque_limits: {list(map(float, torque_limits))}\n"
                          f"  velocity_limits: {list(map(float, velocity_limits))}\n")
        return run_scenario(load_scenario("paper_5dof", f"{{robot: {path}, duration: 1.0}}"))

    loose = limited_run("loose", 10 * peak_tau + 1.0, 10 * peak_eta + 1.0)
    assert loose.summary["saturation_time_s"] == 0.0
    np.testing.assert_allclose(loose.log["tau"], unlimited.log["tau"], atol=1e-9)   # limits far away change nothing

    torque_limits = np.concatenate([[0.5 * peak_tau[0]], 10 * peak_tau[1:] + 1.0])
    tight = limited_run("tight", torque_limits, 10 * peak_eta + 1.0)
    t, tau = tight.log["t"], tight.log["tau"]
    assert np.max(np.abs(tau[:, 0])) == pytest.approx(torque_limits[0], rel=1e-9)   # clipped at the limit
    on_limit = np.abs(tau[:-1, 0]) >= torque_limits[0] * (1 - 1e-6)
    expected = float(np.sum(np.diff(t)[on_limit]))
    assert expected > 0.05
    assert tight.summary["saturation_time_s"] == pytest.approx(expected)
    assert tight.summary["torque_saturation_time_s"] == pytest.approx(expected)

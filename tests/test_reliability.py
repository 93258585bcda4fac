"""Runs that go wrong still deliver; actuator limits saturate cleanly; Ctrl-C is a clean stop."""

import json
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from drake_mm.description import bundled_robot_path
from drake_mm.scenario import load_scenario
from drake_mm.simulate import run_scenario


def test_integrator_failure_keeps_everything_up_to_the_failure(tmp_path):
    # A plain pseudo-inverse on a lateral goal drives B singular (test_closed_loop explains).
    text = ("{reference: {goal: [0.248, 0.676, 0.9]}, controller: {null_space: {objective: none}, "
            "damped_least_squares: {threshold: 0.0}}}")
    result = run_scenario(load_scenario("paper_5dof", text), tmp_path)
    s = result.summary
    assert s["status"] == "failed" and "step" in s["reason"]
    assert 0 < s["failure_time_s"] < 10 and s["sim_time_s"] == s["failure_time_s"]
    log = np.load(tmp_path / "log.npz")
    assert len(log["t"]) > 10 and log["t"][-1] <= s["failure_time_s"]
    assert np.all(np.isfinite(log["q"])) and np.all(np.isfinite(log["tau"]))
    assert json.loads((tmp_path / "summary.json").read_text())["status"] == "failed"
    assert (tmp_path / "posture_error.png").stat().st_size > 1000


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
    time.sleep(6.0)   # imports, building, then some simulated time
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


def test_actuator_limits_saturate_without_nan(limited_robot):
    result = run_scenario(load_scenario("paper_5dof", f"{{robot: {limited_robot}}}"))
    s, log = result.summary, result.log
    assert s["status"] == "ok", s["reason"]
    assert np.all(np.isfinite(log["tau"])) and np.all(np.isfinite(log["q"]))
    assert np.all(np.abs(log["tau"]) <= np.array([6.0, 0.6, 0.05, 0.02]) + 1e-12)
    assert 0.05 < s["saturation_time_s"] < s["sim_time_s"]
    # The velocity damper keeps η within its limits (up to the damper's overshoot of one step).
    assert np.all(np.abs(log["eta"]) <= np.array([0.25, 0.8, 1.0, 1.0]) * 1.01)
    # Limits make the line harder to follow, but the error still converges once the line ends.
    unlimited = run_scenario(load_scenario("paper_5dof"))
    assert s["peak_task_error_norm"] > unlimited.summary["peak_task_error_norm"]
    assert s["final_task_error_norm"] < 1e-3


def test_unlimited_robot_reports_no_saturation():
    assert run_scenario(load_scenario("paper_5dof", "{duration: 1.0}")).summary["saturation_time_s"] == 0.0

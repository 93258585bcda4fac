"""Limits are reported honestly, a failed run has no final error, and
teleop's numeric options are checked."""

import json
import signal

import numpy as np
import pytest

from drake_mm.cli.app import main
from drake_mm.description.paths import bundled_robot_path
from drake_mm.scenario.loading import load_scenario
from drake_mm.sim.actuator_limits import VELOCITY_LIMIT_TOLERANCE
from drake_mm.sim.run import run_scenario


def _robot(tmp_path, actuators):
    path = tmp_path / "limited.yaml"
    path.write_text(bundled_robot_path("paper_5dof").read_text() + f"\nactuators:\n{actuators}")
    return path


def test_eta_beyond_its_velocity_limit_is_reported_as_limit_exceeded(tmp_path):
    robot = _robot(tmp_path, "  torque_limits: [1.0, 0.6, 0.05, 0.02]\n  velocity_limits: [0.1, 0.8, 1.0, 1.0]\n")
    result = run_scenario(load_scenario("paper_5dof", f"{{robot: {robot}, duration: 3.0}}"), tmp_path / "out")
    s, log = result.summary, result.log
    # The independent check: the log itself.
    ratio = np.max(np.abs(log["eta"]) / np.array([0.1, 0.8, 1.0, 1.0]), axis=0)
    worst = int(np.argmax(ratio))
    assert ratio[worst] > 1 + VELOCITY_LIMIT_TOLERANCE
    assert s["status"] == "limit_exceeded" and f"eta[{worst}]" in s["reason"]
    assert s["peak_velocity_limit_ratio"] == pytest.approx(ratio[worst])
    assert 0 < s["velocity_limit_exceeded_time_s"] < s["sim_time_s"]
    assert s["final_task_error_norm"] is not None   # the run did finish
    # drake-mm's exit status for it (in this process: tests/test_cli_simulate.py starts the command itself)
    assert main(["simulate", "paper_5dof", "--scenario_text", f"{{robot: {robot}, duration: 3.0}}", "--out",
                 str(tmp_path / "cli"), "--no-meshcat", "--no-replay"]) == 1


def test_velocity_limiting_counts_as_saturation(tmp_path):
    robot = _robot(tmp_path, "  velocity_limits: [0.25, 0.8, 1.0, 1.0]\n")   # no torque limits at all
    result = run_scenario(load_scenario("paper_5dof", f"{{robot: {robot}, duration: 3.0}}"))
    s, log = result.summary, result.log
    at_limit = np.any(np.abs(log["eta"]) >= 0.99 * np.array([0.25, 0.8, 1.0, 1.0]), axis=1)[:-1]
    expected = float(np.sum(np.diff(log["t"])[at_limit]))
    assert s["status"] == "ok" and expected > 0.1
    assert s["saturation_time_s"] == pytest.approx(expected) and s["torque_saturation_time_s"] == 0.0


def test_a_failed_run_reports_no_final_error(tmp_path):
    result = run_scenario(load_scenario("paper_5dof", "{initial_velocities: [1e200, 1e200, 0, 0]}"), tmp_path)
    s = result.summary
    assert s["status"] == "failed" and s["failure_time_s"] < 0.01
    assert s["final_task_error_norm"] is None and s["final_task_error"] is None
    on_disk = json.loads((tmp_path / "summary.json").read_text())
    assert on_disk["final_task_error_norm"] is None and "last_task_error_norm" in on_disk


@pytest.mark.parametrize("option, value", [("--duration", "-1"), ("--duration", "nan"), ("--duration", "0"),
                                           ("--filter-omega", "nan"), ("--filter-omega", "-2"),
                                           ("--realtime-rate", "inf")])
def test_teleop_numeric_options_are_checked(option, value, capsys):
    # In this process (an interpreter per case cost more than the check); tests/test_cli_simulate.py runs a
    # one-line error in a fresh `python -m drake_mm.cli`. An option let through starts a run until Ctrl-C:
    # the alarm is that Ctrl-C, so the test fails (not 2) instead of hanging, as the subprocess's timeout did.
    def ctrl_c(signum, frame):
        raise KeyboardInterrupt
    before = signal.signal(signal.SIGALRM, ctrl_c)
    signal.alarm(60)
    try:
        code = main(["teleop", "paper_5dof", option, value])
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, before)
    out, err = capsys.readouterr()
    assert code == 2 and err.count("\n") == 1, err
    assert option in err and "expected" in err and out == ""

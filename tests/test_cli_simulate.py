"""`drake-mm simulate`: the files it writes, its exit codes, its one-line errors."""

import json
import subprocess
import sys

import numpy as np

from drake_mm.cli.app import main


def test_simulate_writes_all_four_files(tmp_path):
    out = tmp_path / "run"
    code = main(["simulate", "paper_5dof", "--scenario_text", "{duration: 0.5}", "--out", str(out), "--no-meshcat"])
    # (a positive log_period samples on a grid instead; see test_logging_period)
    assert code == 0
    summary = json.loads((out / "summary.json").read_text())
    for key in ("status", "final_task_error", "final_task_error_norm", "max_constraint_residual", "sim_time_s",
                "wall_time_s", "realtime_factor", "steps", "derivative_evaluations"):
        assert key in summary, key
    assert summary["status"] == "ok" and summary["sim_time_s"] == 0.5 and len(summary["final_task_error"]) == 3
    assert summary["steps"] > 0 and summary["derivative_evaluations"] >= summary["steps"]
    log = np.load(out / "log.npz")
    for key, width in (("q", 5), ("v", 5), ("eta", 4), ("r", 3), ("r_des", 3), ("tau", 4), ("constraint_residual", 1)):
        assert log[key].shape == (len(log["t"]), width), key
    assert log["wheel_speeds"].shape == log["wheel_torques"].shape == (len(log["t"]), 2)
    assert log["t"][-1] == 0.5 and len(log["t"]) == summary["steps"] + 1   # log_period 0: every step
    assert (out / "posture_error.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    html = (out / "replay.html").read_text()
    assert "<html" in html.lower() and "meshcat" in html.lower() and len(html) > 10000


def test_simulate_reports_a_failed_run_and_keeps_its_log(tmp_path):
    out = tmp_path / "failed"
    # A lateral goal with a plain pseudo-inverse drives B singular (see test_closed_loop).
    text = ("{reference: {goal: [0.248, 0.676, 0.9]}, controller: {null_space: {objective: none}, "
            "damped_least_squares: {threshold: 0.0}}}")
    code = main(["simulate", "paper_5dof", "--scenario_text", text, "--out", str(out), "--no-meshcat", "--no-replay"])
    summary = json.loads((out / "summary.json").read_text())
    assert code == 1 and summary["status"] == "failed" and summary["reason"]
    log = np.load(out / "log.npz")
    assert 0 < len(log["t"]) and log["t"][-1] <= summary["sim_time_s"] < 10.0
    assert (out / "posture_error.png").exists()


def test_bad_scenario_is_one_line_with_status_2(tmp_path):
    result = subprocess.run([sys.executable, "-m", "drake_mm.cli", "simulate", "paper_5dof", "--scenario_text",
                             "{initial_positions: [0, 0]}", "--out", str(tmp_path), "--no-meshcat"],
                            capture_output=True, text=True)
    assert result.returncode == 2
    assert result.stderr.strip().count("\n") == 0, result.stderr
    assert "initial_positions" in result.stderr and "expected 5 values" in result.stderr


def test_logging_period(tmp_path):
    code = main(["simulate", "paper_5dof", "--scenario_text", "{duration: 0.5, log_period: 0.01}", "--out",
                 str(tmp_path), "--no-meshcat", "--no-replay"])
    log = np.load(tmp_path / "log.npz")
    assert code == 0 and len(log["t"]) == 51
    np.testing.assert_allclose(np.diff(log["t"]), 0.01, atol=1e-12)


def test_simulate_takes_a_robot_file_with_a_goal(tmp_path, capsys):
    from drake_mm.io.resources import models_dir
    robot = str(models_dir() / "paper_5dof.yaml")
    assert main(["simulate", robot, "--out", str(tmp_path / "a"), "--no-replay"]) == 2
    err = capsys.readouterr().err
    assert "reference.goal" in err and "needs a goal" in err and err.strip().count("\n") == 0
    code = main(["simulate", robot, "--out", str(tmp_path / "b"), "--no-replay", "--scenario_text",
                 "{reference: {goal: [0.5, 0.2, 0.3], duration: 1.0}, duration: 1.5}"])
    assert code == 0
    summary = json.loads((tmp_path / "b" / "summary.json").read_text())
    assert summary["robot"] == "paper_5dof" and summary["sim_time_s"] == 1.5


def test_a_whole_robot_file_is_a_robot_not_a_scenario():
    from drake_mm.io.resources import models_dir
    from drake_mm.scenario.loading import target_kind
    assert target_kind(str(models_dir() / "tiago.yaml")) == "robot"      # robot_file, no DH table
    assert target_kind(str(models_dir() / "paper_5dof.yaml")) == "robot"


def test_main_shows_warnings_in_one_line_and_leaves_showwarning_as_it_was(tmp_path, monkeypatch, capsys):
    import warnings

    from drake_mm.cli import plot as cli_plot
    before = warnings.showwarning

    def warn_then_fail(args):
        warnings.warn("a far goal\nbeyond reach", UserWarning)
        return 3
    monkeypatch.setattr(cli_plot, "_cmd_plot", warn_then_fail)
    assert main(["plot", str(tmp_path)]) == 3
    assert "drake-mm: warning: a far goal beyond reach\n" in capsys.readouterr().err
    assert warnings.showwarning is before


def test_out_named_like_the_bundled_scenario_does_not_shadow_it(tmp_path, monkeypatch):
    # --out paper_5dof makes ./paper_5dof before the robot is built: a directory is never a
    # description or scenario, so the bare name stays the bundled one.
    monkeypatch.chdir(tmp_path)
    code = main(["simulate", "paper_5dof", "--out", "paper_5dof", "--scenario_text", "{duration: 0.2}",
                 "--no-meshcat", "--no-replay"])
    assert code == 0
    assert json.loads((tmp_path / "paper_5dof" / "summary.json").read_text())["robot"] == "paper_5dof"


def test_a_directory_named_like_a_bundled_robot_is_not_a_path(tmp_path, monkeypatch):
    from drake_mm.io.resources import models_dir, names_a_path, resolve_bundled_or_path
    monkeypatch.chdir(tmp_path)
    (tmp_path / "tiago").mkdir()
    assert not names_a_path("tiago")
    assert resolve_bundled_or_path("tiago", models_dir(), list, "robot description") == models_dir() / "tiago.yaml"
    (tmp_path / "paper_5dof").write_text("not yaml: [")   # a file of that name is the user's file
    assert names_a_path("paper_5dof")


def _start_long_run(out, preexec_fn=None):
    proc = subprocess.Popen([sys.executable, "-m", "drake_mm.cli", "simulate", "paper_5dof", "--scenario_text",
                             "{duration: 1000.0}", "--out", str(out), "--no-meshcat", "--no-replay"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=preexec_fn)
    line = proc.stderr.readline()   # the progress line: the simulation is running
    while line and "t =" not in line:
        line = proc.stderr.readline()
    assert "t =" in line
    return proc


def test_a_closed_terminal_sighup_stops_the_run_and_writes_everything(tmp_path):
    import signal
    out = tmp_path / "run"
    proc = _start_long_run(out)
    proc.send_signal(signal.SIGHUP)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 1 and "Traceback" not in stderr, stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted" and "SIGHUP" in summary["reason"]
    assert len(np.load(out / "log.npz")["t"]) == summary["log_samples"]


def test_sighup_ignored_as_under_nohup_stays_ignored():
    import signal

    from drake_mm.io import interrupts
    before = signal.signal(signal.SIGHUP, signal.SIG_IGN)
    try:
        interrupts.install()
        assert signal.getsignal(signal.SIGHUP) is signal.SIG_IGN
        assert signal.getsignal(signal.SIGTERM) is not signal.SIG_DFL   # the others are handled
        interrupts.uninstall()
        assert signal.getsignal(signal.SIGHUP) is signal.SIG_IGN and signal.getsignal(signal.SIGTERM) is signal.SIG_DFL
    finally:
        signal.signal(signal.SIGHUP, before)

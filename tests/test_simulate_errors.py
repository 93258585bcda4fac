"""A run that fails (Drake's integrator gives up: RuntimeError) is a result; a run that hits a bug
(a TypeError in a LeafSystem) is written all the same and then raised. Both keep the full
traceback in traceback.txt."""

import json

import numpy as np
import pytest

from drake_mm.sim import run
from drake_mm.cli.app import main
from drake_mm.systems.references import TaskReferenceSource
from drake_mm.sim.run import run_closed_loop, run_scenario
from drake_mm.sim.outcome import traceback_path
from drake_mm.scenario.loading import load_scenario
from drake_mm.station.closed_loop import build_closed_loop, make_reference
from drake_mm.station.station import make_station

BROKEN_AFTER = 0.15   # s
# A lateral goal with a plain pseudo-inverse drives B singular: the integrator gives up (test_closed_loop).
SINGULAR = ("{reference: {goal: [0.248, 0.676, 0.9]}, controller: {null_space: {objective: none}, "
            "damped_least_squares: {threshold: 0.0}}}")


class BrokenReference(TaskReferenceSource):
    """The scenario's reference until BROKEN_AFTER, then a bug: a wrong argument type to Drake."""

    def _calc(self, context, output):
        if context.get_time() > BROKEN_AFTER:
            output.SetFromVector(None)   # TypeError (pybind11: incompatible function arguments)
        super()._calc(context, output)


def _broken_loop(scenario, meshcat=None):
    station = make_station(scenario, meshcat)
    trajectory = make_reference(scenario, station.controller_robot.task_pose(station.q0))
    return build_closed_loop(scenario, reference=BrokenReference(trajectory), station=station)


def test_a_type_error_in_a_leaf_system_is_written_then_raised(tmp_path):
    loop = _broken_loop(load_scenario("paper_5dof", "{duration: 0.5}"))
    with pytest.raises(TypeError) as raised:
        run_closed_loop(loop, tmp_path, replay=False)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == "error" and summary["exception"] == "TypeError"
    assert "TypeError" in summary["reason"] and "bug" in summary["reason"]
    assert BROKEN_AFTER < summary["failure_time_s"] < 0.5
    assert summary["final_task_error_norm"] is None   # it did not finish
    log = np.load(tmp_path / "log.npz")
    assert len(log["t"]) > 5 and log["t"][-1] <= summary["failure_time_s"]
    assert (tmp_path / "posture_error.png").stat().st_size > 1000
    text = (tmp_path / "traceback.txt").read_text()
    assert text.startswith("Traceback") and "in _calc" in text and "SetFromVector" in text
    assert "traceback.txt" in summary["files"] and traceback_path(raised.value) == tmp_path / "traceback.txt"
    assert not list(tmp_path.glob(".*.tmp"))


def test_the_cli_reports_a_bug_in_one_line_pointing_at_the_traceback(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(run, "build_closed_loop", _broken_loop)   # the real diagram, one system broken
    out = tmp_path / "bug"
    code = main(["simulate", "paper_5dof", "--scenario_text", "{duration: 0.5}", "--out", str(out), "--no-replay"])
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.startswith("drake-mm:")]
    assert code == 1 and len(lines) == 1 and "Traceback" not in err
    assert "TypeError" in lines[0] and str(out) in lines[0] and "traceback.txt" in lines[0]
    assert json.loads((out / "summary.json").read_text())["status"] == "error"
    assert "in _calc" in (out / "traceback.txt").read_text()


def test_an_integrator_failure_is_a_result_with_its_traceback(tmp_path):
    result = run_scenario(load_scenario("paper_5dof", SINGULAR), tmp_path, replay=False)   # does not raise
    s = result.summary
    assert s["status"] == "failed" and s["exception"] == "RuntimeError" and "step" in s["reason"]
    text = (tmp_path / "traceback.txt").read_text()
    assert text.startswith("Traceback") and "AdvanceTo" in text and "RuntimeError" in text
    assert "traceback.txt" in s["files"]
    # The next run into the same directory finishes: an earlier run's traceback is not this run's.
    again = run_scenario(load_scenario("paper_5dof", "{duration: 0.1}"), tmp_path, replay=False)
    assert again.summary["status"] == "ok" and again.summary["exception"] is None
    assert not (tmp_path / "traceback.txt").exists() and "traceback.txt" not in again.summary["files"]

"""600 s runs: the constraint holds, the logs are decimated, memory stays bounded."""

import numpy as np
import pytest

from drake_mm.scenario.loading import load_scenario
from drake_mm.sim.run import run_scenario

Q0 = np.array([0.0, 0.0, 0.0, 0.3, 0.6])


@pytest.fixture(scope="module", autouse=True)
def _warmed_up():
    """The first run in a process loads the compiled kernels and Drake's libraries (~200 MB of
    RSS, seen when these tests run alone with -m slow); that happens here, before any growth
    is measured."""
    run_scenario(load_scenario("paper_5dof", "{duration: 0.5}"))


def _rss_mb() -> float:
    with open("/proc/self/status") as f:
        return next(int(line.split()[1]) for line in f if line.startswith("VmRSS")) / 1024


def _check_long_run(result, rss_before):
    s, log = result.summary, result.log
    assert s["status"] == "ok", s["reason"]
    assert s["sim_time_s"] == 600.0
    assert s["max_constraint_residual"] <= 1e-8
    assert len(log["t"]) == 601                      # decimated by log_period = 1 s, not one row per step
    assert s["steps"] > 5 * len(log["t"])
    growth = _rss_mb() - rss_before
    print(f"600 s run: {s['steps']} steps, wall {s['wall_time_s']:.1f} s, RSS growth {growth:.1f} MB, "
          f"max |A^T qdot| {s['max_constraint_residual']:.2e}")
    # The run is logged per step (~0.5 kB a step with what is derived from it); nothing else grows.
    assert growth < 50.0


@pytest.mark.slow
def test_holding_a_pose_for_600_s(paper_robot):
    rss = _rss_mb()
    goal = paper_robot.task_pose(Q0) + np.array([0.05, 0.02, 0.0])
    result = run_scenario(load_scenario("paper_5dof", f"{{duration: 600.0, log_period: 1.0, "
                                                      f"initial_velocities: [0.1, 0.2, -0.1, 0.0], "
                                                      f"reference: {{goal: {goal.tolist()}, duration: 1.0}}}}"))
    _check_long_run(result, rss)
    assert result.summary["final_task_error_norm"] < 1e-9


@pytest.mark.slow
def test_cycling_through_waypoints_for_600_s(paper_robot):
    """Fifteen laps of a square with turns. Turning all the time, the base drifts more per step
    than in the paper example: runge_kutta3 at 2e-7 (not the default 1e-6, 5.3e-8) keeps the
    step-end |Aᵀq̇| ≤ 1e-8."""
    rss = _rss_mb()
    r0 = paper_robot.task_pose(Q0)
    square = [r0 + np.array(d) for d in ([0.4, 0, 0], [0.4, 0.4, 0.5], [0, 0.4, 0], [0, 0, 0])]
    points = [p.tolist() for _ in range(15) for p in square]
    result = run_scenario(load_scenario("paper_5dof", f"{{duration: 600.0, log_period: 1.0, "
                                                      f"simulator_config: {{accuracy: 2.0e-7}}, "
                                                      f"reference: {{kind: waypoints, points: {points}, "
                                                      f"durations: {[10.0] * 60}}}}}"))
    _check_long_run(result, rss)
    # It really moved: fifteen laps of 1.6 m at the end effector.
    r = result.log["r"]
    assert np.sum(np.linalg.norm(np.diff(r[:, :2], axis=0), axis=1)) > 20.0

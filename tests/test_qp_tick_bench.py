"""benchmarks/qp_tick.py (`drake-mm bench`'s QP section) runs for the paper robot and TIAGo and reports every
cost beside its target (numbers are not asserted: the targets live in the benchmark's output)."""

import pytest

pytest.importorskip("pinocchio")   # the `bench` extra, as drake-mm bench
from drake_mm.benchmarks.qp_tick import format_qp_tick, run_qp_tick  # noqa: E402 (after the skip)


def test_the_qp_tick_bench_reports_each_robot_beside_its_target():
    r = run_qp_tick(quick=True)
    assert set(r) == {"paper_5dof", "tiago"}
    for robot, row in r.items():
        if "skipped" in row:   # TIAGo's URDF is an optional package's
            assert robot == "tiago"
            continue
        for key in ("qp", "qp_bound_active", "qp_solved", "analytic"):
            assert row[key] > 0, key
        assert row["target_us"] == {"paper_5dof": 100.0, "tiago": 300.0}[robot]
        assert row["meets_target"] == (max(row["qp"], row["qp_bound_active"]) <= row["target_us"])
    lines = format_qp_tick(r)
    assert lines[0].startswith("  task-space QP, one tick") and len(lines) == 4

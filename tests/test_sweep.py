"""Sweeps: grids and seeded samples, local pool and Dask, failed rows, resume."""

import json

import numpy as np
import pytest

from drake_mm import sweep
from drake_mm.sweep import executors as sweep_executors
from drake_mm.cli.app import main as cli_main
from drake_mm.sweep.spec import SweepError, load_sweep
from drake_mm.sweep.overrides import build_override
from drake_mm.sweep.runs import expand
from drake_mm.sweep.runner import run_sweep

GRID = """
scenario: paper_5dof
scenario_text: "{duration: 0.5}"
grid:
  controller.K0: [[4.0, 4.0, 4.0], [16.0, 16.0, 16.0]]
  model_mismatch.mass_scale[0]: [1.0, 2.0]
"""
TIMING = ("run_wall_s", "wall_time_s")


def _spec(tmp_path, text, name="sweep.yaml"):
    path = tmp_path / name
    path.write_text(text)
    return load_sweep(path)


def _same_table(a, b):
    assert sorted(a) == sorted(b)
    for key in a:
        if key not in TIMING:
            assert a[key].tolist() == b[key].tolist() if a[key].dtype.kind != "f" else \
                np.array_equal(a[key], b[key], equal_nan=True), key


def test_grid_table_has_one_row_per_combination(tmp_path):
    spec = _spec(tmp_path, GRID)
    out = tmp_path / "out"
    assert cli_main(["sweep", str(tmp_path / "sweep.yaml"), "--out", str(out)]) == 0
    table = sweep.load_table(out)
    assert len(table["run_id"]) == 4 and len(set(table["run_id"])) == 4
    assert list(table["controller.K0"]) == ["[4.0, 4.0, 4.0]"] * 2 + ["[16.0, 16.0, 16.0]"] * 2
    assert table["model_mismatch.mass_scale[0]"].tolist() == [1.0, 2.0, 1.0, 2.0]
    assert list(table["status"]) == ["ok"] * 4
    peak = table["peak_task_error_norm"]
    assert peak[1] > peak[0] and peak[3] > peak[2]     # a heavier true base tracks worse
    assert peak[2] < peak[0]                          # stiffer gains track better
    npz = np.load(out / "results.npz")
    assert np.array_equal(npz["peak_task_error_norm"], peak)
    import pyarrow.parquet as pq   # the `dask` extra installs pyarrow
    parquet = pq.read_table(out / "results.parquet").to_pydict()
    assert parquet["peak_task_error_norm"] == peak.tolist() and parquet["run_id"] == table["run_id"].tolist()
    for png in ("heatmap.png", "error_vs_controller_K0.png", "error_vs_model_mismatch_mass_scale_0_.png"):
        assert (out / png).stat().st_size > 1000
    assert json.loads((out / "sweep.json").read_text())["scenario"] == "paper_5dof"
    assert len(spec.parameters) == 2


def test_overrides_and_seeded_samples(tmp_path):
    spec = _spec(tmp_path, """
scenario: paper_5dof
seed: 3
samples: 3
grid: {model_mismatch.mass_scale: [1.5]}
random:
  initial_positions[4]: {uniform: [0.3, 0.9]}
  controller.K0[1]: {normal: [16.0, 1.0]}
""")
    runs = expand(spec)
    assert len(runs) == 3 and runs == expand(load_sweep(tmp_path / "sweep.yaml"))   # reproducible
    assert all(0.3 <= r.values["initial_positions[4]"] <= 0.9 for r in runs)
    scenario = sweep.scenario_for(runs[0])
    assert scenario.model_mismatch.mass_scale == [1.5]             # a scalar for a list field: one for all
    assert scenario.initial_positions[:4] == [0.0, 0.0, 0.0, 0.3]  # the rest from the base scenario
    assert scenario.initial_positions[4] == runs[0].values["initial_positions[4]"]
    assert scenario.controller.K0[0] == 16.0 and scenario.controller.K0[1] == runs[0].values["controller.K0[1]"]
    base = sweep.base_scenario("paper_5dof", "")
    assert build_override(base, {"model_mismatch.inertia_scale[2]": 2.0}) == \
        {"model_mismatch": {"inertia_scale": [1.0, 1.0, 2.0]}}
    with pytest.raises(SweepError, match="grid.reference"):
        load_sweep("x", text="{scenario: paper_5dof, grid: {reference: 1.0}}")
    with pytest.raises(SweepError, match="uniform"):
        load_sweep("x", text="{scenario: paper_5dof, random: {duration: {beta: [1, 2]}}}")


def test_dask_local_cluster_gives_the_same_table_as_the_local_pool(tmp_path):
    distributed = pytest.importorskip("distributed")
    spec = _spec(tmp_path, GRID)
    pool = run_sweep(spec, tmp_path / "pool", workers=2, plots=False, quiet=True)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None,
                                  protocol="tcp", host="127.0.0.1") as cluster:   # real loopback TCP
        dask_table = run_sweep(spec, tmp_path / "dask", dask_address=cluster.scheduler_address, plots=False,
                               quiet=True)
    assert len(pool["run_id"]) == 4
    _same_table(pool, dask_table)


def test_a_failing_run_is_a_row_and_the_sweep_goes_on(tmp_path):
    spec = _spec(tmp_path, """
scenario: paper_5dof
scenario_text: "{duration: 1.0, reference: {goal: [0.248, 0.676, 0.9], duration: 1.0},
                 controller: {null_space: {objective: none}}}"
grid:
  controller.damped_least_squares.threshold: [0.0, 0.05]
  controller.K1[0]: [8.0, -1.0]
""")
    table = run_sweep(spec, tmp_path / "out", plots=True, quiet=True)
    status = dict(zip(zip(table["controller.damped_least_squares.threshold"], table["controller.K1[0]"]),
                      zip(table["status"], table["reason"])))
    assert status[(0.0, 8.0)][0] == "failed" and "step" in status[(0.0, 8.0)][1]
    assert status[(0.05, 8.0)] == ("ok", "")
    for threshold in (0.0, 0.05):
        state, reason = status[(threshold, -1.0)]
        assert state == "invalid" and "controller.K1[0]" in reason
    failed = table["status"] == "failed"
    assert 0 < table["failure_time_s"][failed][0] < 1.0


def test_resume_runs_only_the_missing_rows(tmp_path, monkeypatch):
    spec = _spec(tmp_path, GRID)
    out = tmp_path / "out"
    first = run_sweep(spec, out, plots=False, quiet=True, limit=2)   # "interrupted" after two runs
    assert len(first["run_id"]) == 2
    with open(out / "results.csv", "a") as f:
        f.write("deadbeef0000,3,0,0,[16.0")                        # a row torn by the interruption
    calls = []
    real = sweep_executors.run_one
    monkeypatch.setattr(sweep_executors, "run_one",
                        lambda run, bases=None: calls.append(run.run_id) or real(run, bases))
    table = run_sweep(spec, out, plots=False, quiet=True)
    assert len(calls) == 2 and not set(calls) & set(first["run_id"])
    assert sorted(table["run_id"]) == sorted(r.run_id for r in expand(spec))
    fresh = run_sweep(spec, tmp_path / "fresh", plots=False, quiet=True)
    _same_table(table, fresh)
    calls.clear()
    run_sweep(spec, out, plots=False, quiet=True)
    assert calls == []


@pytest.mark.parametrize("robot", ["paper_5dof", "car_like_6dof", "puma560_omni"])
def test_an_index_into_default_velocities_has_one_entry_per_actuator(robot):
    """η0 has n − k entries: k = 1 (differential drive), 2 (car-like), 0 (omnidirectional)."""
    from drake_mm.model.robot import load_robot
    from drake_mm.scenario.loading import load_scenario, merge_scenario_text
    r0 = load_robot(robot)
    goal = r0.task_pose(np.zeros(r0.num_positions)).tolist()
    gains = {"K0": [4.0] * len(goal), "K1": [4.0] * len(goal)}
    base = load_scenario(None, json.dumps({"robot": robot, "reference": {"goal": goal}, "controller": gains}))
    assert base.initial_velocities is None
    override = build_override(base, {"initial_velocities[1]": 0.25})
    assert len(override["initial_velocities"]) == r0.num_actuators
    assert override["initial_velocities"][1] == 0.25
    merged = merge_scenario_text(base, json.dumps(override))   # a valid run, not an invalid row
    assert merged.initial_velocities[1] == 0.25


def test_a_run_that_raises_is_an_error_row_with_its_traceback_beside_the_table(tmp_path, monkeypatch):
    """A bug (here a TypeError out of the run) names its type in the row, and its traceback is kept."""
    import drake_mm.sim.run

    def broken(scenario):
        raise TypeError("a port of the wrong size")
    monkeypatch.setattr(drake_mm.sim.run, "run_scenario", broken)
    spec = load_sweep("s", text="{scenario: paper_5dof, grid: {duration: [0.1, 0.2]}}")
    table = run_sweep(spec, tmp_path, plots=True, quiet=True)
    assert list(table["status"]) == ["error", "error"]
    assert (tmp_path / "error_vs_duration.png").stat().st_size > 1000   # drawn on the top edge
    for run_id, reason in zip(table["run_id"], table["reason"]):
        assert reason.startswith("TypeError: a port of the wrong size") and f"tracebacks/{run_id}.txt" in reason
        text = (tmp_path / "tracebacks" / f"{run_id}.txt").read_text()
        assert text.startswith("Traceback") and "in broken" in text and "TypeError" in text
    assert "traceback" not in table


def test_a_sweep_loads_its_base_once_into_its_own_base_scenarios(tmp_path, monkeypatch):
    """The base is loaded once per sweep (validation, fingerprint and every in-process run share the
    sweep's BaseScenarios), again by the next sweep (no module state), and again when edited."""
    from drake_mm.sweep import overrides as sweep_overrides
    loads = []
    real = sweep_overrides.base_scenario
    monkeypatch.setattr(sweep_overrides, "base_scenario", lambda name, text: loads.append(name) or real(name, text))
    base = tmp_path / "base.yaml"
    base.write_text("robot: paper_5dof\nduration: 0.1\nreference: {goal: [0.5, 0.2, 0.3]}\n")
    spec = _spec(tmp_path, "scenario: base.yaml\ngrid: {controller.K0: [4.0, 16.0]}\n")
    assert len(run_sweep(spec, tmp_path / "a", plots=False, quiet=True)["run_id"]) == 2 and len(loads) == 1
    run_sweep(spec, tmp_path / "b", plots=False, quiet=True)
    assert len(loads) == 2
    bases = sweep_overrides.BaseScenarios()
    first = bases.get(str(base), "")
    assert bases.get(str(base), "") is first and len(loads) == 3
    base.write_text("robot: paper_5dof\nduration: 0.2\nreference: {goal: [0.5, 0.2, 0.3]}\n")
    assert bases.get(str(base), "").duration == 0.2 and len(loads) == 4


def test_the_spec_is_typed_data():
    spec = load_sweep("x", text="{scenario: paper_5dof, seed: 5, scenario_text: {duration: 1.0}, "
                                "grid: {formulation: [projection, reduced], velocity_projection: [true]}, "
                                "random: {'initial_positions[3]': {normal: [0, 1e-3]}}}")
    assert isinstance(spec, sweep.SweepSpec) and spec.seed == 5 and spec.samples == 1
    assert spec.random == {"initial_positions[3]": sweep.Distribution(normal=[0.0, 1e-3])}
    assert spec.grid == {"formulation": ["projection", "reduced"], "velocity_projection": [True]}
    assert json.loads(spec.scenario_text) == {"duration": 1.0}   # a mapping is YAML text too


def test_sweep_bench_reports_runs_per_second(tmp_path):
    # The module itself: an editable install of another checkout may map drake_mm.benchmarks
    # to benchmarks/ without this one's sweep_bench.py.
    sweep_bench = pytest.importorskip("drake_mm.benchmarks.sweep_bench")
    pytest.importorskip("distributed")
    spec = load_sweep("s", text="{scenario: paper_5dof, scenario_text: '{duration: 0.1}', "
                                "grid: {'controller.K0[0]': [4.0, 8.0, 16.0]}}")
    result = sweep_bench.bench(spec, tmp_path, runs=3)
    for name, _ in sweep_bench.CASES:
        assert result[name]["runs"] == 3 and result[name]["runs_per_s"] > 0
    assert json.loads((tmp_path / "sweep_bench.json").read_text()) == result


def test_sweep_bench_without_the_benchmarks_is_one_line(tmp_path, monkeypatch, capsys):
    import sys
    monkeypatch.setitem(sys.modules, "drake_mm.benchmarks", None)   # as if not installed
    (tmp_path / "s.yaml").write_text("{scenario: paper_5dof, grid: {duration: [0.1]}}")
    assert cli_main(["sweep", str(tmp_path / "s.yaml"), "--out", str(tmp_path / "out"), "--bench"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--bench" in err and "pip install drake_mm[bench]" in err


def test_a_bundled_sweep_runs_by_name_from_any_directory_into_out_name(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)   # no diagrams/ here: the name is the bundled sweep's
    assert cli_main(["sweep", "sweep_gains", "--no-plots"]) == 0
    rows = (tmp_path / "out" / "sweep_gains" / "results.csv").read_text().splitlines()
    assert len(rows) == 1 + 9   # its 3 × 3 grid
    assert "sweep_gains" in capsys.readouterr().out
    assert cli_main(["sweep", "sweep_nonesuch"]) == 2
    assert "sweep_gains" in capsys.readouterr().err   # the error offers the bundled names

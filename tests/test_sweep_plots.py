"""Sweep plots that read across decades: log axes, colour by the other
parameter, runs without an error marked on their own, heat maps averaging random draws,
category axes for text parameters."""

import math
from pathlib import Path

import numpy as np

from drake_mm import sweep
from drake_mm.sweep.plots import error_figure, heatmap_figure, heatmap_values, plot_sweep, spans_decades


def _table(k0, k1, status, final, peak):
    return {"controller.K0": np.asarray(k0), "controller.K1": np.asarray(k1), "status": np.asarray(status),
            "final_task_error_norm": np.asarray(final, float), "peak_task_error_norm": np.asarray(peak, float)}


def _points(ax):
    """(x, y, transform is data) of every scatter point in the axes."""
    out = []
    for c in ax.collections:
        offsets = c.get_offsets()
        if len(offsets):
            out.append((np.asarray(offsets), c.get_offset_transform() == ax.transData, c.get_label()))
    return out


TABLE = _table(k0=[4.0, 4.0, 16.0, 16.0, 64.0, 64.0], k1=[4.0, 8.0, 4.0, 8.0, 4.0, 8.0],
               status=["ok", "ok", "ok", "failed", "ok", "invalid"],
               final=[8e-3, 1e-3, 2e-5, math.nan, 2e-7, math.nan],
               peak=[1e-2, 5e-3, 1e-4, math.nan, 1e-6, math.nan])


def test_errors_spanning_decades_get_a_log_axis():
    fig = error_figure(TABLE, "controller.K0", "controller.K1")
    ax = fig.axes[0]
    assert ax.get_yscale() == "log"
    assert ax.get_xscale() == "linear"   # 4 … 64: not worth a log axis (less than 30×)
    narrow = _table([1.0, 2.0], [1.0, 1.0], ["ok", "ok"], [1.0e-3, 1.5e-3], [2e-3, 3e-3])
    assert error_figure(narrow, "controller.K0", None).axes[0].get_yscale() == "linear"
    assert spans_decades([2e-7, 8e-3]) and not spans_decades([1e-3, 5e-3]) and not spans_decades([0.0, 1.0])


def test_runs_without_an_error_are_marked_on_the_top_edge_not_at_zero():
    ax = error_figure(TABLE, "controller.K0", "controller.K1").axes[0]
    marked = {label: (xy, in_data) for xy, in_data, label in _points(ax) if label.startswith(("failed", "invalid"))}
    assert set(marked) == {"failed (1): no error, on the top edge", "invalid (1): no error, on the top edge"}
    for xy, in_data in marked.values():
        assert not in_data and np.all(xy[:, 1] == 1.0)   # y in axes coordinates: the top edge
    data_points = np.vstack([xy for xy, in_data, _ in _points(ax) if in_data])
    assert np.all(data_points[:, 1] > 0)   # nothing drawn at y = 0
    assert len(data_points) == 2 * 4       # final and peak of the four ok runs


def test_points_are_coloured_by_the_other_parameter():
    ax = error_figure(TABLE, "controller.K0", "controller.K1").axes[0]
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "controller.K1 = 4" in labels and "controller.K1 = 8" in labels
    filled = [c for c in ax.collections if len(c.get_offsets()) == 4 and c.get_offset_transform() == ax.transData]
    colors = {tuple(np.round(fc, 3)) for fc in filled[0].get_facecolors()}
    assert len(colors) == 2   # K1 = 4 and K1 = 8


def test_many_values_of_the_other_parameter_get_a_colour_bar():
    n = 30
    rng = np.random.default_rng(0)
    table = _table(np.linspace(1, 2, n), rng.uniform(0, 1, n), ["ok"] * n, rng.uniform(1e-6, 1e-3, n),
                   rng.uniform(1e-6, 1e-3, n))
    fig = error_figure(table, "controller.K0", "controller.K1")
    assert len(fig.axes) == 2 and fig.axes[1].get_ylabel() == "controller.K1"


def test_text_parameters_are_categories():
    table = {**TABLE, "formulation": np.array(["projection", "reduced", "bogus", "projection", "reduced", "bogus"])}
    ax = error_figure(table, "formulation", "controller.K0").axes[0]
    assert [t.get_text() for t in ax.get_xticklabels()] == ["projection", "reduced", "bogus"]
    xs = np.vstack([xy for xy, in_data, _ in _points(ax) if in_data])[:, 0]
    assert np.all(np.abs(xs - np.round(xs)) <= 0.15)   # spread around their category


def test_heatmap_averages_random_draws_geometrically_and_counts_failures():
    # Two draws per cell of a 2 × 2 grid; one cell has a failed draw, one fails entirely.
    table = {"a": np.array([1.0, 1.0, 1.0, 1.0, 2.0, 2.0, 2.0, 2.0]),
             "b": np.array([10.0, 10.0, 20.0, 20.0, 10.0, 10.0, 20.0, 20.0]),
             "status": np.array(["ok", "ok", "ok", "failed", "ok", "ok", "failed", "invalid"]),
             "peak_task_error_norm": np.array([1e-6, 1e-2, 3e-3, math.nan, 2e-4, 8e-4, math.nan, math.nan])}
    mean, runs, failed, over = heatmap_values(table, "a", [1.0, 2.0], "b", [10.0, 20.0])
    np.testing.assert_allclose(mean[0, 0], 1e-4, rtol=1e-12)       # sqrt(1e-6 · 1e-2)
    np.testing.assert_allclose(mean[0, 1], 3e-3)
    np.testing.assert_allclose(mean[1, 0], 4e-4, rtol=1e-12)
    assert math.isnan(mean[1, 1])
    assert runs.tolist() == [[2, 2], [2, 2]] and failed.tolist() == [[0, 1], [0, 2]] and not over.any()
    fig = heatmap_figure(table, "a", [1.0, 2.0], "b", [10.0, 20.0])
    texts = [t.get_text() for t in fig.axes[0].texts]
    assert "all failed" in texts and any("1/2 failed" in t for t in texts)


def test_sweep_writes_its_plots(tmp_path):
    spec = sweep.load_sweep("test", "scenario: paper_5dof\nscenario_text: '{duration: 0.3}'\n"
                                    "grid:\n  controller.K0: [[4.0, 4.0, 4.0], [64.0, 64.0, 64.0]]\n"
                                    "  formulation: [projection, nonsense]\n")
    sweep.run_sweep(spec, tmp_path, quiet=True)
    names = sorted(p.name for p in tmp_path.glob("*.png"))
    assert names == ["error_vs_controller_K0.png", "error_vs_formulation.png", "heatmap.png"]
    table = sweep.load_table(tmp_path)
    assert sorted(set(table["status"])) == ["invalid", "ok"]
    assert plot_sweep(tmp_path, spec, {}) == []


def test_runs_beyond_a_limit_are_drawn_with_their_errors_and_get_a_violation_plot(tmp_path):
    """limit_exceeded runs ran to their end: their errors count (crossed out), not hidden as failures."""
    table = {**_table([4.0, 4.0, 16.0, 16.0], [1.0, 2.0, 1.0, 2.0], ["ok", "limit_exceeded", "ok", "failed"],
                      [1e-6, 2e-6, 3e-6, math.nan], [1e-2, 2e-2, 3e-2, math.nan]),
             "max_position_limit_violation": np.array([0.0, 0.05, 0.0, math.nan])}
    ax = error_figure(table, "controller.K0", "controller.K1").axes[0]
    data_points = np.vstack([xy for xy, in_data, label in _points(ax) if in_data and not label.startswith("limit")])
    assert len(data_points) == 2 * 3   # final and peak of the two ok runs and the limit_exceeded one
    crossed = [xy for xy, in_data, label in _points(ax) if label.startswith("limit_exceeded (1)")]
    assert len(crossed) == 1 and crossed[0].tolist() == [[4.0, 2e-6]]
    mean, runs, failed, over = heatmap_values(table, "controller.K0", [4.0, 16.0], "controller.K1", [1.0, 2.0])
    np.testing.assert_allclose(mean[0, 1], 2e-2)
    assert over.tolist() == [[0, 1], [0, 0]] and failed.tolist() == [[0, 0], [0, 1]]
    spec = sweep.load_sweep("test", "scenario: paper_5dof\ngrid:\n  controller.K0: [[4.0, 4.0, 4.0], [16.0, 16.0, 16.0]]\n"
                                    "  controller.K1: [[1.0, 1.0, 1.0], [2.0, 2.0, 2.0]]\n")
    names = sorted(p.name for p in plot_sweep(tmp_path, spec, table))
    assert "limit_violation_vs_controller_K0.png" in names and "limit_violation_vs_controller_K1.png" in names

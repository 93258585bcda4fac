"""Plots of everything logged (issue 14, item 2): written by every run, redrawn and overlaid by
`drake-mm plot`, every array of log.npz in some plot, written atomically, no backend selected."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import written

from drake_mm.viz import plot_data, plot_figures, plots
from drake_mm.cli.app import main
from drake_mm.model.robot import load_robot

ROOT = Path(__file__).parents[1]
PER_RUN = ["overview.png", "task.png", "plane.png", "actuators.png", "joints.png"]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("plots")
    out = {}
    for name, scenario, text in (("paper", "paper_5dof", "{duration: 1.0}"),
                                 ("paper_reduced", "paper_5dof", "{duration: 1.0, formulation: reduced}"),
                                 ("omni", "puma560_omni", "{duration: 0.5}")):
        assert main(["simulate", scenario, "--scenario_text", text, "--out", str(root / name), "--no-replay"]) == 0
        out[name] = root / name
    return out


def test_every_run_writes_its_plots(runs):
    for name in PER_RUN + ["wheels.png", "constraint.png", "posture_error.png"]:
        assert (runs["paper"] / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
    # An omnidirectional base has no wheels and no constraint: those two plots are not drawn.
    assert not (runs["omni"] / "wheels.png").exists() and not (runs["omni"] / "constraint.png").exists()
    assert all((runs["omni"] / name).exists() for name in PER_RUN)
    assert not list(runs["paper"].glob(".*.tmp"))


def _plotted(figures):
    """Every line's x and y data in the figures."""
    data = []
    for fig in figures:
        for ax in fig.axes:
            for line in ax.get_lines():
                data.append((np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float)))
    return data


def _appears(column, data, as_x=False):
    return any(len(x) == len(column) and np.array_equal(x if as_x else y, column, equal_nan=True)
               for x, y in data)


@pytest.mark.parametrize("name", ["paper", "omni"])
def test_every_logged_array_appears_in_some_plot(runs, name):
    run = plot_data.load_run(runs[name])
    figures = [f for f in (make([run]) for make in plots.FIGURES.values()) if f is not None]
    data = _plotted(figures)
    checked = 0
    for key, array in run.log.items():
        if array.dtype.kind != "f":
            continue   # names and units label the plots
        if key == "t":
            assert _appears(array, data, as_x=True)
        elif key.endswith("_limits"):
            for limit in array:   # drawn at ± the limit
                assert any(len(y) == 2 and np.allclose(y, limit) for _, y in data), (key, limit)
        else:
            for k in range(array.shape[1]):
                column = array[:, k]
                if key == "constraint_residual":   # on a log axis: its size, zeros left out
                    column = np.where(column != 0, np.abs(column), np.nan)
                assert _appears(column, data), f"{key}[:, {k}] is in no plot"
        checked += 1
    assert checked >= (12 if name == "paper" else 9)


def test_units_follow_the_joints_and_the_base():
    units = plot_data.run_units(load_robot("paper_5dof"))
    assert units["q_units"] == ["m", "m", "rad", "rad", "rad"]
    assert units["eta_units"] == ["m/s", "rad/s", "rad/s", "rad/s"]
    assert units["tau_units"] == ["N", "N·m", "N·m", "N·m"]
    omni = plot_data.run_units(load_robot("puma560_omni"))
    assert omni["eta_units"][:3] == ["m/s", "m/s", "rad/s"] and omni["tau_units"][:3] == ["N", "N", "N·m"]


def test_plot_command_overlays_runs_labelled_by_their_names(runs, capsys):
    dirs = [runs["paper"], runs["paper_reduced"], runs["omni"]]
    assert main(["plot", *map(str, dirs)]) == 0
    target = dirs[0].parent / "compare_paper_paper_reduced_omni"
    assert f"in {target}/" in capsys.readouterr().err
    for name in PER_RUN + ["wheels.png", "constraint.png"]:
        assert (target / name).exists(), name
    loaded = [plot_data.load_run(d) for d in dirs]
    fig = plot_figures.task_figure(loaded)
    labels = {t.get_text() for ax in fig.axes if ax.get_legend() for t in ax.get_legend().get_texts()}
    assert {"paper: x_e", "paper_reduced: x_e", "omni: z_e", "omni: yaw_e"} <= labels
    # Columns are matched by name: the omni run's x_e line is its own r[:, 0], not the paper's.
    data = _plotted([fig])
    assert _appears(loaded[2].log["r"][:, 0], data) and _appears(loaded[0].log["r"][:, 0], data)


def test_plot_command_redraws_one_run_in_place(runs, capsys):
    target = runs["paper"]
    (target / "task.png").unlink()
    assert main(["plot", str(target)]) == 0
    assert (target / "task.png").exists() and (target / "posture_error.png").exists()


def test_plot_command_without_a_log_is_exit_2_with_one_line(tmp_path, capsys):
    assert main(["plot", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no log.npz" in err and str(tmp_path) in err
    (tmp_path / "log.npz").write_bytes(b"not a zip")
    assert main(["plot", str(tmp_path)]) == 2
    assert "is not a .npz archive" in capsys.readouterr().err


def test_save_png_is_atomic_and_never_follows_a_symlink(tmp_path):
    from matplotlib.figure import Figure
    elsewhere = written(tmp_path / "elsewhere.txt", "keep me")
    link = tmp_path / "plot.png"
    link.symlink_to(elsewhere)
    fig = Figure()
    fig.subplots().plot([0, 1], [1, 0])
    plots.save_png(fig, link)
    assert elsewhere.read_text() == "keep me"
    assert not link.is_symlink() and link.read_bytes()[:4] == b"\x89PNG"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["elsewhere.txt", "plot.png"]


def test_plots_module_selects_no_backend(tmp_path, runs):
    code = ("import sys; from drake_mm.viz import plot_data, plots; "
            f"plots.write_plots({str(tmp_path)!r}, [plot_data.load_run({str(runs['paper'])!r})]); "
            "import matplotlib; print('matplotlib.pyplot' in sys.modules, matplotlib.rcParams._get_backend_or_none())")
    env = {k: v for k, v in os.environ.items() if k != "MPLBACKEND"}   # (CI sets it: that would be a choice)
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=120,
                            env=env)
    assert result.returncode == 0, result.stderr
    assert result.stdout.split() == ["False", "None"]
    assert (tmp_path / "overview.png").exists()

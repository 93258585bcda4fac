"""Model mismatch: the plant simulates a perturbed robot, the controller keeps the nominal one."""

import copy

import numpy as np
import pytest
from conftest import scenario_error

from drake_mm.model.loader import load_description
from drake_mm.model.mismatch import perturbed_description
from drake_mm.scenario.mismatch_config import ModelMismatch
from drake_mm.scenario.config import ScenarioError
from drake_mm.scenario.loading import load_scenario
from drake_mm.sim.run import run_scenario
from drake_mm.station.closed_loop import build_closed_loop

SHORT = "{duration: 1.0, formulation: %s%s}"


def _run(formulation="projection", extra=""):
    return run_scenario(load_scenario("paper_5dof", SHORT % (formulation, extra)))


@pytest.mark.parametrize("formulation", ["projection", "reduced"])
def test_mismatch_off_reproduces_the_plain_scenario_exactly(formulation):
    plain = _run(formulation)
    empty = _run(formulation, ", model_mismatch: {}")
    for key, value in plain.log.items():
        assert np.array_equal(value, empty.log[key]), key
    assert plain.summary["model_mismatch"] is False and plain.summary["model_mismatch_fields"] == ""
    timing = ("wall_time_s", "realtime_factor")
    assert {k: v for k, v in plain.summary.items() if k not in timing} == \
           {k: v for k, v in empty.summary.items() if k not in timing}
    # Unit scales and zero offsets change nothing: no mismatch, the plain run exactly.
    unit = _run(formulation, ", model_mismatch: {mass_scale: [1.0], length_scale: [1.0], "
                "center_of_mass_offset: [[0, 0, 0]]}")
    assert unit.summary["model_mismatch"] is False and unit.summary["model_mismatch_fields"] == ""
    for key, value in plain.log.items():
        assert np.array_equal(value, unit.log[key]), key


@pytest.mark.parametrize("fields, expected", [
    ({"mass_scale": [1.0]}, []),
    ({"mass_scale": [1.0] * 4, "inertia_scale": [1.0]}, []),
    ({"mass_scale": [1.0, 1.2, 1.0, 1.0]}, ["mass_scale"]),
    ({"mass_scale": [1.0], "length_scale": [1.0, 1.0, 1.0, 0.9, 1.0]}, ["length_scale"]),
    ({"center_of_mass_offset": [[0.0, 0.0, 0.0]]}, []),
    ({"center_of_mass_offset": [[0.0, 0.01, 0.0]]}, ["center_of_mass_offset"]),
    ({"robot": "paper_5dof", "mass_scale": [1.0]}, ["robot"]),
])
def test_only_fields_that_change_the_robot_count_as_mismatch(fields, expected):
    from drake_mm.model.mismatch import describe
    mismatch = ModelMismatch(**fields)
    assert mismatch.perturbed_fields() == expected and mismatch.active is bool(expected)
    assert describe(mismatch) == {"model_mismatch": bool(expected), "model_mismatch_fields": ",".join(expected)}


def _linear_error_peak(c, speed, K0, K1):
    """max e(t) of ë + (K1/c) ė + (K0/c) e = 0, e(0) = 0, ė(0) = speed.

    With every mass and inertia c times the controller's (g = 0), the true plant turns the
    computed torque into η̇ = a/c + (1/c − 1) M⁻¹m, so away from the small velocity-squared
    terms in m the task error of the line (a velocity step ṙ_d at t = 0) follows eq. 11 with
    the gains divided by c."""
    t = np.linspace(0.0, 3.0, 300001)
    a, b = K1 / c, K0 / c
    disc = a * a / 4 - b
    if abs(disc) < 1e-12:
        e = t * np.exp(-a / 2 * t)
    elif disc < 0:
        w = np.sqrt(-disc)
        e = np.exp(-a / 2 * t) * np.sin(w * t) / w
    else:
        r1, r2 = -a / 2 + np.sqrt(disc), -a / 2 - np.sqrt(disc)
        e = (np.exp(r1 * t) - np.exp(r2 * t)) / (r1 - r2)
    return speed * e.max()


@pytest.mark.parametrize("formulation", ["projection", "reduced"])
def test_uniformly_scaled_true_masses_divide_the_gains(paper_robot, formulation):
    """The peak task error of the paper line is the linear error dynamics' peak: ‖ṙ_d‖/(4e) for
    the nominal robot (K0 = 16, K1 = 8: critically damped), and with K0/c, K1/c when the true
    robot is c times heavier (mass_scale scales each box's inertia with its mass)."""
    scenario = load_scenario("paper_5dof")
    speed = np.linalg.norm(np.array(scenario.reference.goal) - paper_robot.task_pose(scenario.initial_positions)) \
        / scenario.reference.duration
    gains = {"K0": scenario.controller.K0[0], "K1": scenario.controller.K1[0]}
    assert len(set(scenario.controller.K0)) == len(set(scenario.controller.K1)) == 1   # one scalar ODE for all rows
    # The peak to 1e-5 needs runge_kutta3 @ 1e-6 (the reduced formulation's default, bogacki_shampine3
    # @ 1e-5, holds it to 2e-6 absolute, 1e-4 relative: README, Performance).
    pinned = ", simulator_config: {integration_scheme: runge_kutta3, accuracy: 1e-6}"
    nominal = _run(formulation, pinned).summary["peak_task_error_norm"]
    assert nominal == pytest.approx(speed / (4 * np.e), rel=1e-5)
    assert _linear_error_peak(1.0, speed, **gains) == pytest.approx(speed / (4 * np.e), rel=1e-6)
    for c in (2.0, 0.5):
        s = _run(formulation, f"{pinned}, model_mismatch: {{mass_scale: [{c}]}}").summary
        assert s["status"] == "ok" and s["model_mismatch"] is True and s["model_mismatch_fields"] == "mass_scale"
        # 2 % covers the neglected (1 − 1/c) M⁻¹m terms (velocities ~0.2 m/s); c = 2 vs 0.5 differ by 3×.
        assert s["peak_task_error_norm"] == pytest.approx(_linear_error_peak(c, speed, **gains), rel=2e-2), c


def test_heavier_true_base_gives_the_same_motion_in_both_formulations():
    peaks = {}
    for formulation in ("projection", "reduced"):
        s = _run(formulation, ", model_mismatch: {mass_scale: [2.0, 1.0, 1.0]}").summary
        assert s["status"] == "ok" and s["model_mismatch"] is True and s["model_mismatch_fields"] == "mass_scale"
        peaks[formulation] = s["peak_task_error_norm"]
        assert s["max_constraint_residual"] < 1e-6   # the projection keeps the TRUE constraint
    # Both formulations simulate the same (true) physics.
    assert peaks["projection"] == pytest.approx(peaks["reduced"], rel=1e-4)


def test_station_wiring_under_mismatch():
    scenario = load_scenario("paper_5dof", SHORT % ("projection", ", model_mismatch: {mass_scale: [2.0]}"))
    station = build_closed_loop(scenario)
    assert station.controller_plant is not station.plant
    assert station.controller_plant_model.description.links[0].mass == pytest.approx(9.0)
    assert station.plant_model.description.links[0].mass == pytest.approx(18.0)
    projection = station.station.GetSubsystemByName("constraint_projection")
    context = station.diagram.CreateDefaultContext()
    # The projection is physics: it computes the true model itself, not the controller's shared values.
    assert not projection.GetInputPort("model_at_state").HasValue(projection.GetMyContextFromRoot(context))
    evaluator = station.station.GetSubsystemByName("model_evaluator")
    assert evaluator.GetInputPort("state").HasValue(evaluator.GetMyContextFromRoot(context))
    plain = build_closed_loop(load_scenario("paper_5dof", SHORT % ("reduced", "")))
    assert plain.controller_plant is plain.plant and plain.mismatch["model_mismatch"] is False


def test_perturbed_description_is_pure_and_scales_what_it_says():
    nominal = load_description("paper_5dof")
    before = copy.deepcopy(nominal)
    mm = ModelMismatch(mass_scale=[2.0, 1.0, 1.5], inertia_scale=[1.0, 3.0, 1.0],
                       center_of_mass_offset=[[0.01, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.02, 0.0]],
                       length_scale=[1.0, 1.0, 1.0, 1.1, 0.9])
    d = perturbed_description(nominal, mm)
    assert repr(nominal) == repr(before)   # never mutates its input
    base, l4, l5 = d.links
    assert base.mass == pytest.approx(18.0) and base.box == nominal.links[0].box   # still a box
    assert base.center_of_mass == pytest.approx([0.01, 0.0, -0.1185])
    assert l4.box is None and l4.mass == pytest.approx(0.1)
    lx, ly, lz = nominal.links[1].box
    assert l4.inertia[0] == pytest.approx(3.0 * 0.1 * (ly ** 2 + lz ** 2) / 12)
    assert l5.mass == pytest.approx(0.15) and l5.center_of_mass == pytest.approx([-0.084, 0.02, 0.0])
    assert [j.a for j in d.joints][3:] == pytest.approx([0.165, 0.1512])
    assert d.joints[2].d == pytest.approx(0.237)
    assert perturbed_description(nominal, None) is not nominal


@pytest.mark.parametrize("text, field", [
    ("{model_mismatch: {mass_scale: [1.0, 2.0]}}", "model_mismatch.mass_scale"),
    ("{model_mismatch: {inertia_scale: [0.0]}}", "model_mismatch.inertia_scale[0]"),
    ("{model_mismatch: {length_scale: [1, 1, 1]}}", "model_mismatch.length_scale"),
    ("{model_mismatch: {center_of_mass_offset: [[0, 0]]}}", "model_mismatch.center_of_mass_offset[0]"),
    ("{model_mismatch: {center_of_mass_offset: [[0, 0, 0], [0, 0, 0]]}}", "model_mismatch.center_of_mass_offset"),
    ("{model_mismatch: {robot: no_such_robot}}", "model_mismatch.robot"),
    ("{model_mismatch: {center_of_mass_offset: [[5000.0, 0, 0]]}}", "model_mismatch"),
])
def test_bad_mismatch_names_the_field(text, field):
    error = scenario_error("paper_5dof", text)
    assert error.field == field and "expected" in str(error)


def test_explicit_plant_robot(tmp_path):
    from drake_mm.description.paths import bundled_robot_path
    path = tmp_path / "heavy.yaml"
    path.write_text(bundled_robot_path("paper_5dof").read_text().replace("mass: 9.0", "mass: 18.0"))
    explicit = _run("projection", f", model_mismatch: {{robot: {path}}}").summary
    scaled = _run("projection", ", model_mismatch: {mass_scale: [2.0, 1.0, 1.0]}").summary
    assert explicit["model_mismatch_fields"] == "robot"
    assert explicit["peak_task_error_norm"] == pytest.approx(scaled["peak_task_error_norm"], rel=1e-9)
    other = tmp_path / "other.yaml"
    other.write_text(bundled_robot_path("paper_5dof").read_text().replace("kind: differential_drive",
                                                                          "kind: omnidirectional"))
    with pytest.raises(ScenarioError, match="only its parameters may differ"):
        load_scenario("paper_5dof", f"{{model_mismatch: {{robot: {other}}}}}")

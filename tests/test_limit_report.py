"""Every run reports its limits, whatever its controller: max_velocity_limit_violation and
max_torque_limit_violation (in the limit's own units, 0 when held) beside max_position_limit_violation,
and status limit_exceeded beyond the tolerances (drake_mm/sim/actuator_limits.py)."""

import numpy as np
import pytest
from pydrake.systems.framework import LeafSystem

import drake_mm
from drake_mm.description.paths import bundled_robot_path
from drake_mm.sim.actuator_limits import TORQUE_LIMIT_TOLERANCE, max_limit_violation, torque_limit_report

NAMES = ["v", "theta3_dot", "theta4_dot", "theta5_dot"]


def test_the_violation_is_the_largest_excess_in_the_limits_units():
    x = np.array([[0.5, -3.0], [2.5, 1.0]])
    assert max_limit_violation(x, [2.0, 1.0]) == 2.0          # |−3| − 1 beats 2.5 − 2
    assert max_limit_violation(x, [3.0, 4.0]) == 0.0          # held: 0, never negative
    assert max_limit_violation(x, None) == 0.0
    assert max_limit_violation(x, [np.inf, 1.0]) == 2.0       # an unlimited entry is never beyond
    assert max_limit_violation(np.array([[np.inf, 0.0]]), [np.inf, 1.0]) == 0.0
    assert max_limit_violation(np.array([[0.0, np.inf]]), [np.inf, 1.0]) is None   # not inf: JSON has none


def test_a_torque_beyond_its_limit_by_more_than_the_tolerance_is_a_breach_naming_it():
    limits = [10.0, 1.0, 0.1, 0.1]
    inside = np.array([[0.0, 1.0 * (1 + 0.5 * TORQUE_LIMIT_TOLERANCE), 0.0, 0.0]])
    fields, why = torque_limit_report(inside, limits, NAMES)
    assert why == "" and 0 < fields["max_torque_limit_violation"] < 1e-6
    beyond = np.array([[9.0, 0.5, -0.15, 0.0]])
    fields, why = torque_limit_report(beyond, limits, NAMES)
    assert fields["max_torque_limit_violation"] == pytest.approx(0.05)
    assert why.startswith("tau[2] (theta4_dot) reached 0.15, beyond its torque limit 0.1")


class _ConstantTorque(LeafSystem):
    """A user's own controller: a constant τ, neither clipped nor bounded."""

    def __init__(self, tau):
        super().__init__()
        self._tau = np.asarray(tau, float)
        self.DeclareVectorInputPort("reduced_state", 9)
        self.DeclareVectorOutputPort("actuation", len(self._tau), lambda context, out: out.SetFromVector(self._tau))


def _limited_paper(tmp_path, actuators: str):
    path = tmp_path / "paper_limited.yaml"
    path.write_text(bundled_robot_path("paper_5dof").read_text() + f"\nactuators: {actuators}\n")
    return path


def test_a_users_controller_beyond_the_torque_and_velocity_limits_is_reported(tmp_path):
    """τ4 = 0.05 N·m against a 0.01 limit spins θ4 past its 0.2 rad/s: both reported in their units, from the log."""
    robot = _limited_paper(tmp_path, "{torque_limits: [10, 10, 0.01, 10], velocity_limits: [1, 1, 0.2, 1]}")
    scenario = drake_mm.load_scenario("paper_5dof", f"{{robot: {robot}, duration: 1.0}}")
    loop = drake_mm.build_closed_loop(scenario, controller=_ConstantTorque([0.0, 0.0, 0.05, 0.0]))
    result = drake_mm.run_closed_loop(loop, replay=False)
    s, eta = result.summary, result.log["eta"]
    assert s["status"] == "limit_exceeded"
    assert s["max_torque_limit_violation"] == pytest.approx(0.04, rel=1e-12)
    assert np.abs(eta[:, 2]).max() > 0.3
    assert s["max_velocity_limit_violation"] == pytest.approx(np.max(np.abs(eta) - [1, 1, 0.2, 1]), rel=1e-12)
    assert "tau[2] (theta4_dot) reached 0.05, beyond its torque limit 0.01" in s["reason"]
    assert "eta[2] reached" in s["reason"]


def test_the_paper_example_holds_its_limits_and_says_zero(tmp_path):
    """Under the RAC, whose τ is clipped: 0 beyond the torque limits, exactly; no limits at all: 0 too."""
    robot = _limited_paper(tmp_path, "{torque_limits: [5, 0.3, 0.01, 0.005]}")
    limited = drake_mm.run_scenario(drake_mm.load_scenario("paper_5dof", f"{{robot: {robot}, duration: 2.0}}"),
                                    replay=False).summary
    assert limited["torque_saturation_time_s"] > 0   # the clip acted
    assert limited["max_torque_limit_violation"] == 0.0 and limited["status"] == "ok"
    free = drake_mm.run_scenario(drake_mm.load_scenario("paper_5dof", "{duration: 0.5}"), replay=False).summary
    assert free["max_torque_limit_violation"] == free["max_velocity_limit_violation"] == 0.0
    assert free["max_position_limit_violation"] == 0.0


def _lines_at(ax, value):
    """The horizontal limit lines of `ax` at y = value: (colour, line style)."""
    return [(line.get_color(), line.get_linestyle()) for line in ax.get_lines()
            if len(set(line.get_ydata())) == 1 and line.get_ydata()[0] == value and len(line.get_xdata()) == 2
            and tuple(line.get_xdata()) == (0.0, 1.0)]


def test_the_plots_draw_the_limits_near_the_data_in_the_coordinates_colour():
    """q dashed at its finite position limits (none drawn for ±inf), η dotted at ± its limits; a limit
    far beyond the data (1000 against a curve within ±1) is not allowed to squash the curves."""
    from drake_mm.viz.plot_data import RunData
    from drake_mm.viz.plot_figures import actuators_figure, joints_figure
    t = np.linspace(0.0, 1.0, 50)
    q = np.column_stack([0.3 * t, 0.5 * np.sin(3 * t)])
    log = {"t": t, "q": q, "eta": q, "tau": q, "q_names": np.array(["a", "b"]), "q_units": np.array(["rad", "rad"]),
           "eta_names": np.array(["a_dot", "b_dot"]), "eta_units": np.array(["rad/s", "rad/s"]),
           "tau_units": np.array(["N·m", "N·m"]),
           "q_lower": np.array([-np.inf, -0.2]), "q_upper": np.array([0.35, np.inf]),
           "eta_limits": np.array([0.4, 1000.0])}
    run = RunData("run", log, {})
    ax = joints_figure([run]).axes[0]   # q [rad]
    colours = {line.get_label(): line.get_color() for line in ax.get_lines() if line.get_label() in ("a", "b")}
    assert _lines_at(ax, 0.35) == [(colours["a"], "--")] and _lines_at(ax, -0.2) == [(colours["b"], "--")]
    assert len([line for line in ax.get_lines() if line.get_linestyle() == "--"]) == 2   # no line at ±inf
    ax = actuators_figure([run]).axes[0]   # η [rad/s]
    assert _lines_at(ax, 0.4) and _lines_at(ax, -0.4)
    assert ax.get_ylim()[1] < 2.0   # 1000 is off the axes, not on a squashed one


def test_a_run_writes_its_position_limits_for_the_plots(tmp_path):
    from drake_mm.description.paths import bundled_robot_path
    row = "  - {name: theta4, type: revolute,  alpha: 0,     a: 150, theta: 0,     d: 0}"
    robot = tmp_path / "paper_theta4.yaml"
    robot.write_text(bundled_robot_path("paper_5dof").read_text().replace(
        row, row.replace("d: 0}", "d: 0, limits: [-1.0, 0.35]}")))
    result = drake_mm.run_scenario(drake_mm.load_scenario("paper_5dof", f"{{robot: {robot}, duration: 0.2}}"),
                                   tmp_path / "out", replay=False)
    with np.load(tmp_path / "out" / "log.npz") as log:
        assert log["q_upper"][3] == 0.35 and log["q_lower"][3] == -1.0 and np.isinf(log["q_upper"][:3]).all()
        assert "eta_limits" not in log.files   # the paper robot's actuators have none
    assert "joints.png" in result.summary["files"]

"""The wheels of a differential-drive base turn in Meshcat as the base drives and turns."""

import numpy as np
from pydrake.systems.analysis import Simulator

from drake_mm.constraints import DifferentialDrive
from drake_mm.meshcat_setup import start_meshcat
from drake_mm.scenario import load_scenario
from drake_mm.station import build_station, set_initial_state
from drake_mm.wheel_visualizer import PATH


def test_wheel_angles_integrate_the_wheel_rates():
    meshcat = start_meshcat(port=0, quiet=True)
    station = build_station(load_scenario("paper_5dof", "{initial_velocities: [0.3, 0.5, 0, 0]}"), meshcat)
    wheels = station.systems["wheels"]
    simulator = Simulator(station.diagram)
    context = simulator.get_mutable_context()
    set_initial_state(station, context)
    left_path = f"{PATH}/left"
    before = meshcat._GetPackedTransform(left_path)
    simulator.AdvanceTo(2.0)
    angles = wheels.wheel_angles(wheels.GetMyContextFromRoot(context))
    # Reference: ∫ ω dt of the logged η by the trapezoid rule (the visualizer integrates at 64 Hz).
    log = station.loggers["estimated_state"].FindLog(context)
    t, eta = log.sample_times(), log.data().T[:, 5:]
    base = station.robot.description.base
    rates = np.array([DifferentialDrive.wheel_speeds(e, base.wheel_radius, base.axle_track) for e in eta])
    expected = np.array([np.trapezoid(rates[:, k], t) for k in range(2)])
    assert np.all(np.abs(expected) > 1.0)                          # both wheels really turned
    np.testing.assert_allclose(angles, expected, rtol=0.03, atol=0.02)
    assert abs(angles[0] - angles[1]) > 0.5                        # the base turned: the wheels differ
    assert meshcat.HasPath(left_path) and meshcat.HasPath(f"{PATH}/right")
    assert meshcat._GetPackedTransform(left_path) != before        # drawn where the base went


def test_no_wheels_without_meshcat_or_wheel_geometry():
    assert "wheels" not in build_station(load_scenario("paper_5dof", "{duration: 1.0}")).systems

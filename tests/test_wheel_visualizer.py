"""The wheels of a differential-drive base turn in Meshcat as the base drives and turns."""

import numpy as np

from drake_mm.model.constraints import DifferentialDrive
from drake_mm.viz.meshcat import start_meshcat
from drake_mm.scenario.loading import load_scenario
from drake_mm.sim.run import run_scenario
from drake_mm.viz.viewer import WHEELS_PATH, wheel_angles


def test_wheel_angles_integrate_the_wheel_rates():
    # Constant η: each wheel turns at its constant rate, so its angle is ω t exactly.
    t = np.linspace(0.0, 2.0, 9)
    eta = np.tile([0.3, 0.5, 0.0, 0.0], (len(t), 1))
    r, b = 0.0975, 0.33
    omega = np.array(DifferentialDrive.wheel_speeds(eta[0], r, b))
    np.testing.assert_allclose(wheel_angles(t, eta, r, b), np.outer(t, omega), rtol=1e-14, atol=1e-14)


def test_replay_turns_the_wheels_where_the_base_went():
    meshcat = start_meshcat(port=0, quiet=True)
    result = run_scenario(load_scenario("paper_5dof", "{duration: 2.0, initial_velocities: [0.3, 0.5, 0, 0]}"),
                          meshcat=meshcat)
    log = result.log
    angles = wheel_angles(log["t"], log["eta"], 0.0975, 0.381)[-1]
    np.testing.assert_allclose(log["wheel_speeds"][0], DifferentialDrive.wheel_speeds(log["eta"][0], 0.0975, 0.381))
    assert np.all(np.abs(angles) > 1.0) and abs(angles[0] - angles[1]) > 0.5   # both turned, differently
    assert meshcat.HasPath(f"{WHEELS_PATH}/left") and meshcat.HasPath(f"{WHEELS_PATH}/right")
    left, right = (np.frombuffer(meshcat._GetPackedTransform(f"{WHEELS_PATH}/{side}"), np.uint8)
                   for side in ("left", "right"))
    assert len(left) > 0 and not np.array_equal(left, right)     # drawn at the end pose, turned differently

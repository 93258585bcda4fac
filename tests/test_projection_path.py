"""ConstraintProjection's drift-corrected force is one kernel call (kernels.constraint_force with
ρ) and equals the formula assembled from its parts; the per-step drift rate reads the state only."""

import numpy as np
from pydrake.systems.analysis import Simulator

from drake_mm import kernels
from drake_mm.systems.projection import ConstraintProjection


def test_the_one_call_drift_corrected_force_equals_the_formula_from_its_parts(paper_robot, plant_and_model, rng):
    plant, plant_model = plant_and_model
    projection = ConstraintProjection(plant, plant_model, stabilization=20.0)
    c = paper_robot.constraint
    for _ in range(5):
        q = rng.uniform(-1, 1, 5)
        qdot = c.configuration_kinematics(q) @ rng.uniform(-1, 1, 4) + rng.uniform(-1e-3, 1e-3, 5)
        D, h, tau, rho = paper_robot.mass_matrix(q), paper_robot.coriolis(q, qdot), rng.uniform(-1, 1, 4), \
            rng.uniform(-1e-3, 1e-3, 1)
        parts = kernels.constraint_force_from(
            c.configuration_kinematics(q), c.constraint_matrix(q),
            kernels.base_vector(kernels.CONSTRAINT_RATE_TERM, c.code, c.wheelbase, q, qdot) + rho,
            20.0, qdot, D, h, tau)
        assert np.array_equal(projection.constraint_force(q, qdot, D, h, tau, rho), parts)
        without = kernels.constraint_force_from(c.configuration_kinematics(q), c.constraint_matrix(q),
                                                c.constraint_rate_term(q, qdot), 20.0, qdot, D, h, tau)
        assert np.array_equal(projection.constraint_force(q, qdot, D, h, tau), without)
        assert not np.array_equal(parts, without)   # ρ acts


def test_the_drift_rate_update_takes_the_residual_to_zero_over_the_expected_step(paper_robot, plant_and_model):
    """ρ = γ r / (e^{γĥ} − 1) with r = Aᵀq̇ read from the state input, ĥ the longer of the last two steps."""
    plant, plant_model = plant_and_model
    projection = ConstraintProjection(plant, plant_model, stabilization=20.0)
    context = projection.CreateDefaultContext()
    q = np.array([0.1, -0.2, 0.7, 0.3, -0.4])
    qdot = paper_robot.configuration_kinematics(q) @ np.array([0.2, 0.1, -0.3, 0.4]) + np.array([1e-4, 0, 0, 0, 0])
    projection.GetInputPort("state").FixValue(context, np.concatenate([q, qdot]))
    projection.GetInputPort("actuation").FixValue(context, np.zeros(4))
    context.SetDiscreteState(1, [0.3, 0.2])   # step starts 0.3 (last) and 0.2 (before): ĥ = max(0.1, 0.1)
    context.SetTime(0.35)                      # this step: 0.05 after the last start; ĥ = 0.1
    simulator = Simulator(projection, context)   # one step to 0.4: the per-step update at its start
    simulator.AdvanceTo(0.4)
    context = simulator.get_context()
    residual = paper_robot.constraint_residual(q, qdot)
    np.testing.assert_allclose(context.get_discrete_state(0).value(), residual * 20.0 / np.expm1(20.0 * 0.1),
                               rtol=1e-14)
    np.testing.assert_array_equal(context.get_discrete_state(1).value(), [0.35, 0.3])

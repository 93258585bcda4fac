"""The no-op DoCalcTimeDerivatives of systems without continuous state (drake_mm/systems/leaf_system.py)."""

import importlib
import inspect
import pkgutil

import numpy as np
import pytest
from pydrake.systems.framework import Diagram, LeafSystem

import drake_mm
from drake_mm.systems.leaf_system import LeafSystemWithoutContinuousState
from drake_mm.scenario.loading import load_scenario
from drake_mm.station.closed_loop import build_closed_loop


def _leaf_system_classes():
    for info in pkgutil.walk_packages(drake_mm.__path__, "drake_mm."):   # every layer's modules
        if info.name.endswith(".__main__"):   # runs the command when imported
            continue
        module = importlib.import_module(info.name)
        for _, cls in inspect.getmembers(module, inspect.isclass):
            if issubclass(cls, LeafSystem) and cls.__module__ == module.__name__:
                yield cls


def test_every_python_system_defines_its_derivatives():
    """pydrake looks up a Python DoCalcTimeDerivatives on every derivative evaluation; a missing one
    costs a failed lookup through an exception (~3 µs per system). Every drake_mm LeafSystem defines it:
    its own (continuous state) or the no-op of LeafSystemWithoutContinuousState."""
    classes = list(_leaf_system_classes())
    assert {c.__name__ for c in classes} >= {
        "ModelAtStateEvaluator", "ConstraintProjection", "ReducedInverseDynamicsController",
        "ResolvedAccelerationController",
        "PriorityResolvedAccelerationController", "TaskReferenceSource", "ReducedOrderPlant",
        "TeleopReference"}
    for cls in classes:
        owner = next(k for k in cls.__mro__ if "DoCalcTimeDerivatives" in vars(k))
        assert owner is not LeafSystem, f"{cls.__name__} has no Python DoCalcTimeDerivatives"


@pytest.mark.parametrize("formulation", ["projection", "reduced"])
def test_stateless_systems_in_the_station_use_the_no_op(formulation):
    station = build_closed_loop(load_scenario("paper_5dof", f"{{formulation: {formulation}}}"))
    context = station.diagram.CreateDefaultContext()
    python_systems = [s for s in _leaf_systems(station.diagram) if type(s).__module__.startswith("drake_mm.")]
    assert len(python_systems) >= 5
    for system in python_systems:
        if system.num_continuous_states() == 0:
            assert isinstance(system, LeafSystemWithoutContinuousState), type(system).__name__
        sub = system.GetMyContextFromRoot(context)
        assert system.EvalTimeDerivatives(sub).size() == system.num_continuous_states()


def _leaf_systems(diagram):
    """Every leaf system inside `diagram`, through its sub-diagrams (the station, the controller)."""
    for system in diagram.GetSystems():
        if isinstance(system, Diagram):
            yield from _leaf_systems(system)
        else:
            yield system


def test_declaring_continuous_state_is_refused():
    class Broken(LeafSystemWithoutContinuousState):
        def __init__(self):
            super().__init__()
            self.DeclareContinuousState(1)

    with pytest.raises(TypeError, match="derive from LeafSystem"):
        Broken()


def _derivatives(formulation, x_of):
    station = build_closed_loop(load_scenario("paper_5dof", f"{{formulation: {formulation}}}"))
    context = station.diagram.CreateDefaultContext()
    station.set_initial_state(context)
    context.SetTime(1.3)
    context.SetContinuousState(x_of(station))
    return station, station.diagram.EvalTimeDerivatives(context).CopyToVector()


def test_closed_loop_derivatives_match_the_error_dynamics_in_both_formulations(paper_robot):
    """At one (q, η) on the constraint, the projection diagram's q̈ equals S η̇ + Ṡη of the reduced
    diagram, and η̇ imposes ë + K1 ė + K0 e = 0 (B η̇ + Ḃη = r̈_d + K1 ė + K0 e, Robot API terms)."""
    q = np.array([0.3, -0.2, 0.4, 0.5, -0.6])
    eta = np.array([0.2, 0.1, -0.3, 0.25])
    S = paper_robot.configuration_kinematics(q)
    station, xdot_reduced = _derivatives("reduced", lambda s: np.concatenate([q, eta]))
    _, xdot_plant = _derivatives("projection", lambda s: np.concatenate([q, S @ eta]))
    n = paper_robot.num_positions
    eta_dot = xdot_reduced[n:]
    np.testing.assert_allclose(xdot_reduced[:n], S @ eta, atol=1e-15)
    np.testing.assert_allclose(xdot_plant[:n], S @ eta, atol=1e-15)
    Sdot_eta = paper_robot.constraint.configuration_kinematics_rate(q, eta)
    np.testing.assert_allclose(xdot_plant[n:], S @ eta_dot + Sdot_eta, atol=1e-12)

    r_d, rdot_d, rddot_d = station.reference.evaluate(1.3, 0)
    B = paper_robot.posture_kinematics(q)
    e = paper_robot.task_error(r_d, paper_robot.task_pose(q))
    edot = rdot_d - B @ eta
    c = station.scenario.controller
    w = rddot_d + np.asarray(c.K1) * edot + np.asarray(c.K0) * e
    np.testing.assert_allclose(B @ eta_dot + paper_robot.posture_kinematics_bias(q, eta), w, atol=1e-12)

"""The Pinocchio + solve_ivp peer computes the same closed loop as drake_mm."""

import numpy as np
import pytest

import drake_mm
from drake_mm.model.loader import load_description
from drake_mm.scenario.loading import load_scenario, with_overrides
from drake_mm.sim.run import run_scenario
from drake_mm.station.closed_loop import build_closed_loop

pin = pytest.importorskip("pinocchio")   # the `bench` extra; setup.sh and CI install it
pytest.importorskip("scipy")
from drake_mm.benchmarks.peer_pinocchio import PinocchioClosedLoop, build_pinocchio_model  # noqa: E402 (after the skips)


def _random_states(count, seed=7):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        q = rng.uniform(-np.pi, np.pi, 5)
        q[:2] = rng.uniform(-2, 2, 2)
        yield q, rng.uniform(-1, 1, 5), rng.uniform(-1, 1, 4)


@pytest.fixture(scope="module")
def scenario():
    return load_scenario("paper_5dof", "{formulation: reduced}")


@pytest.fixture(scope="module")
def peer(scenario):
    return PinocchioClosedLoop(load_description(scenario.robot), scenario)


def test_model_terms_match_drake():
    model, ee = build_pinocchio_model(load_description("paper_5dof"))
    data = model.createData()
    robot = drake_mm.load_robot("paper_5dof")
    worst = np.zeros(3)
    for q, qdot, _ in _random_states(5):
        D = pin.crba(model, data, q)
        D = np.triu(D) + np.triu(D, 1).T
        h = pin.nonLinearEffects(model, data, q, qdot)
        pin.framesForwardKinematics(model, data, q)
        X_WE = robot.end_effector_pose(q)
        errs = [np.abs(D - robot.mass_matrix(q)).max(),
                np.abs(h - (robot.coriolis(q, qdot) + robot.gravity(q))).max(),
                np.abs(data.oMf[ee].translation - X_WE.translation()).max()]
        worst = np.maximum(worst, errs)
        assert np.allclose(data.oMf[ee].rotation, X_WE.rotation().matrix(), atol=1e-10, rtol=0)
    print("max |ΔD|, |Δ(Cq̇+g)|, |Δp_WE|:", worst)
    assert np.all(worst < 1e-10), worst


def test_task_pose_matches_drake(peer):
    robot = drake_mm.load_robot("paper_5dof")
    for q, _, _ in _random_states(5):
        np.testing.assert_allclose(peer.task_pose(q), robot.task_pose(q), atol=1e-12, rtol=0)


def test_rhs_matches_drake_closed_loop(scenario, peer):
    station = build_closed_loop(scenario)
    reduced, source = station.station.GetSubsystemByName("reduced_plant"), station.reference
    ctx = station.diagram.CreateDefaultContext()
    rng = np.random.default_rng(3)
    worst = 0.0
    # Times during and after the line (it runs over [0, 5) s); the last two states are
    # near the singularity θ4 = π/2, θ5 = 0 (σ_min(B) ≈ 1.2e-3 and 0.012), where the
    # damped least squares is active.
    states = list(_random_states(6, seed=11))
    states += [(np.array([0.3, -0.2, 0.4, np.pi / 2 + 0.01, 0.01]), None, np.array([0.2, -0.3, 0.5, 0.1])),
               (np.array([-0.5, 1.0, 2.0, np.pi / 2 - 0.1, 0.1]), None, np.array([-0.4, 0.2, 0.3, -0.6]))]
    for (q, _, eta), t in zip(states, [0.3, 1.7, 2.5, 4.2, 6.0, 9.1, 3.3, 7.5]):
        eta = eta * rng.uniform(0.1, 2.0)
        reduced.set_initial_state(reduced.GetMyMutableContextFromRoot(ctx), q, eta)
        ctx.SetTime(t)
        source.GetMyMutableContextFromRoot(ctx).SetDiscreteState([source.segment_at(t)])
        xdot_drake = reduced.EvalTimeDerivatives(reduced.GetMyContextFromRoot(ctx)).CopyToVector()
        xdot_peer = peer.rhs(t, np.concatenate([q, eta]))
        err = np.abs(xdot_peer - xdot_drake).max() / max(1.0, np.abs(xdot_drake).max())
        worst = max(worst, err)
    print("max relative |Δẋ|:", worst)
    assert worst < 1e-9


def test_short_run_matches_drake(scenario, peer):
    short = with_overrides(scenario, duration=2.0)
    drake_result = run_scenario(short).summary
    assert drake_result["status"] == "ok"
    peer_short = PinocchioClosedLoop(load_description(short.robot), short)
    result = peer_short.run(rtol=1e-8, atol=1e-8, t_eval=np.linspace(0.0, 2.0, 201))
    print("final task error drake:", drake_result["final_task_error"], "peer:", result["final_task_error"])
    np.testing.assert_allclose(result["final_task_error"], drake_result["final_task_error"], atol=1e-6, rtol=0)
    assert result["peak_task_error_norm"] == pytest.approx(drake_result["peak_task_error_norm"], abs=1e-6)
    assert result["nfev"] > 0 and result["wall_time_s"] > 0

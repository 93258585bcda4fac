"""Each LeafSystem with fixed inputs against an independent oracle: the paper's closed form
(paper_by_hand), a KKT solve, the plant's own forward dynamics."""

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from conftest import along, evaluate, random_state, random_states, reduced_derivatives
from paper_by_hand import hand_B, hand_S, hand_end_effector, hand_mass_matrix

from drake_mm.scenario.controller_config import ControllerConfig
from drake_mm.systems.controllers import ReducedInverseDynamicsController, ResolvedAccelerationController
from drake_mm.systems.model_at_state import ModelAtStateEvaluator
from drake_mm.systems.projection import ConstraintProjection
from drake_mm.systems.reduced_plant import ReducedOrderPlant


def _kkt_force(robot, q, qdot, tau, gamma):
    """S τ + A λ from the saddle-point system [[D, −A], [Aᵀ, 0]] [q̈; λ] = [S τ − h; −Ȧᵀq̇ − γAᵀq̇]."""
    D = robot.mass_matrix(q)
    h = robot.coriolis(q, qdot) + robot.gravity(q)
    A, S = robot.constraint_matrix(q), robot.configuration_kinematics(q)
    Adot = along(robot.constraint_matrix, q, qdot)
    n, k = A.shape
    K = np.block([[D, -A], [A.T, np.zeros((k, k))]])
    rhs = np.concatenate([S @ tau - h, -Adot.T @ qdot - gamma * A.T @ qdot])
    sol = np.linalg.solve(K, rhs)
    return S @ tau + A @ sol[n:], sol[:n]


def _plant_accelerations(plant, q, qdot, force):
    """v̇ of the MultibodyPlant's own forward dynamics at (q, q̇) under the generalized force."""
    pc = plant.CreateDefaultContext()
    plant.SetPositionsAndVelocities(pc, np.concatenate([q, qdot]))
    plant.get_applied_generalized_force_input_port().FixValue(pc, force)
    return plant.EvalTimeDerivatives(pc).CopyToVector()[plant.num_positions():]


@pytest.mark.parametrize("violate", [False, True])
def test_constraint_projection_matches_saddle_point_solution(paper_robot, plant_and_model, rng, violate):
    plant, plant_model = plant_and_model
    gamma = 7.0
    system = ConstraintProjection(plant, plant_model, stabilization=gamma)
    ctx = system.CreateDefaultContext()
    for q, eta in random_states(rng, paper_robot, 5):
        qdot = paper_robot.configuration_kinematics(q) @ eta
        if violate:   # a state off the constraint: the drift correction must act
            qdot = qdot + 0.1 * paper_robot.constraint_matrix(q)[:, 0]
        tau = rng.uniform(-3, 3, 4)
        force = evaluate(system, ctx, "generalized_force", state=np.concatenate([q, qdot]), actuation=tau)
        expected, qddot = _kkt_force(paper_robot, q, qdot, tau, gamma)
        np.testing.assert_allclose(force, expected, atol=1e-10)
        # And the plant's own forward dynamics under that force keep d/dt(Aᵀq̇) = −γ Aᵀq̇.
        vdot = _plant_accelerations(plant, q, qdot, force)
        A = paper_robot.constraint_matrix(q)
        Adot = along(paper_robot.constraint_matrix, q, qdot)
        np.testing.assert_allclose(A.T @ vdot + Adot.T @ qdot, -gamma * A.T @ qdot, atol=1e-9)


def _paper_model(q, eta):
    """ModelAtState of the paper robot, none of it from drake_mm: r, B (eq. 4-6) and S (eq. 13) in
    the paper's closed form, D from Table 2 by hand (paper_by_hand), h = C q̇ from D's
    Christoffel identity C q̇ = Ḋ q̇ − ½ ∂(q̇ᵀDq̇)/∂q (g = 0 on the flat floor), Ṡη and Ḃη by central
    differences of S and B along q̇ = S η. Returns a dict keyed like ModelAtState' fields."""
    S = hand_S(q)
    qdot = S @ eta
    D = hand_mass_matrix(q)
    grad_kinetic = np.array([along(lambda x: qdot @ hand_mass_matrix(x) @ qdot, q, e) for e in np.eye(5)])
    h = along(hand_mass_matrix, q, qdot) @ qdot - 0.5 * grad_kinetic
    return {"q": q, "qdot": qdot, "eta": eta, "S": S, "Sdot_eta": along(hand_S, q, qdot) @ eta, "D": D, "h": h,
            "r": np.array([*hand_end_effector(q)[:2], q[2] + q[3] + q[4]]), "B": hand_B(q),
            "Bdot_eta": along(hand_B, q, qdot) @ eta}


def _paper_reduced(expected):
    """(M, m) of eq. 8 from the independent values, in numpy."""
    S, D = expected["S"], expected["D"]
    return S.T @ D @ S, S.T @ (D @ expected["Sdot_eta"] + expected["h"])


@pytest.mark.parametrize("kind", ["plant", "reduced"])
def test_model_evaluator_matches_the_paper_closed_form(paper_robot, plant_and_model, rng, kind):
    plant, plant_model = plant_and_model
    system = ModelAtStateEvaluator(plant, plant_model, kind)
    ctx = system.CreateDefaultContext()
    for q, eta in random_states(rng, paper_robot, 3):
        expected = _paper_model(q, eta)
        rates = expected["qdot"] if kind == "plant" else eta
        system.GetInputPort("state").FixValue(ctx, np.concatenate([q, rates]))
        np.testing.assert_allclose(system.GetOutputPort("reduced_state").Eval(ctx), np.concatenate([q, eta]),
                                   atol=1e-14)
        v = system.GetOutputPort("model_at_state").Eval(ctx).values
        for name, value in expected.items():
            np.testing.assert_allclose(getattr(v, name), value, atol=1e-8, err_msg=f"{kind}: {name}")
        for got, want, name in zip(v.reduced(), _paper_reduced(expected), ("M", "m")):
            np.testing.assert_allclose(got, want, atol=1e-8, err_msg=f"{kind}: {name}")


def test_shared_model_values_are_the_ones_used(paper_robot, plant_and_model, rng):
    """A controller reading the ModelAtStateEvaluator's values computes eq. 9 from them, not from its own
    state input: shared values of another state give that state's τ."""
    plant, plant_model = plant_and_model
    evaluator = ModelAtStateEvaluator(plant, plant_model, "reduced")
    ectx = evaluator.CreateDefaultContext()
    (q, eta), (q_other, eta_other) = random_state(rng, paper_robot), random_state(rng, paper_robot)
    shared = evaluate(evaluator, ectx, "model_at_state", state=np.concatenate([q_other, eta_other]))   # holds .values
    a = rng.uniform(-1, 1, 4)

    def eq9(q, eta):
        expected = _paper_model(q, eta)
        M, m = _paper_reduced(expected)
        S = expected["S"]
        return np.linalg.solve(S.T @ S, m + M @ a)

    idc = ReducedInverseDynamicsController(plant, plant_model)
    ctx = idc.CreateDefaultContext()
    tau = evaluate(idc, ctx, "actuation", reduced_state=np.concatenate([q, eta]), desired_acceleration=a)
    np.testing.assert_allclose(tau, eq9(q, eta), atol=1e-8)
    idc.GetInputPort("model_at_state").FixValue(ctx, AbstractValue.Make(shared))
    np.testing.assert_allclose(idc.GetOutputPort("actuation").Eval(ctx), eq9(q_other, eta_other), atol=1e-8)


def test_reduced_plant_derivatives_match_eq8_and_the_constrained_plant(paper_robot, plant_and_model, rng):
    plant, plant_model = plant_and_model
    reduced = ReducedOrderPlant(plant, plant_model)
    ctx = reduced.CreateDefaultContext()
    projection = ConstraintProjection(plant, plant_model, stabilization=0.0)
    pctx = projection.CreateDefaultContext()
    for q, eta in random_states(rng, paper_robot, 5):
        tau = rng.uniform(-3, 3, 4)
        xdot = reduced_derivatives(reduced, ctx, q, eta, tau)
        S = paper_robot.configuration_kinematics(q)
        M, m = paper_robot.reduced_mass_matrix(q), paper_robot.reduced_bias(q, eta)
        eta_dot = np.linalg.solve(M, S.T @ S @ tau - m)
        np.testing.assert_allclose(xdot[:5], S @ eta, atol=1e-15)
        np.testing.assert_allclose(xdot[5:], eta_dot, atol=1e-10)
        # Two formulations, one motion: q̈ of the plant under S τ + A λ equals d/dt (S η).
        qdot = S @ eta
        force = evaluate(projection, pctx, "generalized_force", state=np.concatenate([q, qdot]), actuation=tau)
        qddot = _plant_accelerations(plant, q, qdot, force)
        Sdot_eta = along(paper_robot.configuration_kinematics, q, qdot) @ eta
        np.testing.assert_allclose(qddot, Sdot_eta + S @ eta_dot, atol=1e-8)
        np.testing.assert_allclose(reduced.GetOutputPort("plant_state").Eval(ctx), np.concatenate([q, qdot]))


def test_inverse_dynamics_cancels_the_reduced_dynamics(paper_robot, plant_and_model, rng):
    plant, plant_model = plant_and_model
    idc, reduced = ReducedInverseDynamicsController(plant, plant_model), ReducedOrderPlant(plant, plant_model)
    ctx, rctx = idc.CreateDefaultContext(), reduced.CreateDefaultContext()
    for q, eta in random_states(rng, paper_robot, 5):
        a = rng.uniform(-2, 2, 4)
        tau = evaluate(idc, ctx, "actuation", reduced_state=np.concatenate([q, eta]), desired_acceleration=a)
        S = paper_robot.configuration_kinematics(q)
        expected = np.linalg.solve(S.T @ S, paper_robot.reduced_bias(q, eta) + paper_robot.reduced_mass_matrix(q) @ a)
        np.testing.assert_allclose(tau, expected, atol=1e-12)                       # eq. 9
        np.testing.assert_allclose(reduced_derivatives(reduced, rctx, q, eta, tau)[5:], a, atol=1e-9)  # η̇ = a


def _rac(plant, plant_model, q0, **null):
    config = ControllerConfig(K0=[16.0, 9.0, 4.0], K1=[8.0, 7.0, 5.0])
    for key, value in null.items():
        setattr(config.null_space, key, value)
    return ResolvedAccelerationController(plant, plant_model, config, q0)


def test_rac_imposes_the_error_dynamics(paper_robot, plant_and_model, rng):
    """B a + Ḃη = r̈_d + K1 ė + K0 e (eq. 10-11) whenever B has full row rank."""
    plant, plant_model = plant_and_model
    for objective in ("none", "posture", "manipulability"):
        rac = _rac(plant, plant_model, np.zeros(5), objective=objective)
        ctx = rac.CreateDefaultContext()
        for q, eta in random_states(rng, paper_robot, 4):
            q[3] = rng.uniform(-1.0, 1.0)   # away from cos θ4 = 0
            ref = rng.uniform(-1, 1, 9)
            a = evaluate(rac, ctx, "desired_acceleration", reduced_state=np.concatenate([q, eta]), task_reference=ref)
            B = paper_robot.posture_kinematics(q)
            e = paper_robot.task_error(ref[:3], paper_robot.task_pose(q))
            edot = ref[3:6] - B @ eta
            w = ref[6:] + np.array([8.0, 7.0, 5.0]) * edot + np.array([16.0, 9.0, 4.0]) * e
            np.testing.assert_allclose(B @ a + paper_robot.posture_kinematics_bias(q, eta), w, atol=1e-10,
                                       err_msg=objective)
            if objective == "none":   # only damping in the null space: a = B⁺ w' − N k_d η
                N = np.eye(4) - np.linalg.pinv(B) @ B
                a_expected = np.linalg.pinv(B) @ (w - paper_robot.posture_kinematics_bias(q, eta)) - N @ (10.0 * eta)
                np.testing.assert_allclose(a, a_expected, atol=1e-10)


def test_rac_null_space_objectives(paper_robot, plant_and_model):
    """At rest on the reference only the null-space motion acts: a = N k ∇_η w with N = I − B⁺B,
    ∇_η = Sᵀ ∇_q and w = −½|q_arm − q_pref|² (posture: k ∇_η w = −k Sᵀ(q − q_pref), arm rows) or √det(BBᵀ)
    (manipulability: its gradient by central differences), all from the paper's closed form."""
    plant, plant_model = plant_and_model
    q = np.array([0.0, 0.0, 0.2, 0.9, 0.4])
    q_pref = np.array([0, 0, 0, 0.3, 0.4])
    gain = 25.0   # NullSpaceConfig's default
    ref_here = np.concatenate([paper_robot.task_pose(q), np.zeros(6)])
    B, S = hand_B(q), hand_S(q)
    N = np.eye(4) - np.linalg.pinv(B) @ B

    def manipulability(x):
        Bx = hand_B(x)
        return np.sqrt(np.linalg.det(Bx @ Bx.T))

    arm_offset = np.concatenate([np.zeros(3), q[3:] - q_pref[3:]])   # w sees the arm joints only
    gradients = {"posture": -S.T @ arm_offset,
                 "manipulability": S.T @ np.array([along(manipulability, q, e) for e in np.eye(5)])}
    for objective, gradient in gradients.items():
        rac = _rac(plant, plant_model, q_pref, objective=objective, damping=0.0)
        ctx = rac.CreateDefaultContext()
        a = evaluate(rac, ctx, "desired_acceleration",
                     reduced_state=np.concatenate([q, np.zeros(4)]), task_reference=ref_here)
        assert np.linalg.norm(N @ gradient) > 1e-2, objective   # a motion to see
        np.testing.assert_allclose(a, gain * N @ gradient, atol=1e-8, err_msg=objective)


def test_rac_damped_least_squares_near_singularity(paper_robot, plant_and_model):
    """At cos θ4 = 0, B loses rank: the damped inverse stays bounded where B⁺ explodes."""
    plant, plant_model = plant_and_model
    rac = _rac(plant, plant_model, np.zeros(5), objective="none")
    q = np.array([0.0, 0.0, 0.0, np.pi / 2 - 1e-7, 0.3])
    B = paper_robot.posture_kinematics(q)
    assert np.linalg.svd(B, compute_uv=False)[-1] < 1e-6
    B_sharp, N, lam2 = rac.damped_inverse(B)
    assert lam2 == pytest.approx(0.05**2, rel=1e-3)
    assert np.linalg.norm(B_sharp) < 1 / 0.05
    np.testing.assert_allclose(B @ N, 0.0, atol=1e-12)
    # Away from the singularity no damping acts and B# = B⁺.
    B = paper_robot.posture_kinematics(np.array([0, 0, 0, 0.3, 0.3]))
    B_sharp, _, lam2 = rac.damped_inverse(B)
    assert lam2 == 0.0
    np.testing.assert_allclose(B_sharp, np.linalg.pinv(B), atol=1e-12)


@pytest.mark.parametrize("p", [1, 2, 3, 4, 6])
def test_small_cholesky_matches_numpy(p, rng):
    from drake_mm.kernels import cholesky, cholesky_solve, spd_solve
    A = rng.standard_normal((p, p + 2))
    G, b = A @ A.T, rng.standard_normal(p)
    L, det = cholesky(G)
    np.testing.assert_allclose(L @ L.T, G, atol=1e-13)
    assert det == pytest.approx(np.linalg.det(G), rel=1e-12)
    np.testing.assert_allclose(cholesky_solve(L, b), np.linalg.solve(G, b), atol=1e-12)
    G[0, 0] = -1.0   # not positive definite
    assert cholesky(G)[1] == 0.0
    with pytest.raises(ValueError, match="positive definite"):
        spd_solve(G, b)

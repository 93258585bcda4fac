"""The compiled kernels (drake_mm/kernels/__init__.py) against independent references: exact derivatives
through AutoDiffXd, the plant's own translational/rotational Jacobians and bias accelerations,
the Robot API's M and m (CalcBiasTerm + gravity), the KKT saddle-point solve, numpy's SVD."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import evaluate, reduced_derivatives
from pydrake.autodiffutils import AutoDiffXd, ExtractGradient, ExtractValue, InitializeAutoDiff
from pydrake.multibody.tree import JacobianWrtVariable

import drake_mm
from drake_mm.model.plant_model import PlantModel
from drake_mm import kernels
from drake_mm.model.constraints import CustomConstraint
from drake_mm.scenario.controller_config import ControllerConfig
from drake_mm.systems.controllers import ReducedInverseDynamicsController, ResolvedAccelerationController
from drake_mm.systems.model_at_state import ModelAtStateEvaluator
from drake_mm.systems.projection import ConstraintProjection
from drake_mm.systems.reduced_plant import ReducedOrderPlant

ROBOTS = ["paper_5dof", "puma560_diffdrive", "puma560_omni", "car_like_6dof"]
_kV = JacobianWrtVariable.kV


@pytest.fixture(scope="module", params=ROBOTS)
def robot(request):
    return drake_mm.load_robot(request.param)


def _states(robot, rng, count=4):
    for _ in range(count):
        q = rng.uniform(-1.0, 1.0, robot.num_positions)
        q[:2] = rng.uniform(-2, 2, 2)
        yield q, rng.uniform(-1, 1, robot.num_actuators)


def _along(fun, q, qdot):
    """d/dt fun(q(t)) at q̇, exact: fun evaluated on AutoDiffXd q seeded with q̇."""
    q_ad = np.array([AutoDiffXd(qi, [vi]) for qi, vi in zip(q, qdot)], dtype=object)
    out = np.asarray(fun(q_ad), dtype=object)
    return np.vectorize(lambda x: x.derivatives()[0] if isinstance(x, AutoDiffXd) and x.derivatives().size
                        else 0.0, otypes=[float])(out)


def test_base_kinds_rates_are_the_exact_derivatives(robot, rng):
    """Ṡη = (dS/dt) η and Ȧᵀq̇ = (dA/dt)ᵀ q̇ along q̇ = S η, through AutoDiff of the same A, S
    (the rate formulas are separate code from A and S); AᵀS = 0; η(S η) = η."""
    c = robot.constraint
    for q, eta in _states(robot, rng):
        S, A = c.configuration_kinematics(q), c.constraint_matrix(q)
        qdot = S @ eta
        np.testing.assert_allclose(A.T @ S, 0.0, atol=1e-15)
        np.testing.assert_allclose(c.configuration_kinematics_rate(q, eta),
                                   _along(c.configuration_kinematics, q, qdot) @ eta, atol=1e-12)
        np.testing.assert_allclose(c.constraint_rate_term(q, qdot),
                                   _along(c.constraint_matrix, q, qdot).T @ qdot, atol=1e-12)
        np.testing.assert_allclose(c.actuator_velocities(q, qdot), eta, atol=1e-14)
        np.testing.assert_allclose(c.configuration_velocities(q, eta), qdot, atol=1e-15)
        # The object path (py_func) is the same source: equal to the compiled one.
        q_obj = q.astype(object)
        np.testing.assert_allclose(c.configuration_kinematics(q_obj).astype(float), S, atol=0)
        np.testing.assert_allclose(c.constraint_matrix(q_obj).astype(float), A, atol=0)


def _reference_jacobians(robot, q, qdot):
    """(J, J̇q̇) from the plant's translational and rotational calls (not the spatial ones)."""
    p, ctx, t = robot.plant, robot.plant.CreateDefaultContext(), robot.plant_model
    p.SetPositions(ctx, q)
    p.SetVelocities(ctx, qdot)
    o, W = np.zeros(3), p.world_frame()
    Jv = p.CalcJacobianTranslationalVelocity(ctx, _kV, t.ee, o, W, W)
    Jw = p.CalcJacobianAngularVelocity(ctx, _kV, t.ee, W, W)
    av = p.CalcBiasTranslationalAcceleration(ctx, _kV, t.ee, o, W, W)[:, 0]
    aw = p.CalcBiasSpatialAcceleration(ctx, _kV, t.ee, o, W, W).rotational()
    if t.task_kind == "pose":
        return np.vstack([Jv, Jw]), np.concatenate([av, aw])
    if t.task_kind == "planar_posture":
        return np.vstack([Jv[:2], t.yaw_signs]), np.array([av[0], av[1], 0.0])
    return Jv, av


def test_model_kinematics_against_the_plant_and_autodiff(robot, rng):
    """B = J S and Ḃη from the evaluator's kernel against the plant's translational/rotational
    Jacobians, and Ḃη against d/dt (B(q)) η through the AutoDiff plant; r against the pose."""
    ad_plant = robot.plant.ToAutoDiffXd()
    ad_plant_model = PlantModel(ad_plant, robot.handles, robot.description)
    ad_ctx = ad_plant.CreateDefaultContext()
    pc = robot.plant.CreateDefaultContext()
    for q, eta in _states(robot, rng, 3):
        S = robot.configuration_kinematics(q)
        qdot = S @ eta
        robot.plant.SetPositions(pc, q)
        robot.plant.SetVelocities(pc, qdot)
        v = robot.plant_model.evaluate(pc, q, qdot)
        J, Jdot_qdot = _reference_jacobians(robot, q, qdot)
        np.testing.assert_allclose(v.eta, eta, atol=1e-14)
        np.testing.assert_allclose(robot.plant_model.task_jacobian(pc), J, atol=1e-14)
        np.testing.assert_allclose(v.B, J @ S, atol=1e-13)
        np.testing.assert_allclose(v.Bdot_eta, Jdot_qdot + J @ v.Sdot_eta, atol=1e-12)
        np.testing.assert_allclose(v.r, robot.task_pose(q), atol=1e-15)
        # d/dt B(q(t)) η with q̇ = S η, exactly (B through the AutoDiff plant's Jacobian and S).
        q_ad = InitializeAutoDiff(q, qdot.reshape(-1, 1))[:, 0]
        ad_plant.SetPositions(ad_ctx, q_ad)
        B_ad = ad_plant_model.task_jacobian(ad_ctx) @ robot.constraint.configuration_kinematics(q_ad)
        dB = np.vectorize(lambda x: x.derivatives()[0] if isinstance(x, AutoDiffXd) and x.derivatives().size
                          else 0.0, otypes=[float])(B_ad)
        np.testing.assert_allclose(v.Bdot_eta, dB @ eta, atol=1e-12)
        np.testing.assert_allclose(robot.posture_kinematics_bias(q, eta), dB @ eta, atol=1e-12)
        # and to finite differences (an independent check of the AutoDiff reference)
        h = 1e-6
        B_fd = (robot.posture_kinematics(q + h * qdot) - robot.posture_kinematics(q - h * qdot)) / (2 * h)
        np.testing.assert_allclose(v.Bdot_eta, B_fd @ eta, atol=1e-7)


@pytest.fixture(scope="module")
def plant_and_model(robot):
    plant = robot.plant
    return plant, robot.plant_model


def test_constraint_force_matches_the_saddle_point_solve(robot, plant_and_model, rng):
    """S τ + A λ of the kernel = the KKT solve [[D, −A], [Aᵀ, 0]] [q̈; λ] = [S τ − h; −Ȧᵀq̇ − γAᵀq̇],
    off the constraint too (drift correction), for k = 0, 1, 2."""
    plant, plant_model = plant_and_model
    gamma = 7.0
    system = ConstraintProjection(plant, plant_model, stabilization=gamma)
    for q, eta in _states(robot, rng, 3):
        A, S = robot.constraint_matrix(q), robot.configuration_kinematics(q)
        qdot = S @ eta + (0.05 * A.sum(axis=1) if A.size else 0.0)
        tau = rng.uniform(-3, 3, robot.num_actuators)
        force = evaluate(system, system.CreateDefaultContext(), "generalized_force",
                         state=np.concatenate([q, qdot]), actuation=tau)
        D = robot.mass_matrix(q)
        h = robot.coriolis(q, qdot) + robot.gravity(q)
        n, k = A.shape
        Adot_qdot = _along(robot.constraint.constraint_matrix, q, qdot).T @ qdot
        K = np.block([[D, -A], [A.T, np.zeros((k, k))]])
        sol = np.linalg.solve(K, np.concatenate([S @ tau - h, -Adot_qdot - gamma * A.T @ qdot]))
        scale = max(1.0, np.abs(force).max())
        np.testing.assert_allclose(force, S @ tau + A @ sol[n:], atol=1e-12 * scale)


def test_inverse_dynamics_and_reduced_plant_against_the_robot_api(robot, plant_and_model, rng):
    """τ = (SᵀS)⁻¹(M a + m) (eq. 9) and η̇ = M⁻¹(SᵀSτ − m) (eq. 8), with M, m of the Robot API
    (m through CalcBiasTerm + gravity, not the inverse-dynamics pass the kernels get)."""
    plant, plant_model = plant_and_model
    idc = ReducedInverseDynamicsController(plant, plant_model)
    reduced = ReducedOrderPlant(plant, plant_model)
    rctx = reduced.CreateDefaultContext()
    m_act = robot.num_actuators
    for q, eta in _states(robot, rng, 3):
        a = rng.uniform(-2, 2, m_act)
        S = robot.configuration_kinematics(q)
        M, m = robot.reduced_mass_matrix(q), robot.reduced_bias(q, eta)
        np.testing.assert_allclose(M, S.T @ robot.mass_matrix(q) @ S, atol=1e-13)
        tau = evaluate(idc, idc.CreateDefaultContext(), "actuation",
                       reduced_state=np.concatenate([q, eta]), desired_acceleration=a)
        expected = np.linalg.solve(S.T @ S, m + M @ a)
        np.testing.assert_allclose(tau, expected, atol=1e-12 * max(1.0, np.abs(expected).max()))
        xdot = reduced_derivatives(reduced, rctx, q, eta, tau)
        np.testing.assert_allclose(xdot[:robot.num_positions], S @ eta, atol=1e-15)
        np.testing.assert_allclose(xdot[robot.num_positions:], a, atol=1e-10)   # η̇ = a: eq. 9 cancels eq. 8


def test_damped_least_squares_matches_numpy_svd(rng):
    """svd_rows, the damping rule and the damped inverse against numpy's SVD, including ranks < p."""
    for p, m in ((3, 4), (6, 6), (3, 5), (2, 3)):
        for rank in range(p, 0, -1):
            B = rng.standard_normal((p, rank)) @ rng.standard_normal((rank, m))
            U, s, Vt = kernels.svd_rows(B)
            s_ref = np.linalg.svd(B, compute_uv=False)
            np.testing.assert_allclose(s, s_ref, atol=1e-13)
            np.testing.assert_allclose(U @ np.diag(s) @ Vt, B, atol=1e-13)
            lam2 = 0.3 ** 2 * 0.5
            B_sharp, N = kernels.damped_inverse(B, lam2)
            U_r, s_r, Vt_r = np.linalg.svd(B, full_matrices=False)
            keep = s_r > 1e-12 * s_r[0]
            Vk = Vt_r[keep]
            np.testing.assert_allclose(B_sharp, Vk.T @ np.diag(s_r[keep] / (s_r[keep] ** 2 + lam2)) @ U_r[:, keep].T,
                                       atol=1e-12)
            np.testing.assert_allclose(N, np.eye(m) - Vk.T @ Vk, atol=1e-12)
            np.testing.assert_allclose(B @ N, 0.0, atol=1e-12)
            G = B @ B.T
            threshold, lam_max = 10.0, 0.05
            sigma_min = s_ref[-1]
            expected = lam_max ** 2 * (1 - (sigma_min / threshold) ** 2) if sigma_min < threshold else 0.0
            assert kernels.damping_from_gram(G, np.linalg.det(G), B, threshold, lam_max) == pytest.approx(
                expected, rel=1e-12, abs=1e-300)


def test_orientation_error_and_rates_against_drake(rng):
    """log(R_d R_eᵀ) of the kernel against Drake's RotationMatrix/AngleAxis, also within 1e-9 of a
    half turn; E and Ė against Drake's RollPitchYaw rate maps."""
    from pydrake.math import RollPitchYaw

    def rotation_log(R):
        aa = R.ToAngleAxis()
        return aa.axis() * aa.angle()
    cases = [rng.uniform(-3, 3, (2, 3)) for _ in range(50)]
    for angle in (np.pi - 1e-9, np.pi - 1e-6, 1e-9, 0.0):
        axis = rng.standard_normal(3)
        axis /= np.linalg.norm(axis)
        rpy_e = rng.uniform(-3, 3, 3)
        R_d = RollPitchYaw(rpy_e).ToRotationMatrix().matrix()
        from pydrake.common.eigen_geometry import AngleAxis
        from pydrake.math import RotationMatrix
        R_d = (RotationMatrix(AngleAxis(angle, axis)) @ RotationMatrix(R_d)).matrix()
        cases.append(np.array([RollPitchYaw(RotationMatrix(R_d)).vector(), rpy_e]))
    for rpy_d, rpy_e in cases:
        R_d = RollPitchYaw(rpy_d).ToRotationMatrix()
        R_e = RollPitchYaw(rpy_e).ToRotationMatrix()
        np.testing.assert_allclose(kernels.rpy_rotation(rpy_d), R_d.matrix(), atol=1e-15)
        expected = rotation_log(R_d @ R_e.inverse())
        got = kernels.orientation_error(rpy_d, rpy_e)
        if np.linalg.norm(expected) > np.pi - 1e-6:   # a half turn: ±axis are the same rotation
            got = got if got @ expected > 0 else -got
        np.testing.assert_allclose(got, expected, atol=1e-12)
        rpy_dot, rpy_ddot = rng.standard_normal(3), rng.standard_normal(3)
        np.testing.assert_allclose(kernels.rpy_rate_matrix(rpy_d) @ rpy_dot,
                                   RollPitchYaw(rpy_d).CalcAngularVelocityInParentFromRpyDt(rpy_dot), atol=1e-14)
        if abs(np.cos(rpy_d[1])) > 0.1:   # away from gimbal lock, where Drake's inverse map is defined
            alpha = kernels.pose_reference_rates(rpy_d, rpy_dot, rpy_ddot)[3:]
            np.testing.assert_allclose(RollPitchYaw(rpy_d).CalcRpyDDtFromRpyDtAndAngularAccelInParent(rpy_dot, alpha),
                                       rpy_ddot, atol=1e-11)


def test_rac_law_in_both_branches(paper_robot, rng):
    """a = B⁺w + N z undamped (B a + Ḃη = r̈_d + K1ė + K0e) and a = B#w + N z damped, with the
    posture null-space term z = g Sᵀ∇_q w − d η, against numpy."""
    plant, plant_model = paper_robot.plant, paper_robot.plant_model
    q0 = np.array([0.0, 0.0, 0.0, 0.3, 0.4])
    for threshold in (0.02, 50.0):   # 50: always damped
        config = ControllerConfig(K0=[16.0, 9.0, 4.0], K1=[8.0, 7.0, 5.0])
        config.damped_least_squares.threshold = threshold
        rac = ResolvedAccelerationController(plant, plant_model, config, q0)
        for q, eta in _states(paper_robot, rng, 3):
            ref = rng.uniform(-1, 1, 9)
            a = evaluate(rac, rac.CreateDefaultContext(), "desired_acceleration",
                         reduced_state=np.concatenate([q, eta]), task_reference=ref)
            B = paper_robot.posture_kinematics(q)
            S = paper_robot.configuration_kinematics(q)
            e = paper_robot.task_error(ref[:3], paper_robot.task_pose(q))
            w = (ref[6:] + np.array([8.0, 7.0, 5.0]) * (ref[3:6] - B @ eta) + np.array([16.0, 9.0, 4.0]) * e
                 - paper_robot.posture_kinematics_bias(q, eta))
            grad_q = np.zeros(5)
            grad_q[3:] = -(q[3:] - q0[3:])
            z = 25.0 * S.T @ grad_q - 10.0 * eta
            U, s, Vt = np.linalg.svd(B, full_matrices=False)
            lam2 = 0.05 ** 2 * (1 - (s[-1] / threshold) ** 2) if s[-1] < threshold else 0.0
            B_sharp = Vt.T @ np.diag(s / (s ** 2 + lam2)) @ U.T
            expected = B_sharp @ w + (np.eye(4) - Vt.T @ Vt) @ z
            np.testing.assert_allclose(a, expected, atol=1e-11 * max(1.0, np.abs(expected).max()))
            if lam2 == 0.0:
                np.testing.assert_allclose(B @ a, w, atol=1e-10)


@pytest.mark.parametrize("objective", ["posture", "manipulability", "none"])
def test_the_rac_output_and_its_null_space_gradient_agree(paper_robot, rng, objective):
    """`desired_acceleration` = B⁺w + N (g ∇_η w − d η) with ∇_η w = `null_space_gradient`, which is
    checked against central differences of w along S's columns (δq = S δη)."""
    plant, plant_model = paper_robot.plant, paper_robot.plant_model
    q0 = np.array([0.0, 0.0, 0.0, 0.3, 0.4])
    config = ControllerConfig()
    config.null_space.objective = objective

    def w(q):   # the objective itself, from the Robot API
        if objective == "posture":
            return -0.5 * np.sum((q[3:] - q0[3:]) ** 2)
        B = paper_robot.posture_kinematics(q)
        return np.sqrt(np.linalg.det(B @ B.T)) if objective == "manipulability" else 0.0

    rac = ResolvedAccelerationController(plant, plant_model, config, q0)
    for q, eta in _states(paper_robot, rng, 3):
        ctx = rac.CreateDefaultContext()
        ref = rng.uniform(-1, 1, 9)
        a = evaluate(rac, ctx, "desired_acceleration", reduced_state=np.concatenate([q, eta]), task_reference=ref)
        gradient = rac.null_space_gradient(ctx)
        S, h = paper_robot.configuration_kinematics(q), 1e-6
        numeric = [(w(q + h * S[:, i]) - w(q - h * S[:, i])) / (2 * h) for i in range(4)]
        np.testing.assert_allclose(gradient, numeric, atol=1e-7)
        B = paper_robot.posture_kinematics(q)
        assert np.linalg.svd(B, compute_uv=False)[-1] > 0.02   # the undamped branch: B# = B⁺
        e = paper_robot.task_error(ref[:3], paper_robot.task_pose(q))
        w_task = ref[6:] + 8.0 * (ref[3:6] - B @ eta) + 16.0 * e - paper_robot.posture_kinematics_bias(q, eta)
        B_pinv = np.linalg.pinv(B)
        z = 25.0 * gradient - 10.0 * eta
        np.testing.assert_allclose(rac.null_space_motion(ctx), z, atol=1e-12)
        np.testing.assert_allclose(a, B_pinv @ w_task + (np.eye(4) - B_pinv @ B) @ z, atol=1e-9)


def test_a_custom_constraint_uses_the_same_force_formula(paper_robot, rng):
    """CustomConstraint (Python A(q)) goes through kernels.constraint_force_from: equal to the
    built-in differential drive's compiled constraint_force for the same A."""
    dd = paper_robot.constraint
    custom = CustomConstraint(lambda q: dd.constraint_matrix(q), 5,
                              reference_basis=lambda q: dd.configuration_kinematics(q))
    for q, eta in _states(paper_robot, rng, 3):
        qdot = dd.configuration_kinematics(q) @ eta + 0.03
        D, h = paper_robot.mass_matrix(q), paper_robot.coriolis(q, qdot)
        tau = rng.uniform(-1, 1, 4)
        a = kernels.constraint_force(kernels.DIFFERENTIAL_DRIVE, 0.0, 5.0, q, qdot, D, h, tau, np.zeros(0))
        b = kernels.constraint_force_from(custom.configuration_kinematics(q), custom.constraint_matrix(q),
                                          custom.constraint_rate_term(q, qdot), 5.0, qdot, D, h, tau)
        np.testing.assert_allclose(b, a, atol=1e-11)   # the custom rates are exact (AutoDiffXd through A)


def test_model_evaluator_outputs_for_every_base_kind(robot, plant_and_model, rng):
    """The evaluator's shared values equal the Robot API for plant and reduced states."""
    plant, plant_model = plant_and_model
    for kind in ("plant", "reduced"):
        system = ModelAtStateEvaluator(plant, plant_model, kind)
        q, eta = next(_states(robot, rng, 1))
        qdot = robot.configuration_kinematics(q) @ eta
        v = evaluate(system, system.CreateDefaultContext(), "model_at_state",
                     state=np.concatenate([q, qdot if kind == "plant" else eta])).values
        np.testing.assert_allclose(v.D, robot.mass_matrix(q), atol=1e-14)
        np.testing.assert_allclose(v.h, robot.coriolis(q, qdot) + robot.gravity(q), atol=1e-12)
        np.testing.assert_allclose(v.B, robot.posture_kinematics(q), atol=1e-14)
        M, m = v.reduced()
        np.testing.assert_allclose(M, robot.reduced_mass_matrix(q), atol=1e-13)
        np.testing.assert_allclose(m, robot.reduced_bias(q, eta), atol=1e-12)


def test_a_fresh_process_compiles_nothing_after_the_warm_up():
    """setup.sh runs kernels.warm_up(); afterwards a process building and evaluating the closed
    loop and the Robot API loads every kernel from numba's cache."""
    code = """
import numpy as np, drake_mm
from drake_mm import kernels
from drake_mm.scenario.loading import load_scenario
from drake_mm.station.closed_loop import build_closed_loop
keep = []
for robot in ("paper_5dof", "puma560_omni", "car_like_6dof"):
    for form in ("projection", "reduced"):
        st = build_closed_loop(load_scenario(robot, "{formulation: %s}" % form))
        ctx = st.diagram.CreateDefaultContext(); st.set_initial_state(ctx)
        st.diagram.EvalTimeDerivatives(ctx); keep.append((st, ctx))
    r = drake_mm.load_robot(robot); keep.append(r)
    q = np.full(r.num_positions, 0.2); eta = np.full(r.num_actuators, 0.1)
    r.posture_kinematics_bias(q, eta); r.reduced_bias(q, eta); r.reduced_mass_matrix(q)
print(kernels.compiled_this_process())
"""
    env = dict(os.environ, PYTHONPATH=str(Path(drake_mm.__file__).parents[1]))
    subprocess.run([sys.executable, "-c", "from drake_mm import kernels; kernels.warm_up()"], env=env, check=True)
    out = subprocess.run([sys.executable, "-c", code], env=env, check=True, capture_output=True, text=True)
    assert out.stdout.strip() == "{}", out.stdout


def test_a_read_only_install_caches_in_the_user_directory(tmp_path):
    """From a read-only site-packages numba cannot write __pycache__ beside the kernels; it uses
    NUMBA_CACHE_DIR (default: the user's cache directory), so processes still share one cache."""
    site = tmp_path / "site"
    shutil.copytree(Path(drake_mm.__file__).parent, site / "drake_mm",
                    ignore=shutil.ignore_patterns("__pycache__"))
    for path in sorted(site.rglob("*"), reverse=True):
        path.chmod(0o555 if path.is_dir() else 0o444)
    (site).chmod(0o555)
    cache = tmp_path / "numba_cache"
    env = dict(os.environ, PYTHONPATH=str(site), NUMBA_CACHE_DIR=str(cache))
    code = "from drake_mm import kernels; print(kernels.model_kinematics.stats.cache_path)"
    try:
        out = subprocess.run([sys.executable, "-c", code], env=env, check=True, capture_output=True, text=True)
    finally:
        for path in [site, *site.rglob("*")]:
            path.chmod(0o755)
    assert out.stdout.strip().startswith(str(cache)), out.stdout


def test_editing_any_kernel_source_invalidates_the_cached_kernels(tmp_path):
    """numba checks only a kernel's own file, but kernels inline kernels of other files: after an edit
    of kernels/linalg.py, a process must not load a cached kernel of kernels/dynamics.py (which
    calls matvec). Its cache entry is stamped with a digest of every kernel source, so the first
    call after the edit compiles again and the next process loads that; importing alone changes
    no file of the cache, stale or not."""
    site = tmp_path / "site"
    shutil.copytree(Path(drake_mm.__file__).parent, site / "drake_mm", ignore=shutil.ignore_patterns("__pycache__"))
    cache = tmp_path / "numba_cache"
    env = dict(os.environ, PYTHONPATH=str(site), NUMBA_CACHE_DIR=str(cache))
    call = ("import numpy as np; from drake_mm.kernels import dynamics as d; "
            "d.reduced_model(np.eye(2), np.ones(2), np.eye(2), np.ones(2)); "
            "print(sum(d.reduced_model.stats.cache_misses.values()))")

    def run(code=call):
        return subprocess.run([sys.executable, "-c", code], env=env, check=True, capture_output=True, text=True,
                              cwd=tmp_path).stdout.split()   # cwd: `-c` puts it first on sys.path

    def files():
        return {p: (p.stat().st_mtime_ns, p.stat().st_size) for p in cache.rglob("*") if p.is_file()}

    assert run() == ["1"]    # a new cache: compiled
    assert run() == ["0"]    # loaded
    with open(site / "drake_mm" / "kernels/linalg.py", "a") as f:
        f.write("# an edit\n")
    before = files()
    assert before and run("import drake_mm.kernels") == [] and files() == before
    assert run() == ["1"]    # compiled again though kernels/dynamics.py is unchanged
    assert run() == ["0"]


def _priority_reference(tasks, m, threshold, max_damping, tol=1e-9):
    """The recursive resolution with numpy's SVD (systems/priority_controller.py's module doc)."""
    a, N, damping = np.zeros(m), np.eye(m), []
    for Bi, w in tasks:
        C = Bi @ N
        U, s, Vt = np.linalg.svd(C, full_matrices=False)
        sigma_min = 0.0 if len(s) < C.shape[0] else s[-1]
        lam2 = max_damping ** 2 * (1 - (sigma_min / threshold) ** 2) if sigma_min < threshold else 0.0
        damping.append(lam2)
        rank = int(np.sum(s > tol * max(1.0, s[0])))
        U, s, Vt = U[:, :rank], s[:rank], Vt[:rank]
        a = a + Vt.T @ ((s / (s ** 2 + lam2)) * (U.T @ (w - Bi @ a)))
        N = N - Vt.T @ Vt
    return a, N, damping


def test_priority_resolution_matches_numpy(rng):
    """kernels.priority_resolve against the same recursion through numpy's SVD: generic tasks,
    a task in conflict with a higher one (algorithmic singularity, damped), more rows than
    actuators, a task already satisfied by the ones above (C = 0)."""
    m = 4
    B1 = rng.standard_normal((2, m))
    cases = [
        [(B1, rng.standard_normal(2)), (rng.standard_normal((1, m)), rng.standard_normal(1))],
        [(B1, rng.standard_normal(2)), (B1[:1] + 1e-3 * rng.standard_normal((1, m)), rng.standard_normal(1))],
        [(rng.standard_normal((3, m)), rng.standard_normal(3)), (rng.standard_normal((3, m)), rng.standard_normal(3))],
        [(B1, rng.standard_normal(2)), (B1.copy(), rng.standard_normal(2))],
    ]
    for tasks in cases:
        Bs = np.vstack([B for B, _ in tasks])
        ws = np.concatenate([w for _, w in tasks])
        sizes = np.array([B.shape[0] for B, _ in tasks])
        a, N, damping = kernels.priority_resolve(Bs, ws, sizes, 0.02, 0.05, 1e-9)
        a_ref, N_ref, damping_ref = _priority_reference(tasks, m, 0.02, 0.05)
        np.testing.assert_allclose(a, a_ref, atol=1e-10)
        np.testing.assert_allclose(N, N_ref, atol=1e-10)
        np.testing.assert_allclose(damping, damping_ref, atol=1e-15)


def test_the_rac_and_the_priority_resolution_damp_alike(rng):
    """One damping rule (kernels.damping_rule) on one σ_min (kernels.smallest_singular_value): the
    RAC's λ² (a cheap bound from BBᵀ first, else the Jacobi SVD) equals the priority resolution's for
    a single task (C = B N_0 = B), and both equal λ_max² (1 − (σ_min/threshold)²) with numpy's σ_min:
    full rank, near and at singularity, and more rows than actuators (σ_min = 0)."""
    threshold, lam_max = 0.02, 0.05
    for p, m in ((3, 4), (3, 5), (2, 3), (6, 4), (4, 4)):
        for sigma_min in (0.5, 0.03, 0.019, 1e-3, 0.0):
            U, s, Vt = np.linalg.svd(rng.standard_normal((p, m)), full_matrices=False)
            s = np.linspace(1.0, 0.6, s.size)
            s[-1] = sigma_min
            B = U @ np.diag(s) @ Vt
            numpy_sigma_min = 0.0 if p > m else np.linalg.svd(B, compute_uv=False)[-1]
            expected = lam_max ** 2 * (1 - (numpy_sigma_min / threshold) ** 2) if numpy_sigma_min < threshold else 0.0
            G = B @ B.T
            rac = kernels.damping_from_gram(G, np.linalg.det(G), B, threshold, lam_max)
            priority = kernels.priority_resolve(B, np.zeros(p), np.array([p]), threshold, lam_max, 1e-9)[2][0]
            assert rac == pytest.approx(expected, rel=1e-9, abs=1e-15), (p, m, sigma_min)
            assert priority == pytest.approx(rac, rel=1e-9, abs=1e-15), (p, m, sigma_min)

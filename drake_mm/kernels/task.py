"""Task kinematics (eq. 4-6, 10) as leaf formulas and the model's compiled per-state kinematics.

The task is a planar posture (x_e, y_e, ψ_e), a position (x, y, z) or a pose (position and
roll-pitch-yaw) of the end effector. The leaves fill caller-allocated outputs (which arrive
zeroed) in the subset of Python that numba and plain Python both run, so the AutoDiffXd and
symbolic models run the same source (`kernels.run`). `model_kinematics` is what
ModelAtStateEvaluator calls once per state: S, Ṡη, B = J S, Ḃη and r from the plant's spatial
Jacobian, bias acceleration and end-effector position.
"""

import math

import numpy as np

from drake_mm.kernels.cache import cached_njit
from drake_mm.kernels.base_kinds import ACTUATOR_VELOCITIES, CONFIGURATION_KINEMATICS, CONFIGURATION_KINEMATICS_RATE, base_matrix, base_vector
from drake_mm.kernels.orientation import orientation_error, pose_reference_rates

PLANAR_POSTURE, POSITION, POSE = 0, 1, 2


@cached_njit
def task_jacobian_from_spatial(task, Js, yaw_signs, J):
    """J (eq. 5) from Drake's spatial Jacobian Js = (J_ω; J_v) of the end effector in world:
    a pose (J_v; J_ω); a position J_v; a planar posture (J_v rows x, y; the constant yaw row
    ψ_e = ψ0 + Σ s_i q_i)."""
    for j in range(Js.shape[1]):
        if task == POSE:
            for i in range(3):
                J[i, j] = Js[3 + i, j]
                J[3 + i, j] = Js[i, j]
        elif task == POSITION:
            for i in range(3):
                J[i, j] = Js[3 + i, j]
        else:
            J[0, j] = Js[3, j]
            J[1, j] = Js[4, j]
            J[2, j] = yaw_signs[j]


@cached_njit
def task_bias_from_spatial(task, bias, out):
    """J̇q̇ from the end effector's spatial bias acceleration coefficients (α; a) in world;
    the planar yaw row is constant (0, kept in the scalar type)."""
    if task == POSE:
        for i in range(3):
            out[i] = bias[3 + i]
            out[3 + i] = bias[i]
    elif task == POSITION:
        for i in range(3):
            out[i] = bias[3 + i]
    else:
        out[0] = bias[3]
        out[1] = bias[4]
        out[2] = 0.0 * bias[5]


@cached_njit
def posture_kinematics(J, S, Jdot_qdot, Sdot_eta, B, Bdot_eta):
    """B = J S (eq. 6) and Ḃη = J̇q̇ + J Ṡη."""
    p, n = J.shape
    for i in range(p):
        acc = Jdot_qdot[i]
        for k in range(n):
            acc = acc + J[i, k] * Sdot_eta[k]
        Bdot_eta[i] = acc
        for j in range(S.shape[1]):
            acc = 0.0
            for k in range(n):
                acc = acc + J[i, k] * S[k, j]
            B[i, j] = acc


@cached_njit
def task_position_part(task, p_WE, q, yaw_offset, yaw_signs, r):
    """r = f(q) (eq. 4) for a position (p_WE) or a planar posture (x_e, y_e, ψ_e = ψ0 + Σ s_i q_i);
    a pose's RPY entries are left to the caller (Drake's RollPitchYaw)."""
    for i in range(3):
        r[i] = p_WE[i]
    if task == PLANAR_POSTURE:
        acc = yaw_offset
        for i in range(q.shape[0]):
            acc = acc + yaw_signs[i] * q[i]
        r[2] = acc


@cached_njit
def model_kinematics(kind, wheelbase, task, q, qdot, eta, Js, bias, yaw_signs, p_WE, yaw_offset):
    """(S; B) stacked (n + p)×m and (η, Ṡη, Ḃη, r) concatenated, at the state (q, q̇), from the
    plant's spatial Jacobian, spatial bias acceleration and end-effector position (see
    `split_model_kinematics`). An empty `eta` means η = η(q̇) (a plant state); a pose's r holds only
    its position (the caller adds the RPY entries). Two arrays, not six: each returned array costs
    ~0.5 µs of boxing, a view of one costs less."""
    if eta.shape[0] == 0:
        eta = base_vector(ACTUATOR_VELOCITIES, kind, wheelbase, q, qdot)
    n = q.shape[0]
    S = base_matrix(CONFIGURATION_KINEMATICS, kind, wheelbase, q)
    m = S.shape[1]
    Sdot_eta = base_vector(CONFIGURATION_KINEMATICS_RATE, kind, wheelbase, q, eta)
    p = 6 if task == POSE else 3
    J = np.zeros((p, n))
    task_jacobian_from_spatial(task, Js, yaw_signs, J)
    Jdot_qdot = np.zeros(p)
    task_bias_from_spatial(task, bias, Jdot_qdot)
    matrices = np.zeros((n + p, m))
    matrices[:n] = S
    vectors = np.zeros(m + n + 2 * p)
    vectors[:m] = eta
    vectors[m:m + n] = Sdot_eta
    posture_kinematics(J, S, Jdot_qdot, Sdot_eta, matrices[n:], vectors[m + n:m + n + p])
    task_position_part(task, p_WE, q, yaw_offset, yaw_signs, vectors[m + n + p:])
    return matrices, vectors


def split_model_kinematics(matrices, vectors, n):
    """(η, S, Ṡη, B, Ḃη, r) as views of `model_kinematics`'s two arrays."""
    m = matrices.shape[1]
    p = matrices.shape[0] - n
    return (vectors[:m], matrices[:n], vectors[m:m + n], matrices[n:], vectors[m + n:m + n + p],
            vectors[m + n + p:])



@cached_njit
def wrap_angle(x):
    """Maps angles (a number or an array) to [−π, π): the heading error of a turn, not its winding."""
    return (x + math.pi) % (2 * math.pi) - math.pi


@cached_njit
def task_error(task, r_desired, r):
    """r̃ = r_d − r (eq. 10), ψ_e's difference wrapped to [−π, π) for a planar posture; for a pose
    (p_d − p, log(R_d R_eᵀ)) with R from the roll-pitch-yaw entries."""
    if task == POSE:
        e = np.zeros(6)
        e[:3] = r_desired[:3] - r[:3]
        e[3:] = orientation_error(r_desired[3:6], r[3:6])
        return e
    e = r_desired - r
    if task == PLANAR_POSTURE:
        e[2] = wrap_angle(e[2])
    return e


@cached_njit
def pose_error_reference(ref, r):
    """(e, (ṗ_d, ω_d), (p̈_d, α_d)) of a pose task from ref = (r_d, ṙ_d, r̈_d) in RPY coordinates:
    e = (p_d − p, log(R_d R_eᵀ))."""
    out = np.zeros(18)
    out[:6] = task_error(POSE, ref[:6], r)
    rates = pose_reference_rates(ref[3:6], ref[9:12], ref[15:18])
    out[6:9] = ref[6:9]
    out[9:12] = rates[:3]
    out[12:15] = ref[12:15]
    out[15:18] = rates[3:]
    return out


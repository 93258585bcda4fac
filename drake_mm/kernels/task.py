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
def task_rows(tasks):
    """p: the rows of a task over frames with these kind codes (6 a pose, 3 otherwise)."""
    p = 0
    for k in range(tasks.shape[0]):
        p += 6 if tasks[k] == POSE else 3
    return p


@cached_njit
def model_kinematics(kind, wheelbase, tasks, q, qdot, eta, Js, bias, yaw_signs, p_WE, yaw_offset):
    """(S; B) stacked (n + p)×m and (η, Ṡη, Ḃη, r) concatenated, at the state (q, q̇), from the
    plant's spatial Jacobians, spatial bias accelerations and positions of the task's frames
    (`tasks`: one kind code per frame; Js stacked 6k×n, bias 6k, p_WE 3k; see
    `split_model_kinematics`). An empty `eta` means η = η(q̇) (a plant state); a pose's r holds only
    its position (the caller adds the RPY entries). Two arrays, not six: each returned array costs
    ~0.5 µs of boxing, a view of one costs less."""
    if eta.shape[0] == 0:
        eta = base_vector(ACTUATOR_VELOCITIES, kind, wheelbase, q, qdot)
    n = q.shape[0]
    S = base_matrix(CONFIGURATION_KINEMATICS, kind, wheelbase, q)
    m = S.shape[1]
    Sdot_eta = base_vector(CONFIGURATION_KINEMATICS_RATE, kind, wheelbase, q, eta)
    p = task_rows(tasks)
    J = np.zeros((p, n))
    Jdot_qdot = np.zeros(p)
    vectors = np.zeros(m + n + 2 * p)
    row = 0
    for k in range(tasks.shape[0]):
        rows = 6 if tasks[k] == POSE else 3
        task_jacobian_from_spatial(tasks[k], Js[6 * k:6 * k + 6], yaw_signs, J[row:row + rows])
        task_bias_from_spatial(tasks[k], bias[6 * k:6 * k + 6], Jdot_qdot[row:row + rows])
        task_position_part(tasks[k], p_WE[3 * k:3 * k + 3], q, yaw_offset, yaw_signs,
                           vectors[m + n + p + row:m + n + p + row + rows])
        row += rows
    matrices = np.zeros((n + p, m))
    matrices[:n] = S
    vectors[:m] = eta
    vectors[m:m + n] = Sdot_eta
    posture_kinematics(J, S, Jdot_qdot, Sdot_eta, matrices[n:], vectors[m + n:m + n + p])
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
def task_error(tasks, r_desired, r):
    """r̃ = r_d − r (eq. 10) of a task over frames (`tasks`: one kind code per frame, rows stacked):
    ψ_e's difference wrapped to [−π, π) for a planar posture; for a pose (p_d − p, log(R_d R_eᵀ))
    with R from the roll-pitch-yaw entries."""
    e = r_desired - r
    row = 0
    for k in range(tasks.shape[0]):
        if tasks[k] == POSE:
            e[row + 3:row + 6] = orientation_error(r_desired[row + 3:row + 6], r[row + 3:row + 6])
            row += 6
        else:
            if tasks[k] == PLANAR_POSTURE:
                e[row + 2] = wrap_angle(e[row + 2])
            row += 3
    return e


@cached_njit
def error_reference(tasks, ref, r):
    """(e, ṙ_d, r̈_d) of a task over frames from ref = (r_d, ṙ_d, r̈_d) (`task_error`'s e), the rates in
    the coordinates of J q̇: a pose's RPY rates become (ω_d, α_d) in world (`pose_reference_rates`),
    the other rows are unchanged."""
    p = r.shape[0]
    out = ref.copy()
    out[:p] = task_error(tasks, ref[:p], r)
    row = 0
    for k in range(tasks.shape[0]):
        if tasks[k] == POSE:
            rates = pose_reference_rates(ref[row + 3:row + 6], ref[p + row + 3:p + row + 6],
                                         ref[2 * p + row + 3:2 * p + row + 6])
            out[p + row + 3:p + row + 6] = rates[:3]
            out[2 * p + row + 3:2 * p + row + 6] = rates[3:]
            row += 6
        else:
            row += 3
    return out

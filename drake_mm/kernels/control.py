"""The control laws as compiled kernels (float only): the resolved-acceleration law (eq. 10-11)
with its damped least-squares inverse and null-space motion, and the task-priority recursion.

One damping rule serves both: λ² = λ_max² (1 − (σ_min/threshold)²) below the threshold, else 0
(`damping_rule`), with σ_min from `smallest_singular_value`; one velocity damper bounds a so that
η reaches ±η_max in VELOCITY_LIMIT_TIME_CONSTANT, not beyond (`bound_by_velocity_limits`).
"""

import numpy as np

from drake_mm.kernels.cache import cached_njit
from drake_mm.kernels.linalg import cholesky, cholesky_solve, gram, matmul, matvec, smallest_singular_value, svd_rows
from drake_mm.kernels.task import error_reference

OBJECTIVE_NONE, OBJECTIVE_POSTURE, OBJECTIVE_GIVEN = 0, 1, 2
# Velocity limits act as a damper: a is bounded so that η would reach its limit in this time (s).
VELOCITY_LIMIT_TIME_CONSTANT = 0.05


@cached_njit
def damping_rule(sigma_min, threshold, max_damping):
    """λ² of the damped least-squares inverse: λ_max² (1 − (σ_min/threshold)²) when σ_min is below
    the threshold (> 0), else 0."""
    if threshold <= 0.0 or sigma_min >= threshold:
        return 0.0
    return max_damping ** 2 * (1.0 - (sigma_min / threshold) ** 2)


@cached_njit
def damping_from_gram(G, det, B, threshold, max_damping):
    """`damping_rule` for σ_min(B), skipping the SVD when G = BBᵀ shows σ_min ≥ threshold.
    `det` is det G when known (≤ 0: not positive definite)."""
    if threshold <= 0.0:
        return 0.0
    p = G.shape[0]
    # Cheap test first: σ_min² = λ_min(G) ≥ det G / (tr G / (p − 1))^(p − 1) (AM-GM on the others).
    trace = 0.0
    for i in range(p):
        trace += G[i, i]
    if p > 1 and trace > 0.0 and det > 0.0 and det / (trace / (p - 1)) ** (p - 1) >= threshold ** 2:
        return 0.0
    return damping_rule(smallest_singular_value(B, svd_rows(B)[1]), threshold, max_damping)


@cached_njit
def damped_inverse(B, lam2):
    """(B#, N): B# = V diag(s/(s² + λ²)) Uᵀ, the damped least-squares inverse (B⁺ for λ = 0), and
    N = I − V Vᵀ, the projector onto the null space of B."""
    U, s, Vt = svd_rows(B)
    p, m = B.shape
    B_sharp = np.zeros((m, p))
    N = np.eye(m)
    for r in range(p):
        g = s[r] / (s[r] * s[r] + lam2) if Vt[r].any() else 0.0
        for i in range(m):
            for j in range(p):
                B_sharp[i, j] += Vt[r, i] * g * U[j, r]
            for j in range(m):
                N[i, j] -= Vt[r, i] * Vt[r, j]
    return B_sharp, N


@cached_njit
def null_space_motion(objective, gain, damping, eta, q, S, preferred, gradient):
    """z = gain ∇_η w − damping η: w = −½ |q_arm − q_pref|² (posture; ∇_η = Sᵀ ∇_q), a given
    ∇_η w (OBJECTIVE_GIVEN, e.g. manipulability), or none."""
    z = -damping * eta
    if objective == OBJECTIVE_POSTURE:
        grad_q = np.zeros(q.shape[0])
        for i in range(3, q.shape[0]):
            grad_q[i] = -(q[i] - preferred[i - 3])
        z += gain * matvec(S.T, grad_q)
    elif objective == OBJECTIVE_GIVEN:
        z += gain * gradient
    return z


@cached_njit
def bound_by_velocity_limits(a, eta, velocity_limits, time_constant):
    """a clipped so that η + T a stays within ±η_max (empty limits: a unchanged), in place."""
    for i in range(velocity_limits.shape[0]):
        a[i] = min(max(a[i], (-velocity_limits[i] - eta[i]) / time_constant),
                   (velocity_limits[i] - eta[i]) / time_constant)
    return a


@cached_njit
def task_acceleration(ref, r, tasks, B, Bdot_eta, eta, gains):
    """w = r̈_d + K1 ė + K0 e − Ḃη (eq. 10-11), what B a must equal: ref = (r_d, ṙ_d, r̈_d), e = r_d − r
    with ψ_e's entry wrapped to [−π, π) for a planar posture; for a pose e = (p_d − p, log(R_d R_eᵀ)) and
    the RPY rates become (ω_d, α_d) (`error_reference`; `tasks`: one kind code per frame). gains = (K0; K1)."""
    p = r.shape[0]
    ref = error_reference(tasks, ref, r)
    edot = ref[p:2 * p] - matvec(B, eta)
    return ref[2 * p:] + gains[1] * edot + gains[0] * ref[:p] - Bdot_eta


@cached_njit
def resolved_acceleration(ref, r, tasks, B, Bdot_eta, eta, z, gains, threshold, max_damping, velocity_limits,
                          time_constant):
    """a with B a = w, w = r̈_d + K1 ė + K0 e − Ḃη (eq. 10-11), plus z (`null_space_motion`) in the
    null space of B.

    ref = (r_d, ṙ_d, r̈_d) and e = r_d − r, ψ_e's entry wrapped to [−π, π) for a planar posture;
    for a pose e = (p_d − p, log(R_d R_eᵀ)) and the RPY rates become (ω_d, α_d)
    (`error_reference`; `tasks`: one kind code per frame). gains = (K0; K1); threshold and max_damping (λ_max) are the damped
    least-squares inverse's (`damping_rule`).
    Away from singularities a = z + Bᵀ(BBᵀ)⁻¹(w − B z) = B⁺ w + N z; below the threshold
    a = B# w + N z with the damped inverse. Empty velocity_limits: no limits; else a is bounded
    so that η reaches its limit ±η_max in time_constant, not beyond it.
    """
    w = task_acceleration(ref, r, tasks, B, Bdot_eta, eta, gains)
    G = gram(B)
    L, det = cholesky(G)
    lam2 = damping_from_gram(G, det, B, threshold, max_damping)
    if lam2 == 0.0 and det > 0.0:
        a = z + matvec(B.T, cholesky_solve(L, w - matvec(B, z)))
    else:
        B_sharp, N = damped_inverse(B, lam2)
        a = matvec(B_sharp, w) + matvec(N, z)
    return bound_by_velocity_limits(a, eta, velocity_limits, time_constant)


@cached_njit
def priority_resolve(Bs, ws, sizes, threshold, max_damping, rank_tolerance):
    """The recursive task-priority resolution (systems/priority_controller.py's module doc), tasks stacked:
    rows sizes[0] of Bs/ws are task 1's (B_1, w_1), and so on. Per task C = B_k N_{k−1},
    a += C# (w_k − B_k a) with the damped inverse of C (λ² by `damping_rule` on σ_min(C)),
    N −= C⁺C with the rank-thresholded pseudo-inverse (σ > rank_tolerance · max(1, σ_max)).
    Returns (a without the null-space term, N_K, [λ²_k])."""
    m = Bs.shape[1]
    a = np.zeros(m)
    N = np.eye(m)
    damping = np.zeros(sizes.shape[0])
    start = 0
    for t in range(sizes.shape[0]):
        k = sizes[t]
        Bk = Bs[start:start + k]
        C = matmul(Bk, N)
        U, sv, Vt = svd_rows(C)   # its own cut (1e-13 σ_max) is below rank_tolerance's
        lam2 = damping_rule(smallest_singular_value(C, sv), threshold, max_damping)
        damping[t] = lam2
        cut = rank_tolerance * max(1.0, sv[0])
        residual = ws[start:start + k] - matvec(Bk, a)
        for r in range(k):
            if sv[r] > cut:
                g = 0.0
                for i in range(k):
                    g += U[i, r] * residual[i]
                g *= sv[r] / (sv[r] * sv[r] + lam2)
                for i in range(m):
                    a[i] += Vt[r, i] * g
                for i in range(m):
                    for j in range(m):
                        N[i, j] -= Vt[r, i] * Vt[r, j]
        start += k
    return a, N, damping

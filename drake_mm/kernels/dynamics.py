"""The dynamics of eq. 7-9 as compiled kernels (float only).

eq. 7, D q̈ + C q̇ + g = A λ + S τ, with λ the constraint force that keeps the wheels'
constraint (`constraint_force`, for ConstraintProjection); eq. 8, the reduced model
M η̇ + m = SᵀS τ (`reduced_model`, `reduced_derivatives`, for ReducedOrderPlant); eq. 9, the
inverse dynamics τ = (SᵀS)⁻¹(m + M a) (`inverse_dynamics`). h = C(q, q̇) q̇ + g(q) throughout.
"""

import numpy as np

from drake_mm.kernels.cache import cached_njit
from drake_mm.kernels.base_kinds import CONFIGURATION_KINEMATICS, CONSTRAINT_MATRIX, CONSTRAINT_RATE_TERM, base_matrix, base_vector
from drake_mm.kernels.linalg import cholesky, cholesky_solve, matmul, matvec, spd_solve


@cached_njit
def constraint_force(kind, wheelbase, gamma, q, qdot, D, h, tau, rho):
    """S τ + A λ of a built-in base kind (see `constraint_force_from`) with the drift rate ρ (k,
    systems/projection.py) added to Ȧᵀq̇; an empty ρ is none. One call for ConstraintProjection's
    evaluation: S, A, Ȧᵀq̇ and ρ's sum are formed here, not in three calls from Python."""
    rate = base_vector(CONSTRAINT_RATE_TERM, kind, wheelbase, q, qdot)
    if rho.shape[0]:
        rate = rate + rho
    return constraint_force_from(base_matrix(CONFIGURATION_KINEMATICS, kind, wheelbase, q),
                                 base_matrix(CONSTRAINT_MATRIX, kind, wheelbase, q), rate, gamma, qdot, D, h, tau)


@cached_njit
def constraint_force_from(S, A, rate, gamma, qdot, D, h, tau):
    """S τ + A λ (eq. 7) with the constraint force λ from
    (Aᵀ D⁻¹ A) λ = −Ȧᵀq̇ − γ Aᵀq̇ − Aᵀ D⁻¹ (S τ − h), rate = Ȧᵀq̇: the λ that keeps
    Aᵀq̈ + Ȧᵀq̇ = −γ Aᵀq̇ (Baumgarte drift correction, see systems/projection.py)."""
    f = matvec(S, tau)
    k = A.shape[1]
    if k == 0:
        return f
    n = f.shape[0]
    L, det = cholesky(D)
    if det == 0.0:
        raise ValueError("constraint projection: the mass matrix D is not positive definite")
    X = np.zeros((n, k))   # D⁻¹ A
    for c in range(k):
        X[:, c] = cholesky_solve(L, A[:, c].copy())
    y = cholesky_solve(L, f - h)   # D⁻¹ (S τ − h)
    rhs = -rate - matvec(A.T, gamma * qdot + y)
    lam = spd_solve(matmul(A.T, X), rhs)   # λ, the constraint force of eq. 7
    return f + matvec(A, lam)


@cached_njit
def reduced_model(D, h, S, Sdot_eta):
    """(M, m) of eq. 8: M = SᵀDS, m = Sᵀ(D Ṡη + h)."""
    return matmul(S.T, matmul(D, S)), matvec(S.T, matvec(D, Sdot_eta) + h)


@cached_njit
def reduced_derivatives(D, h, S, Sdot_eta, eta, tau):
    """(q̇, η̇) = (S η, M⁻¹(SᵀS τ − m)) of the reduced plant (eq. 8)."""
    M, m = reduced_model(D, h, S, Sdot_eta)
    rhs = matvec(S.T, matvec(S, tau)) - m
    n = S.shape[0]
    out = np.zeros(n + eta.shape[0])
    out[:n] = matvec(S, eta)
    out[n:] = spd_solve(M, rhs)
    return out


@cached_njit
def inverse_dynamics(D, h, S, Sdot_eta, a, orthonormal_columns, limits):
    """τ = (SᵀS)⁻¹ Sᵀ (D (Ṡη + S a) + h) (eq. 9: = (SᵀS)⁻¹(m + M a) without forming M, m), clipped
    to ±limits when limits is not empty; a non-finite τ raises FloatingPointError."""
    qddot = Sdot_eta + matvec(S, a)
    tau = matvec(S.T, matvec(D, qddot) + h)
    if not orthonormal_columns:
        tau = spd_solve(matmul(S.T, S), tau)
    if not np.all(np.isfinite(tau)):
        raise FloatingPointError("the actuation τ became non-finite")
    if limits.shape[0]:
        for i in range(tau.shape[0]):
            tau[i] = min(max(tau[i], -limits[i]), limits[i])
    return tau

"""The per-evaluation math of the model, the controllers and the plants, compiled with numba.

Each formula is written once, here. A closed-loop derivative evaluation calls a
handful of small-matrix formulas; as numpy code each operation costs ~1 µs of
call overhead on 3×5 arrays, more than the arithmetic, so they are compiled
(`@njit(cache=True)`: compiled once, on `setup.sh`'s warm-up, then loaded from
numba's cache; see `warm_up`).

Two layers:

- Leaf formulas, written in the subset of Python that both numba and plain
  Python run, filling caller-allocated outputs (which arrive zeroed): the base
  kinds' A(q), S(q), Ṡη, Ȧᵀq̇, η(q̇) (eq. 2, 3, 12, 13) and the task
  kinematics J, J̇q̇, B = JS, Ḃη (eq. 5, 6). `run(kernel, ...)` calls the compiled
  version for float arrays and `kernel.py_func`, the same source as Python, for
  object arrays (AutoDiffXd, symbolic Expression), so the closed-form model and
  the AutoDiff gradients use this code too.
- Float-only compositions that the systems call once per evaluation:
  `model_kinematics` (ModelEvaluator), `constraint_force` (ConstraintProjection),
  `inverse_dynamics` (eq. 9), `resolved_acceleration` (eq. 10-11 with the damped
  least-squares branch and the null-space term), `reduced_model` /
  `reduced_derivatives` (eq. 8). Linear algebra is done with small Cholesky and
  one-sided Jacobi SVD routines and explicit loops: numba's np.linalg and matrix `@`
  need SciPy's LAPACK/BLAS (not a dependency), and at these sizes (≤ 20) the loops
  are faster than a library call anyway.

Codes: base kinds DIFFERENTIAL_DRIVE, OMNIDIRECTIONAL, CAR_LIKE (the latter with
its wheelbase L); tasks PLANAR_POSTURE, POSITION, POSE.
"""

import math

import numpy as np
from numba import njit

DIFFERENTIAL_DRIVE, OMNIDIRECTIONAL, CAR_LIKE = 0, 1, 2
PLANAR_POSTURE, POSITION, POSE = 0, 1, 2
OBJECTIVE_NONE, OBJECTIVE_POSTURE, OBJECTIVE_GIVEN = 0, 1, 2
RANK_TOLERANCE = 1e-13   # singular values below this × σ_max are rounding noise (svd_rows)

_FLOAT = np.dtype(float)


def run(kernel, *args):
    """Calls a leaf kernel: compiled for float arrays, as Python (`py_func`) when an array holds
    objects (AutoDiffXd, Expression). Non-float or strided inputs are copied to contiguous float
    first (the layouts `warm_up` compiles); outputs must already be float and contiguous."""
    if any(isinstance(a, np.ndarray) and a.dtype == object for a in args):
        return kernel.py_func(*args)
    return kernel(*[np.ascontiguousarray(a, float) if isinstance(a, np.ndarray) and (
        a.dtype != _FLOAT or not (a.flags.c_contiguous or a.flags.f_contiguous)) else a for a in args])


def zeros_for(shape, *like) -> np.ndarray:
    """A zeroed output for a leaf kernel: float, or object (0.0 entries) when any of `like` holds
    objects (AutoDiffXd, Expression)."""
    if any(getattr(a, "dtype", None) == object for a in like):
        out = np.empty(shape, dtype=object)
        out.fill(0.0)
        return out
    return np.zeros(shape)


# --- base kinds (leaf formulas; outputs arrive zeroed) ---------------------------------------
@njit(cache=True)
def differential_drive_constraint_matrix(q, A):
    """A(q) = [sin φ, −cos φ, 0, ...]ᵀ (eq. 12)."""
    A[0, 0] = np.sin(q[2])
    A[1, 0] = -np.cos(q[2])


@njit(cache=True)
def differential_drive_configuration_kinematics(q, S):
    """S(q) (eq. 13): S_v = (cos φ, sin φ, 0, ...), then the identity on (φ, arm)."""
    S[0, 0] = np.cos(q[2])
    S[1, 0] = np.sin(q[2])
    for i in range(2, S.shape[0]):
        S[i, i - 1] = 1.0


@njit(cache=True)
def differential_drive_configuration_kinematics_rate(q, eta, out):
    """Ṡ(q, q̇) η with q̇ = S η: only the heading turns the forward direction."""
    w = eta[1] * eta[0]   # φ̇ v
    out[0] = -np.sin(q[2]) * w
    out[1] = np.cos(q[2]) * w


@njit(cache=True)
def differential_drive_constraint_rate_term(q, qdot, out):
    """Ȧ(q, q̇)ᵀ q̇."""
    out[0] = qdot[2] * (np.cos(q[2]) * qdot[0] + np.sin(q[2]) * qdot[1])


@njit(cache=True)
def differential_drive_actuator_velocities(q, qdot, eta):
    """η = Sᵀ q̇ (SᵀS = I): exact when Aᵀq̇ = 0, least squares otherwise."""
    eta[0] = np.cos(q[2]) * qdot[0] + np.sin(q[2]) * qdot[1]
    for i in range(1, eta.shape[0]):
        eta[i] = qdot[i + 1]


@njit(cache=True)
def omnidirectional_configuration_kinematics(q, S):
    """S = I (no wheel constraint)."""
    for i in range(S.shape[0]):
        S[i, i] = 1.0


@njit(cache=True)
def omnidirectional_actuator_velocities(q, qdot, eta):
    for i in range(eta.shape[0]):
        eta[i] = qdot[i]


@njit(cache=True)
def car_like_constraint_matrix(q, wheelbase, A):
    """A(q), columns rear and front wheel (no lateral slip of either)."""
    phi, delta = q[2], q[3]
    A[0, 0] = np.sin(phi)
    A[1, 0] = -np.cos(phi)
    A[0, 1] = np.sin(phi + delta)
    A[1, 1] = -np.cos(phi + delta)
    A[2, 1] = -wheelbase * np.cos(delta)


@njit(cache=True)
def car_like_configuration_kinematics(q, wheelbase, S):
    """S(q): S_v = (cos φ, sin φ, tan δ / L, 0, ...), then the identity on (δ, arm)."""
    S[0, 0] = np.cos(q[2])
    S[1, 0] = np.sin(q[2])
    S[2, 0] = np.tan(q[3]) / wheelbase
    for i in range(3, S.shape[0]):
        S[i, i - 2] = 1.0


@njit(cache=True)
def car_like_configuration_kinematics_rate(q, eta, wheelbase, out):
    """Ṡ(q, q̇) η: φ̇ = v tan δ / L turns S_v, δ̇ changes its tan δ / L."""
    v, delta_dot = eta[0], eta[1]
    phi_dot = v * np.tan(q[3]) / wheelbase
    out[0] = -np.sin(q[2]) * phi_dot * v
    out[1] = np.cos(q[2]) * phi_dot * v
    out[2] = v * delta_dot / (wheelbase * np.cos(q[3]) ** 2)


@njit(cache=True)
def car_like_constraint_rate_term(q, qdot, wheelbase, out):
    """Ȧ(q, q̇)ᵀ q̇ for both constraints."""
    phi, delta = q[2], q[3]
    out[0] = qdot[2] * (np.cos(phi) * qdot[0] + np.sin(phi) * qdot[1])
    out[1] = ((qdot[2] + qdot[3]) * (np.cos(phi + delta) * qdot[0] + np.sin(phi + delta) * qdot[1])
              + wheelbase * np.sin(delta) * qdot[3] * qdot[2])


@njit(cache=True)
def car_like_actuator_velocities(q, qdot, wheelbase, eta):
    """η = S⁺ q̇: S_v is orthogonal to the other (unit) columns, so v = S_vᵀ q̇ / |S_v|²."""
    t = np.tan(q[3]) / wheelbase
    eta[0] = (np.cos(q[2]) * qdot[0] + np.sin(q[2]) * qdot[1] + t * qdot[2]) / (1 + t * t)
    for i in range(1, eta.shape[0]):
        eta[i] = qdot[i + 2]


# --- base kinds by code (float only) ----------------------------------------------------------
@njit(cache=True)
def num_constraints(kind):
    return 1 if kind == DIFFERENTIAL_DRIVE else 0 if kind == OMNIDIRECTIONAL else 2


@njit(cache=True)
def constraint_matrix(kind, wheelbase, q):
    A = np.zeros((q.shape[0], num_constraints(kind)))
    if kind == DIFFERENTIAL_DRIVE:
        differential_drive_constraint_matrix(q, A)
    elif kind == CAR_LIKE:
        car_like_constraint_matrix(q, wheelbase, A)
    return A


@njit(cache=True)
def configuration_kinematics(kind, wheelbase, q):
    n = q.shape[0]
    S = np.zeros((n, n - num_constraints(kind)))
    if kind == DIFFERENTIAL_DRIVE:
        differential_drive_configuration_kinematics(q, S)
    elif kind == OMNIDIRECTIONAL:
        omnidirectional_configuration_kinematics(q, S)
    else:
        car_like_configuration_kinematics(q, wheelbase, S)
    return S


@njit(cache=True)
def configuration_kinematics_rate(kind, wheelbase, q, eta):
    out = np.zeros(q.shape[0])
    if kind == DIFFERENTIAL_DRIVE:
        differential_drive_configuration_kinematics_rate(q, eta, out)
    elif kind == CAR_LIKE:
        car_like_configuration_kinematics_rate(q, eta, wheelbase, out)
    return out


@njit(cache=True)
def constraint_rate_term(kind, wheelbase, q, qdot):
    out = np.zeros(num_constraints(kind))
    if kind == DIFFERENTIAL_DRIVE:
        differential_drive_constraint_rate_term(q, qdot, out)
    elif kind == CAR_LIKE:
        car_like_constraint_rate_term(q, qdot, wheelbase, out)
    return out


@njit(cache=True)
def actuator_velocities(kind, wheelbase, q, qdot):
    eta = np.zeros(q.shape[0] - num_constraints(kind))
    if kind == DIFFERENTIAL_DRIVE:
        differential_drive_actuator_velocities(q, qdot, eta)
    elif kind == OMNIDIRECTIONAL:
        omnidirectional_actuator_velocities(q, qdot, eta)
    else:
        car_like_actuator_velocities(q, qdot, wheelbase, eta)
    return eta


@njit(cache=True)
def configuration_velocities(kind, wheelbase, q, eta):
    """q̇ = S(q) η (eq. 2)."""
    return matvec(configuration_kinematics(kind, wheelbase, q), eta)


@njit(cache=True)
def plant_state(kind, wheelbase, x, n):
    """(q, q̇ = S(q) η) from a reduced state x = (q, η)."""
    out = np.zeros(2 * n)
    out[:n] = x[:n]
    out[n:] = configuration_velocities(kind, wheelbase, x[:n], x[n:])
    return out


# --- task kinematics (leaf formulas) ----------------------------------------------------------
@njit(cache=True)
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


@njit(cache=True)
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


@njit(cache=True)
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


@njit(cache=True)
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


@njit(cache=True)
def model_kinematics(kind, wheelbase, task, q, qdot, eta, Js, bias, yaw_signs, p_WE, yaw_offset):
    """(S; B) stacked (n + p)×m and (η, Ṡη, Ḃη, r) concatenated, at the state (q, q̇), from the
    plant's spatial Jacobian, spatial bias acceleration and end-effector position (see
    `split_model_kinematics`). An empty `eta` means η = η(q̇) (a plant state); a pose's r holds only
    its position (the caller adds the RPY entries). Two arrays, not six: each returned array costs
    ~0.5 µs of boxing, a view of one costs less."""
    if eta.shape[0] == 0:
        eta = actuator_velocities(kind, wheelbase, q, qdot)
    n = q.shape[0]
    S = configuration_kinematics(kind, wheelbase, q)
    m = S.shape[1]
    Sdot_eta = configuration_kinematics_rate(kind, wheelbase, q, eta)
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


# --- small dense linear algebra (float only) --------------------------------------------------
@njit(cache=True)
def matvec(M, x):
    out = np.zeros(M.shape[0])
    for i in range(M.shape[0]):
        acc = 0.0
        for j in range(M.shape[1]):
            acc += M[i, j] * x[j]
        out[i] = acc
    return out


@njit(cache=True)
def matTvec(M, x):
    """Mᵀ x."""
    out = np.zeros(M.shape[1])
    for i in range(M.shape[0]):
        for j in range(M.shape[1]):
            out[j] += M[i, j] * x[i]
    return out


@njit(cache=True)
def gram(M):
    """M Mᵀ."""
    p = M.shape[0]
    G = np.zeros((p, p))
    for i in range(p):
        for j in range(i + 1):
            acc = 0.0
            for k in range(M.shape[1]):
                acc += M[i, k] * M[j, k]
            G[i, j] = acc
            G[j, i] = acc
    return G


@njit(cache=True)
def cholesky(G):
    """(L, det G) with L Lᵀ = G for a symmetric positive definite G; (L, 0.0) with L partly
    filled when G is not positive definite (det G is then ≤ 0 up to rounding)."""
    p = G.shape[0]
    L = np.zeros((p, p))
    det = 1.0
    for i in range(p):
        for j in range(i + 1):
            acc = G[i, j]
            for k in range(j):
                acc -= L[i, k] * L[j, k]
            if i == j:
                if not acc > 0.0:
                    return L, 0.0
                L[i, i] = math.sqrt(acc)
                det *= acc
            else:
                L[i, j] = acc / L[j, j]
    return L, det


@njit(cache=True)
def cholesky_solve(L, b):
    """y with L Lᵀ y = b."""
    p = b.shape[0]
    y = np.zeros(p)
    for i in range(p):
        acc = b[i]
        for k in range(i):
            acc -= L[i, k] * y[k]
        y[i] = acc / L[i, i]
    for i in range(p - 1, -1, -1):
        acc = y[i]
        for k in range(i + 1, p):
            acc -= L[k, i] * y[k]
        y[i] = acc / L[i, i]
    return y


@njit(cache=True)
def spd_solve(G, b):
    """G⁻¹ b for a symmetric positive definite G (raises when it is not)."""
    L, det = cholesky(G)
    if det == 0.0:
        raise ValueError("a matrix that must be symmetric positive definite is not "
                         "(mass matrix D, reduced mass matrix M or SᵀS)")
    return cholesky_solve(L, b)


@njit(cache=True)
def svd_rows(B):
    """Thin SVD B = U diag(s) Vᵀ of a p×m matrix with p ≤ m, by one-sided Jacobi (Hestenes) on the
    rows: returns (U p×p, s descending, Vt p×m). A row of Vt whose s is rounding noise
    (≤ RANK_TOLERANCE · s_max) is zero: the direction is not in the row space of B, so the
    null-space projector I − VᵀV keeps it (B rank deficient)."""
    p, m = B.shape
    W = B.copy()           # rows are rotated until mutually orthogonal: W = Uᵀ B
    U = np.eye(p)
    for _ in range(60):
        rotated = False
        for i in range(p - 1):
            for j in range(i + 1, p):
                a = 0.0
                b = 0.0
                c = 0.0
                for k in range(m):
                    a += W[i, k] * W[i, k]
                    b += W[j, k] * W[j, k]
                    c += W[i, k] * W[j, k]
                if abs(c) <= 1e-15 * math.sqrt(a * b) or c == 0.0:
                    continue
                rotated = True
                zeta = (b - a) / (2.0 * c)
                t = (1.0 if zeta >= 0.0 else -1.0) / (abs(zeta) + math.sqrt(1.0 + zeta * zeta))
                cs = 1.0 / math.sqrt(1.0 + t * t)
                sn = cs * t
                for k in range(m):
                    wi, wj = W[i, k], W[j, k]
                    W[i, k] = cs * wi - sn * wj
                    W[j, k] = sn * wi + cs * wj
                for k in range(p):
                    ui, uj = U[k, i], U[k, j]
                    U[k, i] = cs * ui - sn * uj
                    U[k, j] = sn * ui + cs * uj
        if not rotated:
            break
    s = np.zeros(p)
    for i in range(p):
        acc = 0.0
        for k in range(m):
            acc += W[i, k] * W[i, k]
        s[i] = math.sqrt(acc)
    order = np.argsort(-s)
    Us = np.zeros((p, p))
    Vt = np.zeros((p, m))
    ss = np.zeros(p)
    for r in range(p):
        i = order[r]
        ss[r] = s[i]
        for k in range(p):
            Us[k, r] = U[k, i]
        if s[i] > RANK_TOLERANCE * s[order[0]]:
            for k in range(m):
                Vt[r, k] = W[i, k] / s[i]
    return Us, ss, Vt


# --- the constraint force of ConstraintProjection ----------------------------------------------
@njit(cache=True)
def constraint_force(kind, wheelbase, gamma, q, qdot, D, h, tau):
    """S τ + A λ of a built-in base kind (see `constraint_force_from`)."""
    return constraint_force_from(configuration_kinematics(kind, wheelbase, q), constraint_matrix(kind, wheelbase, q),
                                 constraint_rate_term(kind, wheelbase, q, qdot), gamma, qdot, D, h, tau)


@njit(cache=True)
def constraint_force_from(S, A, rate, gamma, qdot, D, h, tau):
    """S τ + A λ with λ from (Aᵀ D⁻¹ A) λ = −Ȧᵀq̇ − γ Aᵀq̇ − Aᵀ D⁻¹ (S τ − h), h = C q̇ + g, rate = Ȧᵀq̇:
    the force that keeps Aᵀq̈ + Ȧᵀq̇ = −γ Aᵀq̇ (see projection.py)."""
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
    K = np.zeros((k, k))
    rhs = np.zeros(k)
    for i in range(k):
        acc = -rate[i]
        for j in range(n):
            acc -= A[j, i] * (gamma * qdot[j] + y[j])
        rhs[i] = acc
        for c in range(k):
            s = 0.0
            for j in range(n):
                s += A[j, i] * X[j, c]
            K[i, c] = s
    lam = spd_solve(K, rhs)
    for i in range(n):
        for c in range(k):
            f[i] += A[i, c] * lam[c]
    return f


# --- eq. 8 and eq. 9 ---------------------------------------------------------------------------
@njit(cache=True)
def reduced_model(D, h, S, Sdot_eta):
    """(M, m) of eq. 8: M = SᵀDS, m = Sᵀ(D Ṡη + h)."""
    n, m = S.shape
    DS = np.zeros((n, m))
    for i in range(n):
        for j in range(m):
            acc = 0.0
            for k in range(n):
                acc += D[i, k] * S[k, j]
            DS[i, j] = acc
    M = np.zeros((m, m))
    for i in range(m):
        for j in range(m):
            acc = 0.0
            for k in range(n):
                acc += S[k, i] * DS[k, j]
            M[i, j] = acc
    return M, matTvec(S, matvec(D, Sdot_eta) + h)


@njit(cache=True)
def reduced_derivatives(D, h, S, Sdot_eta, eta, tau):
    """(q̇, η̇) = (S η, M⁻¹(SᵀS τ − m)) of the reduced plant (eq. 8)."""
    M, m = reduced_model(D, h, S, Sdot_eta)
    rhs = matTvec(S, matvec(S, tau)) - m
    n = S.shape[0]
    out = np.zeros(n + eta.shape[0])
    out[:n] = matvec(S, eta)
    out[n:] = spd_solve(M, rhs)
    return out


@njit(cache=True)
def inverse_dynamics(D, h, S, Sdot_eta, a, orthonormal_columns, limits):
    """τ = (SᵀS)⁻¹ Sᵀ (D (Ṡη + S a) + h) (eq. 9: = (SᵀS)⁻¹(m + M a) without forming M, m), clipped
    to ±limits when limits is not empty; a non-finite τ raises FloatingPointError."""
    qddot = Sdot_eta + matvec(S, a)
    tau = matTvec(S, matvec(D, qddot) + h)
    if not orthonormal_columns:
        StS = np.zeros((S.shape[1], S.shape[1]))
        for i in range(S.shape[1]):
            for j in range(S.shape[1]):
                acc = 0.0
                for k in range(S.shape[0]):
                    acc += S[k, i] * S[k, j]
                StS[i, j] = acc
        tau = spd_solve(StS, tau)
    if not np.all(np.isfinite(tau)):
        raise FloatingPointError("the actuation τ became non-finite")
    if limits.shape[0]:
        for i in range(tau.shape[0]):
            tau[i] = min(max(tau[i], -limits[i]), limits[i])
    return tau


# --- orientation of a pose task ------------------------------------------------------------------
@njit(cache=True)
def rpy_rotation(rpy):
    """R = Rz(yaw) Ry(pitch) Rx(roll), Drake's RollPitchYaw convention."""
    cr, sr = math.cos(rpy[0]), math.sin(rpy[0])
    cp, sp = math.cos(rpy[1]), math.sin(rpy[1])
    cy, sy = math.cos(rpy[2]), math.sin(rpy[2])
    R = np.empty((3, 3))
    R[0, 0], R[0, 1], R[0, 2] = cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr
    R[1, 0], R[1, 1], R[1, 2] = sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr
    R[2, 0], R[2, 1], R[2, 2] = -sp, cp * sr, cp * cr
    return R


@njit(cache=True)
def rotation_log(R):
    """axis·angle of a rotation matrix, angle in [0, π] (the SO(3) log), through its unit
    quaternion (Shepperd's branch choice keeps it accurate near 0 and π)."""
    t = R[0, 0] + R[1, 1] + R[2, 2]
    if t > 0.0:
        s = 2.0 * math.sqrt(t + 1.0)
        w, x, y, z = 0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = 2.0 * math.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        w, x, y, z = (R[2, 1] - R[1, 2]) / s, 0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s
    elif R[1, 1] > R[2, 2]:
        s = 2.0 * math.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        w, x, y, z = (R[0, 2] - R[2, 0]) / s, (R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s
    else:
        s = 2.0 * math.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        w, x, y, z = (R[1, 0] - R[0, 1]) / s, (R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s
    if w < 0.0:   # the same rotation; w ≥ 0 gives the angle in [0, π]
        w, x, y, z = -w, -x, -y, -z
    out = np.zeros(3)
    v = math.sqrt(x * x + y * y + z * z)
    if v > 0.0:
        k = 2.0 * math.atan2(v, w) / v
        out[0], out[1], out[2] = k * x, k * y, k * z
    return out


@njit(cache=True)
def orientation_error(rpy_desired, rpy):
    """log(R_d R_eᵀ) in world: the rotation, as axis·angle, that takes R_e to R_d."""
    R_d, R_e = rpy_rotation(rpy_desired), rpy_rotation(rpy)
    R = np.zeros((3, 3))   # R_d R_eᵀ, in loops: numba's `@` on matrices needs SciPy's BLAS
    for i in range(3):
        for j in range(3):
            for k in range(3):
                R[i, j] += R_d[i, k] * R_e[j, k]
    return rotation_log(R)


@njit(cache=True)
def rpy_rate_matrix(rpy):
    """E(rpy) with ω_W = E ṙpy for Drake's roll-pitch-yaw R = Rz(y) Ry(p) Rx(r)."""
    p, y = rpy[1], rpy[2]
    cp, sp, cy, sy = math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    E = np.zeros((3, 3))
    E[0, 0], E[0, 1] = cy * cp, -sy
    E[1, 0], E[1, 1] = sy * cp, cy
    E[2, 0], E[2, 2] = -sp, 1.0
    return E


@njit(cache=True)
def rpy_rate_matrix_dot(rpy, rpy_dot):
    """Ė(rpy, ṙpy), so that α_W = E r̈py + Ė ṙpy."""
    p, y = rpy[1], rpy[2]
    pd, yd = rpy_dot[1], rpy_dot[2]
    cp, sp, cy, sy = math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    Ed = np.zeros((3, 3))
    Ed[0, 0], Ed[0, 1] = -sy * yd * cp - cy * sp * pd, -cy * yd
    Ed[1, 0], Ed[1, 1] = cy * yd * cp - sy * sp * pd, -sy * yd
    Ed[2, 0] = -cp * pd
    return Ed


@njit(cache=True)
def pose_reference_rates(rpy, rpy_dot, rpy_ddot):
    """(ω_d, α_d) = (E ṙpy_d, E r̈py_d + Ė ṙpy_d): the reference's RPY rates as world angular
    velocity and acceleration, the coordinates of J q̇ = (v, ω)."""
    E = rpy_rate_matrix(rpy)
    out = np.zeros(6)
    out[:3] = matvec(E, rpy_dot)
    out[3:] = matvec(E, rpy_ddot) + matvec(rpy_rate_matrix_dot(rpy, rpy_dot), rpy_dot)
    return out


@njit(cache=True)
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
        e[2] = (e[2] + math.pi) % (2 * math.pi) - math.pi
    return e


@njit(cache=True)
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


# --- eq. 10-11: the resolved-acceleration law --------------------------------------------------
@njit(cache=True)
def damping_from_gram(G, det, B, threshold, max_damping):
    """λ² of the damped least-squares inverse: λ_max² (1 − (σ_min/threshold)²) when σ_min(B) is
    below the threshold, else 0. `det` is det G (BBᵀ) when known (≤ 0: not positive definite)."""
    if threshold <= 0.0:
        return 0.0
    p = G.shape[0]
    # Cheap test first: σ_min² = λ_min(G) ≥ det G / (tr G / (p − 1))^(p − 1) (AM-GM on the others).
    trace = 0.0
    for i in range(p):
        trace += G[i, i]
    if p > 1 and trace > 0.0 and det > 0.0 and det / (trace / (p - 1)) ** (p - 1) >= threshold ** 2:
        return 0.0
    sigma_min = svd_rows(B)[1][p - 1]
    if sigma_min >= threshold:
        return 0.0
    return max_damping ** 2 * (1.0 - (sigma_min / threshold) ** 2)


@njit(cache=True)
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


@njit(cache=True)
def null_space_motion(objective, gain, damping, eta, q, S, preferred, gradient):
    """z = gain ∇_η w − damping η: w = −½ |q_arm − q_pref|² (posture; ∇_η = Sᵀ ∇_q), a given
    ∇_η w (OBJECTIVE_GIVEN, e.g. manipulability), or none."""
    z = -damping * eta
    if objective == OBJECTIVE_POSTURE:
        grad_q = np.zeros(q.shape[0])
        for i in range(3, q.shape[0]):
            grad_q[i] = -(q[i] - preferred[i - 3])
        z += gain * matTvec(S, grad_q)
    elif objective == OBJECTIVE_GIVEN:
        z += gain * gradient
    return z


@njit(cache=True)
def resolved_acceleration(ref, r, task, B, Bdot_eta, eta, q, S, preferred, gradient, gains, settings,
                          velocity_limits):
    """a with B a = w, w = r̈_d + K1 ė + K0 e − Ḃη (eq. 10-11), plus the null-space motion z.

    ref = (r_d, ṙ_d, r̈_d) and e = r_d − r, ψ_e's entry wrapped to [−π, π) for a planar posture;
    for a pose e = (p_d − p, log(R_d R_eᵀ)) and the RPY rates become (ω_d, α_d)
    (`pose_error_reference`). gains = (K0; K1),
    settings = (threshold, λ_max, objective code, gain, damping, velocity-limit time constant).
    Away from singularities a = z + Bᵀ(BBᵀ)⁻¹(w − B z) = B⁺ w + N z; below the threshold
    a = B# w + N z with the damped inverse. Empty velocity_limits: no limits; else a is bounded
    so that η reaches its limit ±η_max in the time constant T, not beyond it.
    """
    p = r.shape[0]
    if task == POSE:
        ref = pose_error_reference(ref, r)
        e = ref[:p].copy()
    else:
        e = task_error(task, ref[:p], r)
    edot = ref[p:2 * p] - matvec(B, eta)
    w = ref[2 * p:] + gains[1] * edot + gains[0] * e - Bdot_eta
    z = null_space_motion(int(settings[2]), settings[3], settings[4], eta, q, S, preferred, gradient)
    G = gram(B)
    L, det = cholesky(G)
    lam2 = damping_from_gram(G, det, B, settings[0], settings[1])
    if lam2 == 0.0 and det > 0.0:
        a = z + matTvec(B, cholesky_solve(L, w - matvec(B, z)))
    else:
        B_sharp, N = damped_inverse(B, lam2)
        a = matvec(B_sharp, w) + matvec(N, z)
    if velocity_limits.shape[0]:
        T = settings[5]
        for i in range(a.shape[0]):
            a[i] = min(max(a[i], (-velocity_limits[i] - eta[i]) / T), (velocity_limits[i] - eta[i]) / T)
    return a


# --- task priority (drake_mm/task_priority.py) --------------------------------------------------
@njit(cache=True)
def priority_resolve(Bs, ws, sizes, threshold, max_damping, rank_tolerance):
    """The recursive task-priority resolution (task_priority.py's module doc), tasks stacked:
    rows sizes[0] of Bs/ws are task 1's (B_1, w_1), and so on. Per task C = B_k N_{k−1},
    a += C# (w_k − B_k a) with the damped inverse of C (λ² by the RAC's rule on σ_min(C), 0 when C
    has fewer singular values than rows), N −= C⁺C with the rank-thresholded pseudo-inverse
    (σ > rank_tolerance · max(1, σ_max)). Returns (a without the null-space term, N_K, [λ²_k])."""
    m = Bs.shape[1]
    a = np.zeros(m)
    N = np.eye(m)
    damping = np.zeros(sizes.shape[0])
    start = 0
    for t in range(sizes.shape[0]):
        k = sizes[t]
        Bk = Bs[start:start + k]
        C = np.zeros((k, m))
        for i in range(k):
            for j in range(m):
                acc = 0.0
                for l in range(m):
                    acc += Bk[i, l] * N[l, j]
                C[i, j] = acc
        U, sv, Vt = svd_rows(C)   # its own cut (1e-13 σ_max) is below rank_tolerance's
        count = min(k, m)   # singular values of a k×m matrix
        sigma_min = 0.0 if count < k else sv[k - 1]
        lam2 = 0.0
        if threshold > 0.0 and sigma_min < threshold:
            lam2 = max_damping ** 2 * (1.0 - (sigma_min / threshold) ** 2)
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


def _all_kernels():
    return [v for v in globals().values() if hasattr(v, "py_func") and hasattr(v, "stats")]


def compiled_this_process() -> dict:
    """{kernel name: signatures compiled in this process rather than loaded from numba's cache}."""
    return {k.__name__: sum(k.stats.cache_misses.values()) for k in _all_kernels() if k.stats.cache_misses}


def warm_up() -> None:
    """Compiles (or loads from numba's cache) every kernel for the argument types the library passes:
    float64 arrays, C-ordered except the plant's matrices (D, the spatial Jacobian), which pydrake
    returns in Fortran order; the systems' vector inputs (a, τ, the reference) arrive as read-only
    views (`leaf_system.input_vector`), tests and users pass writable arrays: both are compiled.

    setup.sh calls it once after installing, so no run compiles. numba caches next to this file
    (`__pycache__`) when it can write there, else in the user's cache directory (NUMBA_CACHE_DIR,
    default ~/.cache/numba): an install into a read-only site-packages compiles once per user,
    not once per process.
    """
    q = np.array([0.1, 0.2, 0.3, 0.2, -0.4, 0.5])
    n = q.size
    D = np.asfortranarray(np.eye(n) * 2.0)   # as CalcMassMatrix returns it
    h = np.ones(n)
    Js = np.asfortranarray(np.ones((6, n)))  # as CalcJacobianSpatialVelocity returns it
    for kind in (DIFFERENTIAL_DRIVE, OMNIDIRECTIONAL, CAR_LIKE):
        m = n - (1 if kind == DIFFERENTIAL_DRIVE else 0 if kind == OMNIDIRECTIONAL else 2)
        eta = np.linspace(0.1, 0.4, m)
        qdot = configuration_velocities(kind, 0.5, q, eta)
        plant_state(kind, 0.5, np.concatenate((q, eta)), n)
        constraint_matrix(kind, 0.5, q)
        constraint_rate_term(kind, 0.5, q, qdot)
        eta_view = eta.copy()
        eta_view.setflags(write=False)
        for tau in (eta, eta_view):
            constraint_force(kind, 0.5, 20.0, q, qdot, D, h, tau)
        for task in (PLANAR_POSTURE, POSE):
            for given_eta in (np.zeros(0), eta):
                eta_, S, Sdot_eta, B, Bdot_eta, r = split_model_kinematics(*model_kinematics(
                    kind, 0.5, task, q, qdot, given_eta, Js, np.ones(6), np.ones(n), np.ones(3), 0.1), n)
            p = B.shape[0]
            reduced_model(D, h, S, Sdot_eta)
            ref_view = np.zeros(3 * p)
            ref_view.setflags(write=False)
            for view, ref in ((eta, np.zeros(3 * p)), (eta_view, ref_view)):
                inverse_dynamics(D, h, S, Sdot_eta, view, kind != CAR_LIKE, np.zeros(0))
                reduced_derivatives(D, h, S, Sdot_eta, eta, view)
                resolved_acceleration(ref, np.zeros(p), task, B, Bdot_eta, eta, q, S, np.zeros(n - 3), np.zeros(m),
                                      np.ones((2, p)), np.array([0.02, 0.05, 1.0, 25.0, 10.0, 0.05]), np.zeros(0))
            null_space_motion(OBJECTIVE_POSTURE, 1.0, 0.0, eta, q, S, np.zeros(n - 3), np.zeros(m))
            G = gram(B)
            damping_from_gram(G, cholesky(G)[1], B, 0.02, 0.05)
            damped_inverse(B, 0.01)
            # The Robot API's and a custom constraint's path: the leaf formulas on their own.
            J = np.zeros((p, n))
            task_jacobian_from_spatial(task, Js, h, J)
            task_bias_from_spatial(task, np.ones(6), np.zeros(p))
            posture_kinematics(J, S, np.zeros(p), Sdot_eta, np.zeros((p, m)), np.zeros(p))
            task_position_part(task, np.ones(3), q, 0.1, h, np.zeros(p))
            constraint_force_from(S, constraint_matrix(kind, 0.5, q), constraint_rate_term(kind, 0.5, q, qdot),
                                  20.0, qdot, D, h, eta)
    spd_solve(D, h)
    svd_rows(np.ones((3, 4)))
    for m in (4, 6):
        priority_resolve(np.ones((3, m)), np.ones(3), np.array([2, 1]), 0.02, 0.05, 1e-9)
    rpy = np.array([0.1, 0.2, 0.3])
    orientation_error(rpy, rpy)
    for task, size in ((PLANAR_POSTURE, 3), (POSITION, 3), (POSE, 6)):
        task_error(task, np.zeros(size), np.zeros(size))
    rpy_rate_matrix(rpy)
    rpy_rate_matrix_dot(rpy, rpy)
    pose_reference_rates(rpy, rpy, rpy)


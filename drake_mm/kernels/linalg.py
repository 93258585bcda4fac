"""Small dense linear algebra for the compiled kernels (float only).

numba's np.linalg and matrix `@` need SciPy's LAPACK/BLAS (not a dependency), and at the
sizes of this model (≤ 20) explicit loops are faster than a library call anyway: products,
a Cholesky factorization and solve, and a one-sided Jacobi SVD.
"""

import math

import numpy as np

from drake_mm.kernels.cache import cached_njit

RANK_TOLERANCE = 1e-13   # singular values below this × σ_max are rounding noise (svd_rows)


@cached_njit
def matvec(M, x):
    """M x (Mᵀ x as matvec(M.T, x))."""
    out = np.zeros(M.shape[0])
    for i in range(M.shape[0]):
        acc = 0.0
        for j in range(M.shape[1]):
            acc += M[i, j] * x[j]
        out[i] = acc
    return out


@cached_njit
def matmul(X, Y):
    """X Y (Xᵀ Y as matmul(X.T, Y))."""
    out = np.zeros((X.shape[0], Y.shape[1]))
    for i in range(X.shape[0]):
        for k in range(X.shape[1]):
            x = X[i, k]
            for j in range(Y.shape[1]):
                out[i, j] += x * Y[k, j]
    return out


@cached_njit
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


@cached_njit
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


@cached_njit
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


@cached_njit
def spd_solve(G, b):
    """G⁻¹ b for a symmetric positive definite G (raises when it is not)."""
    L, det = cholesky(G)
    if det == 0.0:
        raise ValueError("a matrix that must be symmetric positive definite is not "
                         "(mass matrix D, reduced mass matrix M or SᵀS)")
    return cholesky_solve(L, b)


@cached_njit
def _rotate_rows(X, i, j, cs, sn):
    """Rows (x_i, x_j) ← (cs x_i − sn x_j, sn x_i + cs x_j), a Givens rotation, in place."""
    for k in range(X.shape[1]):
        xi, xj = X[i, k], X[j, k]
        X[i, k] = cs * xi - sn * xj
        X[j, k] = sn * xi + cs * xj


@cached_njit
def svd_rows(B):
    """Thin SVD B = U diag(s) Vᵀ of a p×m matrix with p ≤ m, by one-sided Jacobi (Hestenes) on the
    rows: returns (U p×p, s descending, Vt p×m). A row of Vt whose s is rounding noise
    (≤ RANK_TOLERANCE · s_max) is zero: the direction is not in the row space of B, so the
    null-space projector I − VᵀV keeps it (B rank deficient)."""
    p, m = B.shape
    W = B.copy()           # rows are rotated until mutually orthogonal: W = Uᵀ B
    Ut = np.eye(p)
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
                _rotate_rows(W, i, j, cs, sn)
                _rotate_rows(Ut, i, j, cs, sn)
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
            Us[k, r] = Ut[i, k]
        if s[i] > RANK_TOLERANCE * s[order[0]]:
            for k in range(m):
                Vt[r, k] = W[i, k] / s[i]
    return Us, ss, Vt


@cached_njit
def smallest_singular_value(B, s):
    """σ_min of a p×m matrix B from its singular values s (`svd_rows`): s[p−1], or exactly 0 when
    p > m (rank ≤ m < p; the Jacobi SVD would return rounding noise there)."""
    p, m = B.shape
    return 0.0 if p > m else s[p - 1]

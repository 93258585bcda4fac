"""The wheel constraints of the built-in base kinds as leaf formulas (eq. 2, 3, 12, 13).

Each base kind is one leaf function holding its five formulas, selected by a term code:
A(q) (CONSTRAINT_MATRIX), S(q) (CONFIGURATION_KINEMATICS), Ṡη with q̇ = S η
(CONFIGURATION_KINEMATICS_RATE), Ȧ(q, q̇)ᵀq̇ (CONSTRAINT_RATE_TERM) and η(q̇)
(ACTUATOR_VELOCITIES). A leaf writes the matrix terms into `mat` and the vector terms into
`vec` (both arrive zeroed), in the subset of Python that numba and plain Python both run, so
`constraints` runs the same source as Python on AutoDiffXd and symbolic arrays (`py_func`).
`base_matrix` and `base_vector` are the compiled entry points by kind code (float only).

The base occupies q[0:3] = (x, y, φ); a car-like base's steering angle is δ = q[3] and its
wheelbase L is the `wheelbase` argument (unused by the other kinds).
"""

import numpy as np

from drake_mm.kernels.cache import cached_njit
from drake_mm.kernels.linalg import matvec

DIFFERENTIAL_DRIVE, OMNIDIRECTIONAL, CAR_LIKE = 0, 1, 2
CONSTRAINT_MATRIX, CONFIGURATION_KINEMATICS = 0, 1   # the matrix terms
CONFIGURATION_KINEMATICS_RATE, CONSTRAINT_RATE_TERM, ACTUATOR_VELOCITIES = 2, 3, 4   # the vector terms
MATRIX_TERMS = (CONSTRAINT_MATRIX, CONFIGURATION_KINEMATICS)


@cached_njit
def differential_drive(term, q, x, wheelbase, mat, vec):
    """Unicycle without lateral slip (eq. 12, 13); x is η for Ṡη, q̇ for Ȧᵀq̇ and η(q̇)."""
    c, s = np.cos(q[2]), np.sin(q[2])
    if term == CONSTRAINT_MATRIX:   # A = [sin φ, −cos φ, 0, ...]ᵀ
        mat[0, 0] = s
        mat[1, 0] = -c
    elif term == CONFIGURATION_KINEMATICS:   # S_v = (cos φ, sin φ, 0, ...), then the identity on (φ, arm)
        mat[0, 0] = c
        mat[1, 0] = s
        for i in range(2, mat.shape[0]):
            mat[i, i - 1] = 1.0
    elif term == CONFIGURATION_KINEMATICS_RATE:   # only the heading turns the forward direction
        turn = x[1] * x[0]   # φ̇ v
        vec[0] = -s * turn
        vec[1] = c * turn
    elif term == CONSTRAINT_RATE_TERM:
        vec[0] = x[2] * (c * x[0] + s * x[1])
    else:   # η = Sᵀ q̇ (SᵀS = I): exact when Aᵀq̇ = 0, least squares otherwise
        vec[0] = c * x[0] + s * x[1]
        for i in range(1, vec.shape[0]):
            vec[i] = x[i + 1]


@cached_njit
def omnidirectional(term, q, x, wheelbase, mat, vec):
    """No wheel constraint (k = 0): S = I, η = q̇; A, Ṡη and Ȧᵀq̇ are empty or zero."""
    if term == CONFIGURATION_KINEMATICS:
        for i in range(mat.shape[0]):
            mat[i, i] = 1.0
    elif term == ACTUATOR_VELOCITIES:
        for i in range(vec.shape[0]):
            vec[i] = x[i]


@cached_njit
def car_like(term, q, x, wheelbase, mat, vec):
    """Bicycle (Ackermann) base: no lateral slip of the rear and of the front wheel (k = 2)."""
    phi, delta = q[2], q[3]
    if term == CONSTRAINT_MATRIX:   # columns rear and front wheel
        mat[0, 0] = np.sin(phi)
        mat[1, 0] = -np.cos(phi)
        mat[0, 1] = np.sin(phi + delta)
        mat[1, 1] = -np.cos(phi + delta)
        mat[2, 1] = -wheelbase * np.cos(delta)
    elif term == CONFIGURATION_KINEMATICS:   # S_v = (cos φ, sin φ, tan δ / L, 0, ...), then the identity on (δ, arm)
        mat[0, 0] = np.cos(phi)
        mat[1, 0] = np.sin(phi)
        mat[2, 0] = np.tan(delta) / wheelbase
        for i in range(3, mat.shape[0]):
            mat[i, i - 2] = 1.0
    elif term == CONFIGURATION_KINEMATICS_RATE:   # φ̇ = v tan δ / L turns S_v, δ̇ changes its tan δ / L
        v, delta_dot = x[0], x[1]
        phi_dot = v * np.tan(delta) / wheelbase
        vec[0] = -np.sin(phi) * phi_dot * v
        vec[1] = np.cos(phi) * phi_dot * v
        vec[2] = v * delta_dot / (wheelbase * np.cos(delta) ** 2)
    elif term == CONSTRAINT_RATE_TERM:
        vec[0] = x[2] * (np.cos(phi) * x[0] + np.sin(phi) * x[1])
        vec[1] = ((x[2] + x[3]) * (np.cos(phi + delta) * x[0] + np.sin(phi + delta) * x[1])
                  + wheelbase * np.sin(delta) * x[3] * x[2])
    else:   # η = S⁺ q̇: S_v is orthogonal to the other (unit) columns, so v = S_vᵀ q̇ / |S_v|²
        t = np.tan(delta) / wheelbase
        vec[0] = (np.cos(phi) * x[0] + np.sin(phi) * x[1] + t * x[2]) / (1 + t * t)
        for i in range(1, vec.shape[0]):
            vec[i] = x[i + 2]


LEAVES = {DIFFERENTIAL_DRIVE: differential_drive, OMNIDIRECTIONAL: omnidirectional, CAR_LIKE: car_like}


@cached_njit
def num_constraints(kind):
    """k of a base kind."""
    return 1 if kind == DIFFERENTIAL_DRIVE else 0 if kind == OMNIDIRECTIONAL else 2


@cached_njit
def term_size(term, n, k):
    """The columns of A (k) or S (n − k); the length of Ṡη (n), Ȧᵀq̇ (k) or η (n − k)."""
    if term == CONSTRAINT_MATRIX or term == CONSTRAINT_RATE_TERM:
        return k
    return n if term == CONFIGURATION_KINEMATICS_RATE else n - k


@cached_njit
def _fill(term, kind, wheelbase, q, x, mat, vec):
    """The leaf of `kind` (the compiled counterpart of LEAVES[kind])."""
    if kind == DIFFERENTIAL_DRIVE:
        differential_drive(term, q, x, wheelbase, mat, vec)
    elif kind == OMNIDIRECTIONAL:
        omnidirectional(term, q, x, wheelbase, mat, vec)
    else:
        car_like(term, q, x, wheelbase, mat, vec)


@cached_njit
def base_matrix(term, kind, wheelbase, q):
    """A(q) (CONSTRAINT_MATRIX, n×k) or S(q) (CONFIGURATION_KINEMATICS, n×(n−k)) of a base kind."""
    n = q.shape[0]
    mat = np.zeros((n, term_size(term, n, num_constraints(kind))))
    _fill(term, kind, wheelbase, q, q, mat, np.zeros(0))
    return mat


@cached_njit
def base_vector(term, kind, wheelbase, q, x):
    """Ṡη (x = η), Ȧᵀq̇ or η(q̇) (x = q̇) of a base kind."""
    vec = np.zeros(term_size(term, q.shape[0], num_constraints(kind)))
    _fill(term, kind, wheelbase, q, x, np.zeros((0, 0)), vec)
    return vec


@cached_njit
def configuration_velocities(kind, wheelbase, q, eta):
    """q̇ = S(q) η (eq. 2)."""
    return matvec(base_matrix(CONFIGURATION_KINEMATICS, kind, wheelbase, q), eta)


@cached_njit
def plant_state(kind, wheelbase, x, n):
    """(q, q̇ = S(q) η) from a reduced state x = (q, η)."""
    out = np.zeros(2 * n)
    out[:n] = x[:n]
    out[n:] = configuration_velocities(kind, wheelbase, x[:n], x[n:])
    return out

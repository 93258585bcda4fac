"""Wheel constraints of the base: A(q) (eq. 3, 12), S(q) (eq. 2, 13) and their rates.

The base occupies q[0:3] = (x, y, φ) (validated by `description`). Every
built-in kind (differential_drive, omnidirectional, car_like) works for float,
AutoDiffXd and symbolic Expression arrays, so the closed-form models
(`closed_form`) use the same code as the simulation: their formulas are the
leaf kernels of `drake_mm.kernels` (compiled for floats, run as Python for
object arrays). `CustomConstraint` takes
a user's A(q) (a Python callable) and derives S and, through AutoDiffXd, the rates.
"""

import numpy as np
from pydrake.autodiffutils import AutoDiffXd, InitializeAutoDiff

from drake_mm import kernels
from drake_mm.description.types import RobotDescription


def _is_float(*arrays) -> bool:
    return not any(getattr(a, "dtype", None) == object for a in arrays)


class _KernelBase:
    """A built-in base kind: its formulas are the leaf kernel `kernels.LEAVES[code]`.

    Float arrays go through the compiled entry points by kind code (`kernels.base_matrix`,
    `kernels.base_vector`, one call each); object arrays (AutoDiffXd, symbolic Expression)
    through the same leaf run as Python."""
    code: int
    wheelbase = 0.0
    n: int
    num_constraints: int

    @property
    def num_actuators(self) -> int:
        """m = n − k, the size of η and τ."""
        return self.n - self.num_constraints

    def _term(self, term, q, x=None):
        """One of the kind's formulas (a `kernels` term code) at q (and x = η or q̇)."""
        if _is_float(q, x):
            if term in kernels.MATRIX_TERMS:
                return kernels.base_matrix(term, self.code, self.wheelbase, *kernels.floats(q))
            return kernels.base_vector(term, self.code, self.wheelbase, *kernels.floats(q, x))
        size = kernels.term_size(term, self.n, self.num_constraints)
        matrix = term in kernels.MATRIX_TERMS
        out = kernels.zeros_for((self.n, size) if matrix else size, q, x)
        empty = kernels.zeros_for(0 if matrix else (0, 0), q, x)
        kernels.LEAVES[self.code].py_func(term, q, q if x is None else x, self.wheelbase,
                                          *((out, empty) if matrix else (empty, out)))
        return out

    def constraint_matrix(self, q):
        """A(q), n×k (eq. 3): the constraints are Aᵀq̇ = 0."""
        return self._term(kernels.CONSTRAINT_MATRIX, q)

    def configuration_kinematics(self, q):
        """S(q), n×(n−k) (eq. 2): q̇ = S(q) η."""
        return self._term(kernels.CONFIGURATION_KINEMATICS, q)

    def configuration_kinematics_rate(self, q, eta):
        """Ṡ(q, q̇) η with q̇ = S η."""
        return self._term(kernels.CONFIGURATION_KINEMATICS_RATE, q, eta)

    def constraint_rate_term(self, q, qdot):
        """Ȧ(q, q̇)ᵀ q̇, the velocity-product term of d/dt (Aᵀq̇)."""
        return self._term(kernels.CONSTRAINT_RATE_TERM, q, qdot)

    def actuator_velocities(self, q, qdot):
        """η from q̇: exact when Aᵀq̇ = 0, least squares otherwise."""
        return self._term(kernels.ACTUATOR_VELOCITIES, q, qdot)

    def configuration_velocities(self, q, eta):
        """q̇ = S(q) η."""
        if _is_float(q, eta):
            return kernels.configuration_velocities(self.code, self.wheelbase, *kernels.floats(q, eta))
        return self.configuration_kinematics(q) @ eta


class DifferentialDrive(_KernelBase):
    """Unicycle base without lateral slip at the axle midpoint (eq. 12, 13).

    A(q) = [sin φ, -cos φ, 0, ..., 0]ᵀ, so Aᵀq̇ = 0 forbids sideways motion, and
    η = (v, φ̇, q̇_arm): the forward speed, the turn rate and the arm's rates.
    """
    kind = "differential_drive"
    code = kernels.DIFFERENTIAL_DRIVE
    num_constraints = 1
    orthonormal_columns = True   # SᵀS = I, so eq. 9 needs no solve

    def __init__(self, num_positions: int, position_names: list[str]):
        self.n = num_positions
        self.velocity_names = ["v", f"{position_names[2]}_dot"] + [f"{p}_dot" for p in position_names[3:]]

    # --- wheels ---------------------------------------------------------------
    @staticmethod
    def wheel_speeds(eta, wheel_radius: float, axle_track: float):
        """(ω_left, ω_right) in rad/s from η = (v, φ̇, ...):
        ω_L = (v − φ̇ b/2)/r, ω_R = (v + φ̇ b/2)/r (wheels at ±b/2 across the axle midpoint)."""
        v, w = eta[0], eta[1]
        half = 0.5 * axle_track
        return (v - w * half) / wheel_radius, (v + w * half) / wheel_radius

    @staticmethod
    def wheel_torques(tau, wheel_radius: float, axle_track: float):
        """(τ_left, τ_right) in N·m from the base actuation τ = (F, T_φ, ...).

        F is the force along the heading (N, the actuation of v) and T_φ the
        torque about world up (N·m, of φ̇). Power balance F v + T_φ φ̇ = τ_L ω_L + τ_R ω_R
        with the wheel speeds above gives F = (τ_L + τ_R)/r and T_φ = b (τ_R − τ_L)/(2 r):
        τ_R = r F/2 + r T_φ/b, τ_L = r F/2 − r T_φ/b.
        """
        F, T = tau[0], tau[1]
        common = 0.5 * wheel_radius * F
        differential = wheel_radius * T / axle_track
        return common - differential, common + differential


class Omnidirectional(_KernelBase):
    """A base with no wheel constraint (k = 0): S = I, η = q̇."""
    kind = "omnidirectional"
    code = kernels.OMNIDIRECTIONAL
    num_constraints = 0
    orthonormal_columns = True

    def __init__(self, num_positions: int, position_names: list[str]):
        self.n = num_positions
        self.velocity_names = [f"{p}_dot" for p in position_names]


class CarLike(_KernelBase):
    """Bicycle (Ackermann) base: rear axle midpoint (x, y), heading φ, steering angle δ = q[3].

    Two no-lateral-slip constraints (k = 2), rear and front wheel (wheelbase L):
        sin φ ẋ − cos φ ẏ = 0
        sin(φ+δ) ẋ − cos(φ+δ) ẏ − L cos δ φ̇ = 0
    η = (v, δ̇, q̇_arm): the rear-axle forward speed, the steering rate and the arm's
    rates, q̇ = S η with S_v = (cos φ, sin φ, tan δ / L, 0, ...) and S_δ̇ = e_δ.
    S is singular at δ = ±π/2 (tan δ): keep |δ| well below π/2 (a real car's
    steering stops at about 35°). SᵀS ≠ I (|S_v|² = 1 + tan²δ/L²).
    """
    kind = "car_like"
    code = kernels.CAR_LIKE
    num_constraints = 2
    orthonormal_columns = False

    def __init__(self, num_positions: int, position_names: list[str], wheelbase: float):
        if num_positions < 4:
            raise ValueError("a car-like base needs q = (x, y, φ, δ, ...): at least 4 positions")
        if not wheelbase > 0:
            raise ValueError(f"wheelbase: expected a positive length, got {wheelbase!r}")
        self.n = num_positions
        self.wheelbase = float(wheelbase)
        self.velocity_names = ["v", f"{position_names[3]}_dot"] + [f"{p}_dot" for p in position_names[4:]]


class CustomConstraint:
    """A user-supplied constraint matrix A(q) (n×k, a Python callable).

    S(q) is the orthonormal basis of the null space of Aᵀ closest to a reference
    basis E (Löwdin / polar orthonormalization of the projection P(q) E, with
    P = I − A(AᵀA)⁻¹Aᵀ):  S = P E (Eᵀ P E)^(−1/2).  It is smooth in q wherever
    Eᵀ P E is nonsingular, has a fixed sign and column order (the columns follow
    E's), and S = E where E already spans the null space. E is
    `reference_basis`: None (the SVD basis of null(Aᵀ) at `reference_q`,
    default q = 0), a constant n×(n−k) array, or a callable q -> n×(n−k)
    (needed when the null space turns through 90° from any fixed E, e.g. a
    unicycle's forward direction over a full turn of the heading). A near-singular
    Eᵀ P E (σ_min < 1e-6) raises instead of returning a jumping basis.

    Ṡη and Ȧᵀq̇ come from the derivatives of A and E along q̇ through the chain rule of
    S = P E (Eᵀ P E)^(−1/2) (`_basis_and_rate`). Those derivatives are exact, through Drake's
    AutoDiffXd, when A_fn (and a callable reference basis) accept AutoDiffXd arrays (build
    arrays with `dtype=q.dtype`); a callable that only takes floats (it raises TypeError on
    AutoDiffXd) gets central differences along q̇ instead (step 1e-5 / max(1, |q̇|), about 1e-9
    relative). `exact_rates` says which. The model itself is float only (no closed form, no
    manipulability objective). Use with `Robot(description, constraint=...)` or
    `PlantModel(..., constraint=...)`.
    """
    kind = "custom"
    orthonormal_columns = True
    FD_STEP = 1e-5
    MIN_SINGULAR_VALUE = 1e-6

    def __init__(self, A_fn, num_positions: int, velocity_names=None, reference_basis=None,
                 reference_q=None):
        self.n = int(num_positions)
        self._A_fn = A_fn
        q_ref = np.zeros(self.n) if reference_q is None else np.asarray(reference_q, float)
        A0 = self.constraint_matrix(q_ref)
        self.num_constraints = A0.shape[1]
        m = self.n - self.num_constraints
        if reference_basis is None:
            _, _, Vt = np.linalg.svd(A0.T) if self.num_constraints else (None, None, np.eye(self.n))
            reference_basis = Vt[self.num_constraints:].T.copy()
        if callable(reference_basis):
            self._E = reference_basis
        else:
            E = np.asarray(reference_basis, float)
            if E.shape != (self.n, m):
                raise ValueError(f"reference_basis: expected shape {(self.n, m)}, got {E.shape}")
            self._E = lambda q: E
        self.velocity_names = (list(velocity_names) if velocity_names is not None
                               else [f"eta_{i + 1}" for i in range(m)])
        if len(self.velocity_names) != m:
            raise ValueError(f"velocity_names: expected {m} names (n − k), got {len(self.velocity_names)}")
        self._A_rate = _DirectionalDerivative(self._A_fn, q_ref, self.FD_STEP)
        self._E_rate = _DirectionalDerivative(self._E, q_ref, self.FD_STEP)
        self.exact_rates = self._A_rate.exact and self._E_rate.exact

    @property
    def num_actuators(self) -> int:
        return self.n - self.num_constraints

    def _checked(self, A):
        A = np.asarray(A, dtype=float)
        if A.ndim == 1:
            A = A.reshape(self.n, -1)
        if A.shape[0] != self.n or not np.all(np.isfinite(A)):
            raise ValueError(f"A_fn(q): expected a finite {self.n}×k array, got shape {A.shape}")
        return A

    def constraint_matrix(self, q):
        return self._checked(self._A_fn(np.asarray(q, dtype=float)))

    def _projected_basis(self, q, A, E):
        """(P E, X = (AᵀA)⁻¹ Aᵀ E, and (w, V), the eigen-decomposition of G = Eᵀ P E), P E = E − A X."""
        X = np.linalg.lstsq(A, E, rcond=None)[0] if A.shape[1] else np.zeros((0, E.shape[1]))
        PE = E - A @ X
        G = E.T @ PE   # = (PE)ᵀ(PE), symmetric positive semi-definite
        w, V = np.linalg.eigh(0.5 * (G + G.T))
        if w[0] < self.MIN_SINGULAR_VALUE ** 2:
            raise ValueError(f"CustomConstraint: the reference basis is (nearly) orthogonal to the null space of "
                             f"A(q)ᵀ at q = {q} (σ_min² = {w[0]:.3g}); pass a reference_basis that follows it")
        return PE, X, w, V

    def configuration_kinematics(self, q):
        q = np.asarray(q, dtype=float)
        PE, _, w, V = self._projected_basis(q, self.constraint_matrix(q), np.asarray(self._E(q), dtype=float))
        return PE @ (V @ np.diag(w ** -0.5) @ V.T)

    def _basis_and_rate(self, q, qdot):
        """(S, Ṡ) with Ṡ = dS/dt along q̇, by the chain rule through S = P E R, R = G^(−1/2),
        G = Eᵀ P E: d(PE) from dA and dE; dR from R² = G⁻¹ in G's eigenbasis V,
        (Vᵀ dR V)_ij = −(Vᵀ dG V)_ij / (w_i w_j (r_i + r_j)) with r = w^(−1/2)."""
        A, dA = self._A_rate(q, qdot)
        A = self._checked(A)
        dA = dA.reshape(A.shape)
        E, dE = self._E_rate(q, qdot)
        PE, X, w, V = self._projected_basis(q, A, E)
        if A.shape[1]:
            dK = dA.T @ A + A.T @ dA   # K = AᵀA, X = K⁻¹ Aᵀ E
            dX = np.linalg.solve(A.T @ A, dA.T @ E + A.T @ dE - dK @ X)
            dPE = dE - dA @ X - A @ dX
        else:
            dPE = dE
        dG = dE.T @ PE + E.T @ dPE
        r = w ** -0.5
        C = -(V.T @ (0.5 * (dG + dG.T)) @ V) / np.outer(w, w)
        R = V @ np.diag(r) @ V.T
        dR = V @ (C / np.add.outer(r, r)) @ V.T
        return PE @ R, dPE @ R + PE @ dR

    def configuration_kinematics_rate(self, q, eta):
        q, eta = np.asarray(q, dtype=float), np.asarray(eta, dtype=float)
        qdot = self.configuration_kinematics(q) @ eta
        return self._basis_and_rate(q, qdot)[1] @ eta

    def constraint_rate_term(self, q, qdot):
        q, qdot = np.asarray(q, dtype=float), np.asarray(qdot, dtype=float)
        A, dA = self._A_rate(q, qdot)
        return dA.reshape(self._checked(A).shape).T @ qdot

    def actuator_velocities(self, q, qdot):
        """η = Sᵀ q̇ (least squares, S orthonormal)."""
        return self.configuration_kinematics(q).T @ np.asarray(qdot, dtype=float)

    def configuration_velocities(self, q, eta):
        """q̇ = S(q) η."""
        return self.configuration_kinematics(q) @ np.asarray(eta, dtype=float)


class _DirectionalDerivative:
    """(f(q), d/dt f(q + t q̇) at t = 0) of a matrix function f: exact through AutoDiffXd (q seeded
    with q̇) when f accepts AutoDiffXd arrays, else (f raises TypeError on them) central differences
    with step `fd_step` / max(1, |q̇|)."""

    def __init__(self, fn, q_probe, fd_step: float):
        self._fn, self._step = fn, fd_step
        try:
            fn(InitializeAutoDiff(q_probe, np.ones((q_probe.size, 1)))[:, 0])
            self.exact = True
        except TypeError:
            self.exact = False

    def __call__(self, q, qdot):
        if self.exact:
            out = np.asarray(self._fn(InitializeAutoDiff(q, qdot.reshape(-1, 1))[:, 0]))
            return _values(out), _first_derivatives(out)
        h = self._step / max(1.0, float(np.max(np.abs(qdot), initial=0.0)))
        ahead, behind = (np.asarray(self._fn(q + s * qdot), dtype=float) for s in (h, -h))
        return np.asarray(self._fn(q), dtype=float), (ahead - behind) / (2 * h)


# AutoDiffXd entries' values and first derivatives; plain numbers (constant entries) have none.
_values = np.vectorize(lambda x: x.value() if isinstance(x, AutoDiffXd) else float(x), otypes=[float])
_first_derivatives = np.vectorize(lambda x: x.derivatives()[0] if isinstance(x, AutoDiffXd) and x.derivatives().size
                                  else 0.0, otypes=[float])


_KINDS = {cls.kind: cls for cls in (DifferentialDrive, Omnidirectional, CarLike)}


def make_base_constraint(description: RobotDescription):
    names = description.position_names   # the DH rows, then an arm file's joints
    if description.base.kind == "differential_drive_wheels":   # a robot file's wheel angles in q
        from drake_mm.model.wheel_rolling import make_wheel_constraint
        return make_wheel_constraint(description)
    if description.base.kind == "car_like":
        return CarLike(len(names), names, description.base.wheelbase)
    return _KINDS[description.base.kind](len(names), names)

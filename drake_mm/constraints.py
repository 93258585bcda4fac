"""Wheel constraints of the base: A(q) (eq. 3, 12), S(q) (eq. 2, 13) and their rates.

The base occupies q[0:3] = (x, y, φ) (validated by `description`). Every
function works for float, AutoDiffXd and symbolic Expression arrays, so the
closed-form models (`closed_form`) use the same code as the simulation.
"""

import math

import numpy as np

from drake_mm.description import RobotDescription


def _zeros(shape, like):
    return np.zeros(shape, dtype=float if like.dtype != object else object)


class DifferentialDrive:
    """Unicycle base without lateral slip at the axle midpoint (eq. 12, 13).

    A(q) = [sin φ, -cos φ, 0, ..., 0]ᵀ, so Aᵀq̇ = 0 forbids sideways motion, and
    η = (v, φ̇, q̇_arm): the forward speed, the turn rate and the arm's rates.
    """
    kind = "differential_drive"
    num_constraints = 1
    orthonormal_columns = True   # SᵀS = I, so eq. 9 needs no solve

    def __init__(self, num_positions: int, position_names: list[str]):
        self.n = num_positions
        self.velocity_names = ["v", f"{position_names[2]}_dot"] + [f"{p}_dot" for p in position_names[3:]]
        self._S_constant = np.zeros((num_positions, num_positions - 1))
        self._S_constant[2:, 1:] = np.eye(num_positions - 2)

    @property
    def num_actuators(self) -> int:
        return self.n - 1

    def constraint_matrix(self, q):
        """A(q), n×k (eq. 12)."""
        A = _zeros((self.n, 1), q)
        A[0, 0] = np.sin(q[2])
        A[1, 0] = -np.cos(q[2])
        return A

    def configuration_kinematics(self, q):
        """S(q), n×(n−k) (eq. 13): q̇ = S(q) η."""
        if q.dtype == float:   # the hot path: a copy of the constant part, two entries set
            S = self._S_constant.copy()
            S[0, 0] = math.cos(q[2])
            S[1, 0] = math.sin(q[2])
            return S
        S = _zeros((self.n, self.n - 1), q)
        S[0, 0] = np.cos(q[2])
        S[1, 0] = np.sin(q[2])
        for i in range(2, self.n):
            S[i, i - 1] = 1
        return S

    def configuration_kinematics_rate(self, q, eta):
        """Ṡ(q, q̇) η with q̇ = S η: only the heading turns the forward direction."""
        out = _zeros(self.n, q)
        w = eta[1] * eta[0]   # φ̇ v
        out[0] = -np.sin(q[2]) * w
        out[1] = np.cos(q[2]) * w
        return out

    def constraint_rate_term(self, q, qdot):
        """Ȧ(q, q̇)ᵀ q̇, the velocity-product term of d/dt (Aᵀq̇)."""
        return np.array([qdot[2] * (np.cos(q[2]) * qdot[0] + np.sin(q[2]) * qdot[1])])

    def actuator_velocities(self, q, qdot):
        """η from q̇ (exact when Aᵀq̇ = 0; least squares otherwise; SᵀS = I here)."""
        eta = np.array(qdot[1:], dtype=float if q.dtype != object else object)
        eta[0] = np.cos(q[2]) * qdot[0] + np.sin(q[2]) * qdot[1]
        return eta


class Omnidirectional:
    """A base with no wheel constraint (k = 0): S = I, η = q̇."""
    kind = "omnidirectional"
    num_constraints = 0
    orthonormal_columns = True

    def __init__(self, num_positions: int, position_names: list[str]):
        self.n = num_positions
        self.velocity_names = [f"{p}_dot" for p in position_names]

    @property
    def num_actuators(self) -> int:
        return self.n

    def constraint_matrix(self, q):
        return _zeros((self.n, 0), q)

    def configuration_kinematics(self, q):
        S = _zeros((self.n, self.n), q)
        for i in range(self.n):
            S[i, i] = 1
        return S

    def configuration_kinematics_rate(self, q, eta):
        return _zeros(self.n, q)

    def constraint_rate_term(self, q, qdot):
        return _zeros(0, q)

    def actuator_velocities(self, q, qdot):
        return np.array(qdot, copy=True)


_KINDS = {cls.kind: cls for cls in (DifferentialDrive, Omnidirectional)}


def make_base_constraint(description: RobotDescription):
    names = [j.name for j in description.joints]
    return _KINDS[description.base.kind](len(names), names)

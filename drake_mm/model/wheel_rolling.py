"""A differential drive with its wheel angles in q: no lateral slip plus one rolling constraint per
wheel (k = 3), η = the wheel rates themselves (base kind `differential_drive_wheels`).

The paper's method allows any coordinates whose constraints are Aᵀq̇ = 0 (eq. 3); keeping the
drive wheels' joints in q (robot_file.wheel_coordinates) makes η = (θ̇_L, θ̇_R, arm rates) and
τ = (wheel torques, arm torques): what a motor controller sees. With the base frame P at the axle
midpoint on the floor, heading φ, wheel radius r, axle track b and s_i = ±1 the sign of wheel i's
joint axis along the base's y (a wheel turning positively about +y rolls forward):

    sin φ ẋ − cos φ ẏ = 0                         (no lateral slip)
    cos φ ẋ + sin φ ẏ − (b/2) φ̇ − s_L r θ̇_L = 0   (left wheel rolls)
    cos φ ẋ + sin φ ẏ + (b/2) φ̇ − s_R r θ̇_R = 0   (right wheel rolls)

so with v = r (s_L θ̇_L + s_R θ̇_R)/2 and φ̇ = r (s_R θ̇_R − s_L θ̇_L)/b: ẋ = v cos φ, ẏ = v sin φ.
The wheels' spin inertia is then part of D (with the wheels held, as in `differential_drive`, it
is not). Works for float, AutoDiffXd and Expression arrays, like `constraints`.
"""

import numpy as np

KIND = "differential_drive_wheels"


def _zeros(shape, like):
    return np.zeros(shape, dtype=float if like.dtype != object else object)


class DifferentialDriveWheels:
    """A(q), S(q), Ṡη, Ȧᵀq̇ of a differential drive whose wheel angles are q[left], q[right]."""
    kind = KIND
    num_constraints = 3
    orthonormal_columns = False

    def __init__(self, position_names: list[str], left: str, right: str, wheel_radius: float,
                 axle_track: float, signs=(1.0, 1.0)):
        self.n = len(position_names)
        self.left, self.right = position_names.index(left), position_names.index(right)
        self.r, self.b = float(wheel_radius), float(axle_track)
        self.s_left, self.s_right = (float(s) for s in signs)
        # η: the two wheel rates, then every other coordinate after the base's three.
        self.others = [i for i in range(3, self.n) if i not in (self.left, self.right)]
        self.velocity_names = [f"{position_names[i]}_dot" for i in [self.left, self.right] + self.others]
        # A wheel angle is no posture: the controllers' posture objective leaves these alone.
        self.unposed_positions = [self.left, self.right]
        self._S_constant = np.zeros((self.n, self.n - 3))
        self._S_constant[self.left, 0] = 1.0
        self._S_constant[self.right, 1] = 1.0
        for k, i in enumerate(self.others, start=2):
            self._S_constant[i, k] = 1.0

    @property
    def num_actuators(self) -> int:
        return self.n - 3

    def base_rates(self, eta):
        """(v, φ̇) from the wheel rates η[0:2]."""
        wl, wr = self.s_left * eta[0], self.s_right * eta[1]
        return 0.5 * self.r * (wl + wr), self.r * (wr - wl) / self.b

    def constraint_matrix(self, q):
        """A(q), n×3: columns no-slip, left rolling, right rolling."""
        A = _zeros((self.n, 3), q)
        c, s = np.cos(q[2]), np.sin(q[2])
        A[0, 0], A[1, 0] = s, -c
        for col, side, idx, sign in ((1, -1.0, self.left, self.s_left), (2, 1.0, self.right, self.s_right)):
            A[0, col], A[1, col] = c, s
            A[2, col] = side * 0.5 * self.b
            A[idx, col] = -sign * self.r
        return A

    def configuration_kinematics(self, q):
        """S(q), n×(n−3): q̇ = S η."""
        S = self._S_constant.copy() if q.dtype == float else self._S_constant.astype(object)
        c, s = np.cos(q[2]), np.sin(q[2])
        half = 0.5 * self.r
        for col, sign in ((0, self.s_left), (1, self.s_right)):
            S[0, col] = c * half * sign
            S[1, col] = s * half * sign
        S[2, 0] = -self.r * self.s_left / self.b
        S[2, 1] = self.r * self.s_right / self.b
        return S

    def configuration_kinematics_rate(self, q, eta):
        """Ṡ η with q̇ = S η: only the heading turns S's (ẋ, ẏ) rows."""
        v, w = self.base_rates(eta)
        out = _zeros(self.n, q)
        out[0] = -np.sin(q[2]) * w * v
        out[1] = np.cos(q[2]) * w * v
        return out

    def constraint_rate_term(self, q, qdot):
        """Ȧᵀ q̇: φ̇ times the heading derivative of each column's (x, y) entries."""
        c, s, w = np.cos(q[2]), np.sin(q[2]), qdot[2]
        slip = w * (c * qdot[0] + s * qdot[1])
        roll = w * (-s * qdot[0] + c * qdot[1])
        return np.array([slip, roll, roll])

    def configuration_velocities(self, q, eta):
        """q̇ = S(q) η."""
        return self.configuration_kinematics(q) @ eta

    def actuator_velocities(self, q, qdot):
        """η = the wheel and arm rates of q̇ (exact when Aᵀq̇ = 0)."""
        return np.array([qdot[self.left], qdot[self.right]] + [qdot[i] for i in self.others],
                        dtype=float if q.dtype != object else object)


def make_wheel_constraint(description) -> DifferentialDriveWheels:
    """The constraint of a robot_file description with wheel_coordinates: true."""
    rf, base = description.robot_file, description.base
    return DifferentialDriveWheels(description.position_names, rf.wheel_joints[0], rf.wheel_joints[1],
                                   base.wheel_radius, base.axle_track, rf.wheel_signs)

"""Denavit-Hartenberg transforms, split around the joint motion.

Every DH row is written as X_{i-1,i}(q) = X_PJ · Z(q) · X_JC, where Z(q) is a
rotation about (revolute) or translation along (prismatic) the z axis of the
joint frame J. That is exactly the (frame_on_parent, frame_on_child) pair of
a Drake RevoluteJoint / PrismaticJoint:
  standard (Spong):  Rz(θ+q) Tz(d+q) Tx(a) Rx(α)  ->  X_PJ = I,          X_JC = Rz(θ) Tz(d) Tx(a) Rx(α)
  modified (Craig):  Rx(α) Tx(a) Rz(θ+q) Tz(d+q)  ->  X_PJ = Rx(α) Tx(a), X_JC = Rz(θ) Tz(d)
"""

import math

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix

# cos(pi/2) is 6.1e-17 in floating point; snapping it to 0 keeps the symbolic
# closed-form models free of spurious 1e-17 terms and changes nothing else.
_SNAP = 1e-14


def snap(x: float) -> float:
    for exact in (0.0, 1.0, -1.0):
        if abs(x - exact) < _SNAP:
            return exact
    return x


def snap_rotation(R: RotationMatrix) -> RotationMatrix:
    return RotationMatrix(np.vectorize(snap)(R.matrix()))


def rot_x(angle: float) -> RotationMatrix:
    c, s = snap(math.cos(angle)), snap(math.sin(angle))
    return RotationMatrix(np.array([[1, 0, 0], [0, c, -s], [0, s, c]], dtype=float))


def rot_z(angle: float) -> RotationMatrix:
    c, s = snap(math.cos(angle)), snap(math.sin(angle))
    return RotationMatrix(np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]], dtype=float))


def joint_frames(convention: str, alpha: float, a: float, theta: float, d: float):
    """Returns (X_PJ, X_JC) for one DH row; see the module docstring."""
    X_offset = RigidTransform(rot_z(theta), [0.0, 0.0, d])
    X_twist = RigidTransform(rot_x(alpha), [a, 0.0, 0.0])  # Tx(a) Rx(α) = Rx(α) then shift by a
    if convention == "standard":
        return RigidTransform(), X_offset @ X_twist
    if convention == "modified":
        return X_twist, X_offset
    raise ValueError(f"unknown DH convention {convention!r}")


def joint_motion(joint_type: str, q: float) -> RigidTransform:
    if joint_type == "revolute":
        return RigidTransform(rot_z(q), [0.0, 0.0, 0.0])
    return RigidTransform([0.0, 0.0, q])


def dh_transform(convention: str, joint_type: str, alpha, a, theta, d, q) -> RigidTransform:
    """X_{i-1,i}(q) of one DH row, for reference computations and tests."""
    X_PJ, X_JC = joint_frames(convention, alpha, a, theta, d)
    return X_PJ @ joint_motion(joint_type, q) @ X_JC

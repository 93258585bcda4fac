"""The orientation of a pose task in Drake's roll-pitch-yaw convention, as compiled kernels.

R = Rz(yaw) Ry(pitch) Rx(roll); the orientation error is the rotation log(R_d R_eᵀ) as an
axis·angle vector in world, and the reference's RPY rates become world angular velocity and
acceleration (ω = E ṙpy, α = E r̈py + Ė ṙpy), the coordinates of J q̇ = (v, ω).
"""

import math

import numpy as np

from drake_mm.kernels.cache import cached_njit
from drake_mm.kernels.linalg import matmul, matvec


@cached_njit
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


@cached_njit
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


@cached_njit
def orientation_error(rpy_desired, rpy):
    """log(R_d R_eᵀ) in world: the rotation, as axis·angle, that takes R_e to R_d."""
    return rotation_log(matmul(rpy_rotation(rpy_desired), rpy_rotation(rpy).T))


@cached_njit
def rpy_rate_matrix(rpy):
    """E(rpy) with ω_W = E ṙpy for Drake's roll-pitch-yaw R = Rz(y) Ry(p) Rx(r)."""
    p, y = rpy[1], rpy[2]
    cp, sp, cy, sy = math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    E = np.zeros((3, 3))
    E[0, 0], E[0, 1] = cy * cp, -sy
    E[1, 0], E[1, 1] = sy * cp, cy
    E[2, 0], E[2, 2] = -sp, 1.0
    return E


@cached_njit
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


@cached_njit
def pose_reference_rates(rpy, rpy_dot, rpy_ddot):
    """(ω_d, α_d) = (E ṙpy_d, E r̈py_d + Ė ṙpy_d): the reference's RPY rates as world angular
    velocity and acceleration, the coordinates of J q̇ = (v, ω)."""
    E = rpy_rate_matrix(rpy)
    out = np.zeros(6)
    out[:3] = matvec(E, rpy_dot)
    out[3:] = matvec(E, rpy_ddot) + matvec(rpy_rate_matrix_dot(rpy, rpy_dot), rpy_dot)
    return out



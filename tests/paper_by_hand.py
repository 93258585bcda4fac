"""The paper robot (Tables 1 and 2) derived by hand: the oracles the model tests compare with.

Nothing here comes from drake_mm or models/: a change there that alters the robot shows up as a
difference from these formulas.
"""

import numpy as np

# Table 1 / Table 2 of the paper, in SI units, written out independently of models/.
L4, L5, H3 = 0.150, 0.168, 0.237
M3, M4, M5 = 9.0, 0.1, 0.1
I3 = M3 * (0.445**2 + 0.393**2) / 12
I4 = M4 * (0.150**2 + 0.050**2) / 12
I5 = M5 * (0.168**2 + 0.050**2) / 12


def hand_end_effector(q):
    x, y, phi, t4, t5 = q
    a4, a5 = phi + t4, phi + t4 + t5
    return np.array([x + L4 * np.cos(a4) + L5 * np.cos(a5), y + L4 * np.sin(a4) + L5 * np.sin(a5), H3])


def hand_mass_matrix(q):
    """D = Σ m J_cᵀ J_c + I_z J_ωᵀ J_ω for three bodies moving in the floor plane."""
    _, _, phi, t4, t5 = q
    a4, a5 = phi + t4, phi + t4 + t5
    c4, c5 = L4 / 2, L5 / 2   # centres of mass halfway along each arm box
    J3 = np.array([[1, 0, 0, 0, 0], [0, 1, 0, 0, 0]], float)
    J4 = np.array([[1, 0, -c4 * np.sin(a4), -c4 * np.sin(a4), 0],
                   [0, 1, c4 * np.cos(a4), c4 * np.cos(a4), 0]])
    s5 = -L4 * np.sin(a4) - c5 * np.sin(a5)
    k5 = L4 * np.cos(a4) + c5 * np.cos(a5)
    J5 = np.array([[1, 0, s5, s5, -c5 * np.sin(a5)], [0, 1, k5, k5, c5 * np.cos(a5)]])
    w3 = np.array([0, 0, 1, 0, 0], float)
    w4 = np.array([0, 0, 1, 1, 0], float)
    w5 = np.array([0, 0, 1, 1, 1], float)
    return (M3 * J3.T @ J3 + M4 * J4.T @ J4 + M5 * J5.T @ J5
            + I3 * np.outer(w3, w3) + I4 * np.outer(w4, w4) + I5 * np.outer(w5, w5))


def hand_S(q):
    """S(q) of the unicycle base (eq. 13): η = (v, φ̇, θ̇4, θ̇5)."""
    S = np.zeros((5, 4))
    S[0, 0], S[1, 0] = np.cos(q[2]), np.sin(q[2])
    S[2:, 1:] = np.eye(3)
    return S


def hand_B(q):
    """B = J S (eq. 6) with J = ∂(x_e, y_e, ψ_e)/∂q of the paper's closed form."""
    a4, a5 = q[2] + q[3], q[2] + q[3] + q[4]
    sx, cy = -L4 * np.sin(a4) - L5 * np.sin(a5), L4 * np.cos(a4) + L5 * np.cos(a5)
    J = np.array([[1, 0, sx, sx, -L5 * np.sin(a5)], [0, 1, cy, cy, L5 * np.cos(a5)], [0, 0, 1, 1, 1]])
    return J @ hand_S(q)

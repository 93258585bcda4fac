"""The paper's cascade (Section 4): inverse dynamics inside, RAC outside.

Inner loop (eq. 9):  τ = (SᵀS)⁻¹ (m(q, η) + M(q) a)  cancels eq. 8, so η̇ = a.
Outer loop (eq. 10-11): choose a with B a = r̈_d + K1 ė + K0 e − Ḃη, which
makes the task error e = r_d − r obey ë + K1 ė + K0 e = 0 while B has full
row rank. (The paper prints ṙ_d inside eq. 11; differentiating ṙ = Bη gives
r̈ = B η̇ + Ḃη, so it is r̈_d.) Ḃη is exact here; the paper estimates it.

Redundancy (the paper robot has 4 actuators for a 3-D task, and φ̇, θ̇4 move
the end effector identically): a = B# w + N z, with B# a damped least-squares
inverse that equals B⁺ away from singularities, N the projector onto the null
space of B, and z the gradient of a configurable objective (a preferred arm
posture, or Bayle's manipulability √det(BBᵀ)) minus a damping of η.
"""

import dataclasses
import typing

import numpy as np
from pydrake.autodiffutils import InitializeAutoDiff
from pydrake.systems.framework import LeafSystem

from drake_mm.model import ModelTerms
from drake_mm.plant_cache import declare_plant_context_cache

NULL_SPACE_OBJECTIVES = ("none", "posture", "manipulability")


@dataclasses.dataclass
class DampedLeastSquaresConfig:
    """B# = Bᵀ(BBᵀ + λ²I)⁻¹ with λ² = λ_max² (1 − (σ_min/threshold)²) below the threshold."""
    threshold: float = 0.02     # smallest singular value of B at which damping starts
    max_damping: float = 0.05   # λ_max, reached when B is singular


@dataclasses.dataclass
class NullSpaceConfig:
    """The secondary objective, acting only in the null space of B."""
    objective: str = "posture"  # none | posture | manipulability
    gain: float = 25.0          # on the objective's gradient (1/s² for posture)
    damping: float = 10.0       # on η in the null space (1/s); 0 lets null motion drift
    # Arm joints q[3:] the posture objective pulls towards; default: the initial ones.
    preferred_arm_positions: typing.Optional[typing.List[float]] = None


@dataclasses.dataclass
class ControllerConfig:
    """Gains of ë + K1 ė + K0 e = 0 (eq. 10) as diagonals, and redundancy resolution."""
    K0: typing.List[float] = dataclasses.field(default_factory=lambda: [16.0, 16.0, 16.0])
    K1: typing.List[float] = dataclasses.field(default_factory=lambda: [8.0, 8.0, 8.0])
    damped_least_squares: DampedLeastSquaresConfig = dataclasses.field(
        default_factory=DampedLeastSquaresConfig)
    null_space: NullSpaceConfig = dataclasses.field(default_factory=NullSpaceConfig)


def _set_reduced_state(plant, constraint, n, port):
    """Writes (q, Sη) of a reduced state input into a plant context."""
    def set_state(context, plant_context):
        x = port.Eval(context)
        q = x[:n]
        plant.SetPositions(plant_context, q)
        plant.SetVelocities(plant_context, constraint.configuration_kinematics(q) @ x[n:])
    return set_state


class InverseDynamicsController(LeafSystem):
    """eq. 9: inputs `estimated_state` (q, η), `desired_acceleration` a; output `actuation` τ."""

    def __init__(self, plant, terms: ModelTerms):
        super().__init__()
        n, m = terms.n, terms.constraint.num_actuators
        self._n = n
        self._terms = terms
        self._constraint = terms.constraint
        self._state = self.DeclareVectorInputPort(name="estimated_state", size=n + m)
        self._accel = self.DeclareVectorInputPort(name="desired_acceleration", size=m)
        self._plant_context = declare_plant_context_cache(
            self, plant, [self.input_port_ticket(self._state.get_index())],
            _set_reduced_state(plant, terms.constraint, n, self._state))
        self.DeclareVectorOutputPort("actuation", m, self._calc)

    def _calc(self, context, output):
        x = self._state.Eval(context)
        q, eta = x[:self._n], x[self._n:]
        pc = self._plant_context.Eval(context)
        S = self._constraint.configuration_kinematics(q)
        D = self._terms.mass_matrix(pc)
        h = self._terms.coriolis(pc) + self._terms.gravity(pc)
        M = S.T @ D @ S
        m = S.T @ (D @ self._constraint.configuration_kinematics_rate(q, eta) + h)
        output.SetFromVector(np.linalg.solve(S.T @ S, m + M @ self._accel.Eval(context)))


class ResolvedAccelerationController(LeafSystem):
    """eq. 10-11: inputs `estimated_state` (q, η) and `task_reference` (r_d, ṙ_d, r̈_d);
    output `desired_acceleration` a (= η̇ once the inner loop cancels the dynamics)."""

    def __init__(self, plant, terms: ModelTerms, config: ControllerConfig, initial_positions):
        super().__init__()
        n, m, p = terms.n, terms.constraint.num_actuators, terms.task_size
        self._n, self._m, self._p = n, m, p
        self._terms = terms
        self._constraint = terms.constraint
        self._K0 = np.asarray(config.K0, float)
        self._K1 = np.asarray(config.K1, float)
        self._dls = config.damped_least_squares
        self._null = config.null_space
        preferred = self._null.preferred_arm_positions
        self._preferred = np.asarray(initial_positions[3:] if preferred is None else preferred, float)
        self._state = self.DeclareVectorInputPort(name="estimated_state", size=n + m)
        self._reference = self.DeclareVectorInputPort(name="task_reference", size=3 * p)
        state_ticket = self.input_port_ticket(self._state.get_index())
        self._plant_context = declare_plant_context_cache(
            self, plant, [state_ticket], _set_reduced_state(plant, terms.constraint, n, self._state))
        if self._null.objective == "manipulability":
            # Exact ∇w through AutoDiff of the same plant, kept in its own cache entry.
            self._ad_terms = ModelTerms(plant.ToAutoDiffXd(), terms.handles, terms.description)
            self._ad_context = declare_plant_context_cache(
                self, self._ad_terms.plant, [state_ticket], self._set_ad_positions)
        self.DeclareVectorOutputPort("desired_acceleration", m, self._calc)

    def _set_ad_positions(self, context, ad_context):
        q = self._state.Eval(context)[:self._n]
        self._ad_terms.plant.SetPositions(ad_context, InitializeAutoDiff(q)[:, 0])

    def posture_kinematics(self, context):
        """(r, B, Ḃη) at the estimated state."""
        x = self._state.Eval(context)
        q, eta = x[:self._n], x[self._n:]
        pc = self._plant_context.Eval(context)
        J = self._terms.task_jacobian(pc)
        B = J @ self._constraint.configuration_kinematics(q)
        Bdot_eta = (self._terms.task_jacobian_rate_term(pc)
                    + J @ self._constraint.configuration_kinematics_rate(q, eta))
        return self._terms.task_pose(pc, q), B, Bdot_eta

    def damped_inverse(self, B):
        """(B#, N, λ²): damped least-squares inverse, null-space projector, damping used."""
        U, s, Vt = np.linalg.svd(B)
        rank_part = Vt[:len(s)]
        sigma_min = s[-1]
        threshold, lam_max = self._dls.threshold, self._dls.max_damping
        lam2 = 0.0 if sigma_min >= threshold else lam_max ** 2 * (1.0 - (sigma_min / threshold) ** 2)
        B_sharp = rank_part.T @ np.diag(s / (s ** 2 + lam2)) @ U.T
        N = np.eye(B.shape[1]) - rank_part.T @ rank_part
        return B_sharp, N, lam2

    def null_space_gradient(self, context, q, B):
        """∇_η of the objective w (δq = S δη, so ∇_η = Sᵀ ∇_q)."""
        grad_q = np.zeros(self._n)
        if self._null.objective == "posture":
            grad_q[3:] = -(q[3:] - self._preferred)   # w = −½ |q_arm − q_pref|²
        elif self._null.objective == "manipulability":
            ad = self._ad_context.Eval(context)
            q_ad = self._ad_terms.plant.GetPositions(ad)
            B_ad = self._ad_terms.task_jacobian(ad) @ self._constraint.configuration_kinematics(q_ad)
            # Constant entries (the yaw row, S's ones) are plain floats: zero gradient.
            dB = np.array([[b.derivatives() if hasattr(b, "derivatives") else np.zeros(self._n)
                            for b in row] for row in B_ad])   # p × m × n
            G = B @ B.T
            G_inv = np.linalg.inv(G)
            w = np.sqrt(max(np.linalg.det(G), 0.0))
            for i in range(self._n):
                dG = dB[:, :, i] @ B.T + B @ dB[:, :, i].T
                grad_q[i] = 0.5 * w * np.trace(G_inv @ dG)   # ∂√det G = ½ √det G tr(G⁻¹ ∂G)
        return self._constraint.configuration_kinematics(q).T @ grad_q

    def _calc(self, context, output):
        x = self._state.Eval(context)
        q, eta = x[:self._n], x[self._n:]
        ref = self._reference.Eval(context)
        p = self._p
        r_d, rdot_d, rddot_d = ref[:p], ref[p:2 * p], ref[2 * p:]
        r, B, Bdot_eta = self.posture_kinematics(context)
        e = self._terms.task_error(r_d, r)
        edot = rdot_d - B @ eta
        w = rddot_d + self._K1 * edot + self._K0 * e - Bdot_eta
        B_sharp, N, _ = self.damped_inverse(B)
        a = B_sharp @ w
        if self._null.objective != "none" or self._null.damping > 0:
            z = -self._null.damping * eta
            if self._null.objective != "none":
                z = z + self._null.gain * self.null_space_gradient(context, q, B)
            a = a + N @ z
        output.SetFromVector(a)

"""Task priority at acceleration level (the paper names it as future work).

A strict hierarchy of tasks T_1 > T_2 > ... > T_K, each a few rows of the robot's
task vector r (e.g. the end-effector position (x_e, y_e), then the orientation ψ_e)
or a few configuration coordinates q_j (the base heading q[2], an arm posture).
Task i has a Jacobian B_i (rows of B = JS, or rows of S for q_j since q̇ = Sη), a bias
Ḃ_iη (rows of Ḃη, or of Ṡη) and the commanded task acceleration

    w_i = r̈_d,i + K1_i ė_i + K0_i e_i − Ḃ_i η.

Each is resolved in the null space of those above (the recursive formulation):

    a_1 = B_1# w_1,                  N_1 = I − B_1⁺ B_1,
    a_k = a_{k−1} + (B_k N_{k−1})# (w_k − B_k a_{k−1}),
    N_k = N_{k−1} − (B_k N_{k−1})⁺ (B_k N_{k−1}),
    a   = a_K + N_K z,   z = −(null-space damping) η.

`#` is the damped least-squares inverse of the RAC (same threshold/λ_max rule, per task,
on the smallest singular value of B_k N_{k−1}: algorithmic singularities, where a lower
task conflicts with the ones above, are damped). The projectors N_k use the undamped,
rank-thresholded pseudo-inverse, so they stay exact orthogonal projectors; since the range
of every (B_k N_{k−1})# lies in the range of N_{k−1}, a lower task never changes B_i a for
any i < k, damped or not. While B_1 has full row rank, task 1's error therefore obeys
ë_1 + K1_1 ė_1 + K0_1 e_1 = 0 whatever the lower tasks ask (tests/test_task_priority.py).
(Velocity limits, when given, clip a afterwards and can break this, as in the RAC.)

Ports: `reduced_state` (q, η), `model_at_state` (the shared ModelAtState, optional),
`task_reference` (r_d, ṙ_d, r̈_d) of the whole robot task vector r (size 3p, the RAC's
port; always declared, read only when some task selects rows of r), one `<name>_reference` (3 × its size)
per configuration task (optional: unconnected, the task holds its `target` at rest), and
the output `desired_acceleration` a.
"""

import typing

import numpy as np

from drake_mm import kernels
from drake_mm.systems.leaf_system import LeafSystemWithoutContinuousState
from drake_mm.systems.model_at_state import ModelAtStateInput
from drake_mm.model.plant_model import PlantModel
from drake_mm.systems.task_hierarchy import task_gains
from drake_mm.scenario.controller_config import DampedLeastSquaresConfig, PriorityTask
from drake_mm.scenario.controller_defaults import DEFAULT_K0, DEFAULT_K1, DEFAULT_NULL_SPACE_DAMPING
from drake_mm.scenario.validation import check_priority_tasks

RANK_TOLERANCE = 1e-9   # singular values below this × max(1, σ_max) count as zero in the projectors


def paper_hierarchy(K0=DEFAULT_K0, K1=DEFAULT_K1) -> typing.List[PriorityTask]:
    """The planar-posture example: position (x_e, y_e) first, then the orientation ψ_e."""
    return [PriorityTask("position", [0, 1], K0=[K0] * 2, K1=[K1] * 2),
            PriorityTask("orientation", [2], K0=[K0], K1=[K1])]


def heading_task(target: float = 0.0, K0=DEFAULT_K0, K1=DEFAULT_K1, heading_index: int = 2) -> PriorityTask:
    """A task on the base heading q[2] (wrapped)."""
    return PriorityTask("heading", [heading_index], source="configuration", K0=[K0], K1=[K1], wrap=True,
                        target=[target])


class PriorityResolvedAccelerationController(LeafSystemWithoutContinuousState):
    """Strict task priority (see the module doc); same ports as ResolvedAccelerationController."""

    def __init__(self, plant, plant_model: PlantModel, tasks: typing.Sequence[PriorityTask],
                 damped_least_squares: DampedLeastSquaresConfig | None = None,
                 null_space_damping: float = DEFAULT_NULL_SPACE_DAMPING, velocity_limits=None):
        super().__init__()
        if not tasks:
            raise ValueError("tasks: expected at least one task")
        self._plant_model = plant_model
        n, m, p = plant_model.n, plant_model.constraint.num_actuators, plant_model.task_size
        self._n, self._m, self._p = n, m, p
        self._dls = damped_least_squares or DampedLeastSquaresConfig()
        self._null_damping = float(null_space_damping)
        self._velocity_limits = np.zeros(0) if velocity_limits is None else np.asarray(velocity_limits, float)
        self._tasks = []
        self._model = ModelAtStateInput(self, plant, plant_model)
        check_priority_tasks(tasks, n, p, field="tasks")   # raises InputError, a ValueError
        for task in tasks:
            idx = np.asarray(task.indices, int)
            k = idx.size
            K0, K1 = task_gains(task)
            port = None
            if task.source == "configuration":
                port = self.DeclareVectorInputPort(name=f"{task.name}_reference", size=3 * k)
            target = np.zeros(k) if task.target is None else np.asarray(task.target, float)
            self._tasks.append((task, idx, K0, K1, port, target))
        self._sizes = np.array([idx.size for _, idx, *_ in self._tasks], dtype=np.int64)
        # Declared even when no task selects rows of r (a hierarchy of configuration tasks only), so
        # the controller has the RAC's ports and a station wires it the same way; read only when used.
        self._reference = self.DeclareVectorInputPort(name="task_reference", size=3 * p)
        self._reads_reference = any(t.source == "task" for t in tasks)
        self.DeclareVectorOutputPort("desired_acceleration", m, self._calc)

    @property
    def tasks(self):
        return [t[0] for t in self._tasks]

    # --- the pieces, public so the tests can check the hierarchy -----------------
    def task_terms(self, context, values=None):
        """Per task: (B_i, Ḃ_iη, w_i) at this context."""
        v = self._model.eval(context) if values is None else values
        out = []
        ref = self._reference.Eval(context) if self._reads_reference else None
        p = self._p
        Bfull_eta = None
        for task, idx, K0, K1, port, target in self._tasks:
            if task.source == "task":
                if Bfull_eta is None:
                    Bfull_eta = v.B @ v.eta
                e = self._plant_model.task_error(ref[:p], v.r)[idx]
                edot = ref[p:2 * p][idx] - Bfull_eta[idx]
                acc = ref[2 * p:][idx]
                Bi, bias = v.B[idx], v.Bdot_eta[idx]
            else:
                k = idx.size
                if port.HasValue(context):
                    r = port.Eval(context)
                    r_d, rdot_d, acc = r[:k], r[k:2 * k], r[2 * k:]
                else:
                    r_d, rdot_d, acc = target, np.zeros(k), np.zeros(k)
                Bi, bias = v.S[idx], v.Sdot_eta[idx]
                e = r_d - v.q[idx]
                if task.wrap:
                    e = kernels.wrap_angle(e)
                edot = rdot_d - Bi @ v.eta
            out.append((Bi, bias, acc + K1 * edot + K0 * e - bias))
        return out

    def resolve(self, plant_model):
        """(a without the null-space term, N_K, [λ²_k]) from `task_terms` output (kernels.priority_resolve)."""
        Bs = np.ascontiguousarray(np.vstack([Bi for Bi, _, _ in plant_model]), float)
        ws = np.ascontiguousarray(np.concatenate([w for _, _, w in plant_model]), float)
        a, N, damping = kernels.priority_resolve(Bs, ws, self._sizes, self._dls.threshold, self._dls.max_damping,
                                                 RANK_TOLERANCE)
        return a, N, list(damping)

    def _calc(self, context, output):
        v = self._model.eval(context)
        a, N, _ = self.resolve(self.task_terms(context, v))
        a = a + N @ (-self._null_damping * v.eta)
        output.SetFromVector(kernels.bound_by_velocity_limits(a, *kernels.floats(v.eta, self._velocity_limits),
                                                              kernels.VELOCITY_LIMIT_TIME_CONSTANT))


def priority_controller_factory(tasks, null_space_damping=None, use_velocity_limits=True):
    """`f(plant, plant_model, scenario, q0, velocity_limits)` making the outer loop of station.make_controller:
    the hierarchy `tasks` with the scenario's damped least-squares settings and null-space damping."""
    def factory(plant, plant_model, scenario, q0, velocity_limits):
        c = scenario.controller
        damping = c.null_space.damping if null_space_damping is None else null_space_damping
        return PriorityResolvedAccelerationController(
            plant, plant_model, tasks, c.damped_least_squares, damping,
            velocity_limits if use_velocity_limits else None)
    return factory

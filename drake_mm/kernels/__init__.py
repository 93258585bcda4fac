"""The per-evaluation math of the model, the controllers and the plants, compiled with numba.

Each formula is written once, in one of the modules of this package, gathered here:

- `base_kinds`: the base kinds' A(q), S(q), Ṡη, Ȧᵀq̇, η(q̇) (eq. 2, 3, 12, 13);
- `task`: the task kinematics J, J̇q̇, B = JS, Ḃη, r (eq. 4-6) and the task error;
- `orientation`: a pose task's roll-pitch-yaw rotation, its error log(R_d R_eᵀ), rates;
- `dynamics`: the constraint force λ (eq. 7), the reduced model (eq. 8), inverse
  dynamics (eq. 9);
- `control`: the resolved-acceleration law (eq. 10-11) and the task-priority recursion;
- `linalg`: small Cholesky and Jacobi-SVD routines and products, in explicit loops
  (numba's np.linalg and matrix `@` need SciPy's LAPACK/BLAS, not a dependency, and at
  these sizes, ≤ 20, loops beat a library call).

A closed-loop derivative evaluation calls a handful of small-matrix formulas; as numpy code
each operation costs ~1 µs of call overhead on 3×5 arrays, more than the arithmetic, so they
are compiled (`cache.cached_njit`: compiled once, on `setup.sh`'s warm-up, then loaded from
numba's cache; see `warm_up`; an entry saved before any kernel source changed is never loaded).
The leaf formulas (base kinds, task kinematics) are written in the subset of Python that both
numba and plain Python run: `run(kernel, ...)` calls the compiled version for float arrays and
`kernel.py_func`, the same source as Python, for object arrays (AutoDiffXd, symbolic
Expression), so the closed-form model and the AutoDiff gradients use this code too.
"""

import numpy as np

from drake_mm.kernels import base_kinds, control, dynamics, linalg, orientation, task
from drake_mm.kernels.base_kinds import (  # noqa: F401 (the kernels' one namespace)
    ACTUATOR_VELOCITIES, CAR_LIKE, CONFIGURATION_KINEMATICS, CONFIGURATION_KINEMATICS_RATE, CONSTRAINT_MATRIX,
    CONSTRAINT_RATE_TERM, DIFFERENTIAL_DRIVE, LEAVES, MATRIX_TERMS, OMNIDIRECTIONAL, base_matrix, base_vector,
    configuration_velocities, num_constraints, plant_state, term_size)
from drake_mm.kernels.control import (  # noqa: F401
    OBJECTIVE_GIVEN, OBJECTIVE_NONE, OBJECTIVE_POSTURE, VELOCITY_LIMIT_TIME_CONSTANT, bound_by_velocity_limits,
    damped_inverse, damping_from_gram, damping_rule, null_space_motion, priority_resolve, resolved_acceleration,
    task_acceleration)
from drake_mm.kernels.dynamics import (  # noqa: F401
    constraint_force, constraint_force_from, inverse_dynamics, reduced_derivatives, reduced_model)
from drake_mm.kernels.linalg import (  # noqa: F401
    RANK_TOLERANCE, cholesky, cholesky_solve, gram, matmul, matvec, smallest_singular_value,
    spd_solve, svd_rows)
from drake_mm.kernels.orientation import (  # noqa: F401
    orientation_error, pose_reference_rates, rotation_log, rpy_rate_matrix, rpy_rate_matrix_dot, rpy_rotation)
from drake_mm.kernels.task import (  # noqa: F401
    PLANAR_POSTURE, POSE, POSITION, error_reference, model_kinematics, posture_kinematics, split_model_kinematics,
    task_bias_from_spatial, task_error, task_jacobian_from_spatial, task_position_part, task_rows, wrap_angle)

_FLOAT = np.dtype(float)
_MODULES = (base_kinds, control, dynamics, linalg, orientation, task)


def run(kernel, *args):
    """Calls a leaf kernel: compiled for float arrays, as Python (`py_func`) when an array holds
    objects (AutoDiffXd, Expression). Non-float or strided inputs are copied to contiguous float
    first (the layouts `warm_up` compiles); outputs must already be float and contiguous."""
    if any(isinstance(a, np.ndarray) and a.dtype == object for a in args):
        return kernel.py_func(*args)
    return kernel(*[np.ascontiguousarray(a, float) if isinstance(a, np.ndarray) and (
        a.dtype != _FLOAT or not (a.flags.c_contiguous or a.flags.f_contiguous)) else a for a in args])


def floats(*arrays):
    """Each argument as a float64 C-contiguous array: the layout the kernels are compiled for
    (lists, other dtypes or strides would compile a new specialization at run time)."""
    return [a if isinstance(a, np.ndarray) and a.dtype == _FLOAT and a.flags.c_contiguous
            else np.ascontiguousarray(a, float) for a in arrays]


def zeros_for(shape, *like) -> np.ndarray:
    """A zeroed output for a leaf kernel: float, or object (0.0 entries) when any of `like` holds
    objects (AutoDiffXd, Expression)."""
    if any(getattr(a, "dtype", None) == object for a in like):
        out = np.empty(shape, dtype=object)
        out.fill(0.0)
        return out
    return np.zeros(shape)


def _all_kernels():
    return [v for module in _MODULES for v in vars(module).values()
            if hasattr(v, "py_func") and hasattr(v, "stats") and v.__module__ == module.__name__]


def compiled_this_process() -> dict:
    """{kernel name: signatures compiled in this process rather than loaded from numba's cache}."""
    return {k.__name__: sum(k.stats.cache_misses.values()) for k in _all_kernels() if k.stats.cache_misses}


def warm_up() -> None:
    """Compiles (or loads from numba's cache) every kernel for the argument types the library passes:
    float64 arrays, C-ordered except the plant's matrices (D, the spatial Jacobian), which pydrake
    returns in Fortran order; the systems' vector inputs (a, τ, the reference) arrive as read-only
    views (`leaf_system.input_vector`), tests and users pass writable arrays: both are compiled.

    setup.sh calls it once after installing, so no run compiles. numba caches next to this file
    (`__pycache__`) when it can write there, else in the user's cache directory (NUMBA_CACHE_DIR,
    default ~/.cache/numba): an install into a read-only site-packages compiles once per user,
    not once per process.
    """
    q = np.array([0.1, 0.2, 0.3, 0.2, -0.4, 0.5])
    n = q.size
    D = np.asfortranarray(np.eye(n) * 2.0)   # as CalcMassMatrix returns it
    h = np.ones(n)
    Js = np.asfortranarray(np.ones((6, n)))  # as CalcJacobianSpatialVelocity returns it
    for kind in (DIFFERENTIAL_DRIVE, OMNIDIRECTIONAL, CAR_LIKE):
        m = n - num_constraints(kind)
        eta = np.linspace(0.1, 0.4, m)
        qdot = configuration_velocities(kind, 0.5, q, eta)
        plant_state(kind, 0.5, np.concatenate((q, eta)), n)
        for term in MATRIX_TERMS:
            base_matrix(term, kind, 0.5, q)
        for term, x in ((CONFIGURATION_KINEMATICS_RATE, eta), (CONSTRAINT_RATE_TERM, qdot),
                        (ACTUATOR_VELOCITIES, qdot)):
            base_vector(term, kind, 0.5, q, x)
        eta_view = eta.copy()
        eta_view.setflags(write=False)
        kc = num_constraints(kind)
        rho_view = np.zeros(kc)
        rho_view.setflags(write=False)   # ConstraintProjection passes its discrete state's read-only view
        for tau in (eta, eta_view):
            for rho in (np.zeros(0), np.zeros(kc), rho_view):
                constraint_force(kind, 0.5, 20.0, q, qdot, D, h, tau, rho)
        # One frame (the plant's F-ordered Jacobian) or two hands (their Jacobians stacked, C-ordered).
        for task, tasks, Js_k in ((PLANAR_POSTURE, np.array([PLANAR_POSTURE]), Js), (POSE, np.array([POSE]), Js),
                                  (POSE, np.array([POSE, POSITION]), np.ones((12, n)))):
            k = tasks.shape[0]
            for given_eta in (np.zeros(0), eta):
                eta_, S, Sdot_eta, B, Bdot_eta, r = split_model_kinematics(*model_kinematics(
                    kind, 0.5, tasks, q, qdot, given_eta, Js_k, np.ones(6 * k), np.ones(n), np.ones(3 * k), 0.1), n)
            p = B.shape[0]
            reduced_model(D, h, S, Sdot_eta)
            ref_view = np.zeros(3 * p)
            ref_view.setflags(write=False)
            for view, ref in ((eta, np.zeros(3 * p)), (eta_view, ref_view)):
                inverse_dynamics(D, h, S, Sdot_eta, view, kind != CAR_LIKE, np.zeros(0))
                reduced_derivatives(D, h, S, Sdot_eta, eta, view)
                resolved_acceleration(ref, np.zeros(p), tasks, B, Bdot_eta, eta, np.zeros(m), np.ones((2, p)), 0.02,
                                      0.05, np.zeros(0), VELOCITY_LIMIT_TIME_CONSTANT)
                task_acceleration(ref, np.zeros(p), tasks, B, Bdot_eta, eta, np.ones((2, p)))
            null_space_motion(OBJECTIVE_POSTURE, 1.0, 0.0, eta, q, S, np.zeros(n - 3), np.zeros(m))
            bound_by_velocity_limits(np.ones(m), eta, np.ones(m), VELOCITY_LIMIT_TIME_CONSTANT)
            G = gram(B)
            damping_from_gram(G, cholesky(G)[1], B, 0.02, 0.05)
            damped_inverse(B, 0.01)
            # The Robot API's and a custom constraint's path: the leaf formulas on their own.
            p1 = 6 if task == POSE else 3
            J = np.zeros((p1, n))
            task_jacobian_from_spatial(task, Js, h, J)
            task_bias_from_spatial(task, np.ones(6), np.zeros(p1))
            posture_kinematics(J, S, np.zeros(p1), Sdot_eta, np.zeros((p1, m)), np.zeros(p1))
            task_position_part(task, np.ones(3), q, 0.1, h, np.zeros(p1))
            for tau in (eta, eta_view):   # ConstraintProjection's drift-corrected path passes a read-only τ
                constraint_force_from(S, base_matrix(CONSTRAINT_MATRIX, kind, 0.5, q),
                                      base_vector(CONSTRAINT_RATE_TERM, kind, 0.5, q, qdot), 20.0, qdot, D, h, tau)
    spd_solve(D, h)
    svd_rows(np.ones((3, 4)))
    for m in (4, 6):
        priority_resolve(np.ones((3, m)), np.ones(3), np.array([2, 1]), 0.02, 0.05, 1e-9)
    rpy = np.array([0.1, 0.2, 0.3])
    orientation_error(rpy, rpy)
    for tasks in ([PLANAR_POSTURE], [POSITION], [POSE], [POSE, POSITION]):
        tasks = np.array(tasks)
        p = task_rows(tasks)
        task_error(tasks, np.zeros(p), np.zeros(p))
        error_reference(tasks, np.zeros(3 * p), np.zeros(p))
    rpy_rate_matrix(rpy)
    rpy_rate_matrix_dot(rpy, rpy)
    pose_reference_rates(rpy, rpy, rpy)
    wrap_angle(0.5)
    wrap_angle(q)

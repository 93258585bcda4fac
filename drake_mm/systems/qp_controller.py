"""Task-space inverse dynamics as a QP in the reduced coordinates: the RAC task under the robot's limits.

Variables a = η̇ (m); the actuation follows from eq. 8, M a + m = SᵀS τ, as τ(a) = (SᵀS)⁻¹(M a + m) (the
equality eliminated rather than kept as a constraint over (a, τ): half the variables, the same optimum).
Per tick, with the model at the state:

    minimize   ½ |a − z|²                               posture and damping, the lowest task
    subject to B a = w                                  the RAC task (eq. 10-11): w = r̈_d + K1 ė + K0 e − Ḃη
               τ_lo ≤ τ(a) ≤ τ_hi                       torque bounds
               −η_max ≤ η + h a ≤ η_max                 velocity bounds over the next period h
               ω²(lo − q) − 2ω q̇ ≤ Ṡη + S a ≤ ω²(hi − q) − 2ω q̇   position bounds, ω = 1/POSITION_TIME_CONSTANT
               −ω_max ≤ W (η + h a) ≤ ω_max              a differential drive's wheel speeds over the next period
               −τ_w,max ≤ T τ(a) ≤ τ_w,max               and its wheel torques, (ω_L, ω_R) = W η, (τ_L, τ_R) = T τ

z is the RAC's null-space motion (gain ∇w − damping η), so without an active bound the minimizer is
a = z + B⁺(w − B z) = B⁺w + N z: the RAC's own redundancy resolution (eq. 10-11 with its projector),
and τ the inverse dynamics of eq. 9 — the paper's cascade, exactly. With bounds active the task stays
an equality while the redundant actuators can keep it (the base moves instead of a limited joint);
when the bounds and the task cannot all hold, a second program keeps the bounds and minimizes the
task's violation (slacks s with B a − s = w, weight TASK_SLACK_WEIGHT), and the tick says so. Near a
singularity of B (σ_min below the damped least-squares threshold) the task becomes the weighted term
½|B a − w|² / λ² instead of an equality, the damped least-squares solution of the RAC up to its
row-space weighting.

Position bounds: a velocity damper at the acceleration level. Where the bound binds, the distance to the
limit e obeys ë + 2ω ė + ω² e = 0, critically damped, so the joint comes to rest at its limit without
crossing it; a joint closing faster than ω e (which the damper alone would let through) must brake at
ė²/2e, enough to stop at the limit (`position_acceleration_bounds`) (a bound one period ahead lets it reach the limit at a speed no torque can stop; a
constant-acceleration prediction over a horizon T gives ë + (2/T) ė + (2/T²) e = 0, damping ratio 0.71,
and overshot the paper robot's θ4 limit by 1.4 mrad, measured). Linear in a and inactive far from the
limits, so that the unconstrained ticks are exactly the RAC's.

The programs are built once (pydrake MathematicalProgram; OSQP, Clarabel for the slack program) and
their coefficients are updated per tick; a tick that solves builds no matrix (the arrays are written in
place) and skips Drake's convexity check of the cost. A tick whose unconstrained optimum already satisfies every bound (checked to BOUND_TOLERANCE)
is the QP's optimum by the KKT conditions (all multipliers zero) and skips the solver, unless
`solve_every_tick` asks for it (the tests compare the two).
"""

import dataclasses

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.solvers import ClarabelSolver, MathematicalProgram, OsqpSolver, SolutionResult, SolverOptions
from pydrake.systems.framework import ValueProducer

from drake_mm import kernels
from drake_mm.model.plant_model import PlantModel
from drake_mm.systems.leaf_system import LeafSystemWithoutContinuousState, input_vector
from drake_mm.systems.model_at_state import ModelAtStateInput
from drake_mm.scenario.controller_config import ControllerConfig
from drake_mm.systems.controllers import ResolvedAccelerationLaw

POSITION_TIME_CONSTANT = 0.05  # s: 1/ω of the position bounds' critically damped approach
# On |s|² when the task cannot hold with the bounds: it outweighs the posture term (|a − z|², ~1-100) by
# 1e2-1e4; 1e6 stalls Clarabel (InsufficientProgress, measured) and OSQP (20000 iterations).
TASK_SLACK_WEIGHT = 1e4
BOUND_TOLERANCE = 1e-9        # of the unconstrained optimum against the bounds (N, N·m, rad/s, m, rad)
SOLVER_TOLERANCE = 1e-10      # OSQP's eps_abs and eps_rel (with polishing: the active set's KKT solve)

# The `qp_status` output: what the tick did.
TICK_UNCONSTRAINED, TICK_SOLVED, TICK_INFEASIBLE, TICK_FAILED = 0.0, 1.0, 2.0, 3.0
TICK_NAMES = ("unconstrained", "solved", "infeasible", "failed")   # by code
NO_FAILURE = -1.0   # the first failure's time and result before there is one (tick_counts)
_NO_LIMITS = np.zeros(0)


@dataclasses.dataclass
class QpLimits:
    """Bounds of one robot, each optional (None: unbounded); sizes m (η, τ) or n (q)."""
    torque_lower: np.ndarray | None = None
    torque_upper: np.ndarray | None = None
    velocity: np.ndarray | None = None          # |η_i| ≤ velocity[i]
    position_lower: np.ndarray | None = None    # q_i ≥ ...; −inf where a coordinate has none
    position_upper: np.ndarray | None = None
    # A differential drive's wheel envelope: |W η| ≤ wheel_speed (rad/s) over the next period and
    # |T τ| ≤ wheel_torque (N·m), with (ω_L, ω_R) = W η and (τ_L, τ_R) = T τ (2 × m maps, wheel_maps()).
    wheel_speed: float | None = None
    wheel_torque: float | None = None
    wheel_speed_map: np.ndarray | None = None
    wheel_torque_map: np.ndarray | None = None


class TaskSpaceQpController(LeafSystemWithoutContinuousState):
    """Inputs `reduced_state` (q, η) (or the shared `model_at_state`) and `task_reference` (r_d, ṙ_d, r̈_d);
    outputs `actuation` τ and `qp_status` (one of the TICK_* codes: the solver's part in this tick)."""

    def __init__(self, plant, plant_model: PlantModel, config: ControllerConfig, initial_positions, limits: QpLimits,
                 period: float | None = None, solve_every_tick: bool = False):
        """Args:
            period: the control period h of the velocity bounds (None: the RAC's velocity damper's time
                constant, kernels.VELOCITY_LIMIT_TIME_CONSTANT, for a controller run continuously).
            solve_every_tick: always solve the program (else only when a bound would be violated).
        """
        super().__init__()
        n, m, p = plant_model.n, plant_model.constraint.num_actuators, plant_model.task_size
        self._m = m
        if config.null_space.objective == "manipulability":
            raise ValueError("controller.null_space.objective: 'manipulability' is not available with kind qp; "
                             "expected posture or none")
        self._law = ResolvedAccelerationLaw(plant_model, config, initial_positions)   # the RAC's own: the same resolution
        self._orthonormal = bool(plant_model.constraint.orthonormal_columns)
        self._h = kernels.VELOCITY_LIMIT_TIME_CONSTANT if period is None else float(period)
        self._solve_every_tick = solve_every_tick
        self._limits = _checked_limits(limits, n, m)
        bounded = _bounded_positions(self._limits, n)
        lo, hi = self._limits.position_lower, self._limits.position_upper
        self._positions = None if not bounded.any() else (
            bounded, np.full(n, -np.inf)[bounded] if lo is None else lo[bounded],
            np.full(n, np.inf)[bounded] if hi is None else hi[bounded])
        self._model = ModelAtStateInput(self, plant, plant_model)
        self._reference = self.DeclareVectorInputPort(name="task_reference", size=3 * p)
        self._programs = {"task": _Program(n, m, p, self._limits, slack=False),
                          "slack": _Program(n, m, p, self._limits, slack=True)}
        # OSQP for the task program (well scaled, warm-started, polished to the active set's KKT solve);
        # the interior-point Clarabel for the slack program, whose weighted slacks slow OSQP's ADMM down to
        # thousands of iterations (measured: ~200 µs Clarabel, 0.7-13 ms OSQP on the paper robot).
        osqp = OsqpSolver()
        options = SolverOptions()
        for name, value in (("eps_abs", SOLVER_TOLERANCE), ("eps_rel", SOLVER_TOLERANCE), ("polishing", 1),
                            ("max_iter", 20000)):
            options.SetOption(osqp.solver_id(), name, value)
        self._solvers = {"task": (osqp, options), "slack": (ClarabelSolver(), SolverOptions())}
        # One solve per input change, shared by both outputs through Drake's cache.
        self._tick = self.DeclareCacheEntry(
            description="qp_tick",
            value_producer=ValueProducer(allocate=AbstractValue.Make(_Tick(np.zeros(m), TICK_UNCONSTRAINED)).Clone,
                                         calc=self._calc_tick),
            prerequisites_of_calc={self.all_input_ports_ticket()})
        self.DeclareVectorOutputPort("actuation", m, lambda c, o: o.SetFromVector(self._tick.Eval(c).tau),
                                     prerequisites_of_calc={self._tick.ticket()})
        self.DeclareVectorOutputPort("qp_status", 1, lambda c, o: o.SetAtIndex(0, self._tick.Eval(c).status),
                                     prerequisites_of_calc={self._tick.ticket()})
        # Sampled: what each tick did, counted in the context (a member would count every context's
        # evaluations, a cache recomputation twice): ticks per TICK_* code, then the first failure's time
        # and its SolutionResult, NO_FAILURE (-1: times and result codes are ≥ 0) until one. Read by
        # tick_counts(); the summary reports them.
        self._counts = None
        if period is not None:
            self._counts = self.DeclareDiscreteState(np.array([0.0] * len(TICK_NAMES) + [NO_FAILURE, NO_FAILURE]))
            self.DeclarePeriodicDiscreteUpdateEvent(self._h, 0.0, self._count_tick)

    @property
    def limits(self) -> QpLimits:
        """The bounds it holds (checked copies)."""
        return self._limits

    def tick_counts(self, context) -> dict | None:
        """What the ticks did so far in this (the system's) context: {TICK name: ticks, ...,
        "first_failure_time_s", "first_failure_result"} (the failed solve's SolutionResult name);
        None when the controller is not sampled (nothing counted)."""
        if self._counts is None:
            return None
        x = context.get_discrete_state(self._counts).value()
        counts = {name: int(x[i]) for i, name in enumerate(TICK_NAMES)}
        failed = x[len(TICK_NAMES)] != NO_FAILURE
        counts["first_failure_time_s"] = float(x[len(TICK_NAMES)]) if failed else None
        counts["first_failure_result"] = SolutionResult(int(x[len(TICK_NAMES) + 1])).name if failed else None
        return counts

    def _count_tick(self, context, discrete_state):
        tick = self._tick.Eval(context)
        x = context.get_discrete_state(self._counts).value().copy()
        x[int(tick.status)] += 1
        if tick.status == TICK_FAILED and x[len(TICK_NAMES)] == NO_FAILURE:
            x[len(TICK_NAMES):] = context.get_time(), tick.solver_result.value
        discrete_state.get_mutable_vector(self._counts).SetFromVector(x)

    # --- one tick ------------------------------------------------------------------------------------------
    def _calc_tick(self, context, tick):
        v = self._model.eval(context)
        ref = np.array(input_vector(self._reference, context))
        law = self._law
        z = law.null_space_motion(v)
        # The unconstrained optimum: the RAC's a (B⁺w + N z, or its damped inverse near a singularity, also
        # where B loses rank with the damping disabled) and its inverse dynamics (eq. 9).
        a = law.acceleration(v, ref, z, _NO_LIMITS, 0.0)
        tau = kernels.inverse_dynamics(v.D, v.h, v.S, v.Sdot_eta, a, self._orthonormal, _NO_LIMITS)
        rows = _BoundRows(self._limits, self._positions, v, self._h)
        if not self._solve_every_tick and rows.hold(a, tau):
            tick.set_value(_Tick(tau, TICK_UNCONSTRAINED))
            return
        # Only a tick that solves needs the task in the program's form and τ as a function of a.
        w, lam2 = law.task_acceleration(v, ref), law.damping(v.B)
        M, m_bias = v.reduced()
        P = None if self._orthonormal else np.linalg.inv(v.S.T @ v.S)   # τ = P (M a + m), eq. 8
        if not self._solve_every_tick and lam2 == 0.0:
            solved = _active_set_solution(z, v.B, w, _Inequalities(rows, M, m_bias, P), a)
            if solved is not None:
                tick.set_value(_Tick(kernels.inverse_dynamics(v.D, v.h, v.S, v.Sdot_eta, solved, self._orthonormal,
                                                              _NO_LIMITS), TICK_SOLVED))
                return
        for kind, status in (("task", TICK_SOLVED), ("slack", TICK_INFEASIBLE)):
            program, (solver, options) = self._programs[kind], self._solvers[kind]
            program.update(M, m_bias, P, v.B, w, z, lam2, rows)
            result = solver.Solve(program.prog, np.concatenate([a, np.zeros(program.slack_size)]), options)
            if result.is_success():
                solved = result.GetSolution(program.x)[:self._m]
                tick.set_value(_Tick(kernels.inverse_dynamics(v.D, v.h, v.S, v.Sdot_eta, solved, self._orthonormal,
                                                              _NO_LIMITS), status))
                return
        failure = result.get_solution_result()
        # The slack program relaxes the task only: when the bounds alone cannot all hold (torques too small to
        # stop a joint before its limit) it has no solution either. Hold the bounds as well as the
        # unconstrained τ can: clip it, and say so.
        low = -np.inf if self._limits.torque_lower is None else self._limits.torque_lower
        high = np.inf if self._limits.torque_upper is None else self._limits.torque_upper
        tick.set_value(_Tick(np.clip(tau, low, high), TICK_FAILED, failure))


@dataclasses.dataclass
class _Tick:
    tau: np.ndarray
    status: float
    solver_result: SolutionResult = SolutionResult.kSolutionFound   # of the failed solve (TICK_FAILED)


def _checked_limits(limits: QpLimits, n: int, m: int) -> QpLimits:
    sizes = {"torque_lower": m, "torque_upper": m, "velocity": m, "position_lower": n, "position_upper": n}
    out = {}
    for field, size in sizes.items():
        value = getattr(limits, field)
        if value is None:
            out[field] = None
            continue
        value = np.asarray(value, float).reshape(-1)
        if value.size != size or np.any(np.isnan(value)):
            raise ValueError(f"QpLimits.{field}: expected {size} numbers (no NaN), got {value.size}")
        out[field] = value
    for field, map_field in (("wheel_speed", "wheel_speed_map"), ("wheel_torque", "wheel_torque_map")):
        value, mapping = getattr(limits, field), getattr(limits, map_field)
        out[field], out[map_field] = None, None
        if value is None:
            continue
        if not (np.isfinite(value) and value > 0):
            raise ValueError(f"QpLimits.{field}: is {value}; expected a positive number")
        mapping = None if mapping is None else np.asarray(mapping, float)
        if mapping is None or mapping.shape != (2, m) or not np.all(np.isfinite(mapping)):
            raise ValueError(f"QpLimits.{map_field}: expected a finite 2 × {m} map (left, right wheel), got "
                             f"{None if mapping is None else mapping.shape}")
        out[field], out[map_field] = float(value), mapping
    if out["velocity"] is not None and np.any(out["velocity"] < 0):
        raise ValueError("QpLimits.velocity: expected non-negative bounds")
    for low, high in (("torque_lower", "torque_upper"), ("position_lower", "position_upper")):
        if out[low] is not None and out[high] is not None and np.any(out[low] > out[high]):
            raise ValueError(f"QpLimits.{low}: above {high}; expected lower ≤ upper")
    return QpLimits(**out)


def wheel_maps(constraint, description, m: int) -> tuple[np.ndarray, np.ndarray] | None:
    """(W, T), 2 × m: (ω_L, ω_R) = W η and (τ_L, τ_R) = T τ of a differential drive; None for another base.

    `differential_drive`: the wheel formulas of model/constraints.DifferentialDrive (linear in η's and τ's
    first two entries, so their columns are the formulas at unit vectors); `differential_drive_wheels`:
    η and τ begin with the wheels' own rates and torques."""
    kind = description.base.kind
    if kind == "differential_drive_wheels":
        W = np.eye(2, m)
        return W, W.copy()
    if kind != "differential_drive" or not (description.base.wheel_radius and description.base.axle_track):
        return None
    r, b = description.base.wheel_radius, description.base.axle_track
    unit = np.eye(m)
    W = np.array([constraint.wheel_speeds(unit[:, j], r, b) for j in range(m)]).T
    T = np.array([constraint.wheel_torques(unit[:, j], r, b) for j in range(m)]).T
    return W, T


def _bounded_positions(limits: QpLimits, n: int) -> np.ndarray:
    """Mask of the coordinates with a finite position bound."""
    mask = np.zeros(n, bool)
    for bound in (limits.position_lower, limits.position_upper):
        if bound is not None:
            mask |= np.isfinite(bound)
    return mask


def position_acceleration_bounds(q, qdot, lo, hi):
    """(lower, upper) bounds on q̈ that keep q within [lo, hi]: the critically damped velocity damper
    (ë + 2ω ė + ω² e ≥ 0 for the distance e to each limit), and, for a joint closing on a limit faster
    than ω e, the braking deceleration ė² / 2e that stops it at the limit (the damper alone lets such
    a joint cross: from e0 with ė0 < −ω e0 its solution e = (e0 + (ė0 + ω e0) t) e^(−ω t) reaches 0).
    Slower, the damper is the tighter of the two, so the bounds far from a limit are the damper's."""
    omega = 1.0 / POSITION_TIME_CONSTANT
    e_lo, e_hi = q - lo, hi - q   # distances to the limits, ≥ 0 inside them
    lower = -omega * omega * e_lo - 2.0 * omega * qdot
    upper = omega * omega * e_hi - 2.0 * omega * qdot
    with np.errstate(divide="ignore", invalid="ignore"):
        closing_lo = (e_lo > 0) & (qdot < -omega * e_lo)
        closing_hi = (e_hi > 0) & (qdot > omega * e_hi)
        lower = np.where(closing_lo, np.maximum(lower, qdot * qdot / (2.0 * e_lo)), lower)
        upper = np.where(closing_hi, np.minimum(upper, -qdot * qdot / (2.0 * e_hi)), upper)
    # Braking hard enough can ask more than the other limit's damper allows (it bounds a fast joint's
    # deceleration away from that limit too): the limit being closed on wins, so lower ≤ upper.
    return np.where(closing_hi, np.minimum(lower, upper), lower), np.where(closing_lo, np.maximum(upper, lower), upper)


class _BoundRows:
    """The inequality rows on a: lower ≤ G a ≤ upper (velocity and position bounds), at one state.
    `positions`: (mask of the bounded coordinates, their lower and upper limits), found once."""

    def __init__(self, limits: QpLimits, positions, v, h: float):
        G, lower, upper = [], [], []
        m = v.eta.shape[0]
        if limits.velocity is not None:
            G.append(h * np.eye(m))
            lower.append(-limits.velocity - v.eta)
            upper.append(limits.velocity - v.eta)
        if limits.wheel_speed is not None:   # the wheels' speeds over the next period, as η's
            W = limits.wheel_speed_map
            G.append(h * W)
            lower.append(-limits.wheel_speed - W @ v.eta)
            upper.append(limits.wheel_speed - W @ v.eta)
        if positions is not None:
            bounded, lo, hi = positions
            G.append(v.S[bounded])
            q_lower, q_upper = position_acceleration_bounds(v.q[bounded], v.qdot[bounded], lo, hi)
            drift = v.Sdot_eta[bounded]   # q̈ = Ṡη + S a
            lower.append(q_lower - drift)
            upper.append(q_upper - drift)
        self.G = np.vstack(G) if G else np.zeros((0, m))
        self.lower = np.concatenate(lower) if lower else np.zeros(0)
        self.upper = np.concatenate(upper) if upper else np.zeros(0)
        self.torque = (limits.torque_lower, limits.torque_upper)
        self.wheel_torque = (limits.wheel_torque_map, limits.wheel_torque)

    def hold(self, a, tau) -> bool:
        # Every tick asks this, most say yes: each check returns early, through ndarray methods (numpy's
        # np.all wrappers cost µs each, measured).
        if self.G.shape[0]:
            Ga = self.G @ a
            if (Ga < self.lower - BOUND_TOLERANCE).any() or (Ga > self.upper + BOUND_TOLERANCE).any():
                return False
        low, high = self.torque
        if low is not None and (tau < low - BOUND_TOLERANCE).any():
            return False
        if high is not None and (tau > high + BOUND_TOLERANCE).any():
            return False
        T, wheel = self.wheel_torque
        return wheel is None or not (np.abs(T @ tau) > wheel + BOUND_TOLERANCE).any()


class _Inequalities:
    """Every bound of one tick as rows in a: lower ≤ C a ≤ upper (the velocity, position and wheel-speed
    bands, then the torque and wheel-torque rows through τ = P (M a + m))."""

    def __init__(self, rows: _BoundRows, M, m_bias, P):
        A, offset = (M, m_bias) if P is None else (P @ M, P @ m_bias)
        C, lower, upper = [rows.G], [rows.lower], [rows.upper]
        low, high = rows.torque
        if low is not None or high is not None:
            m = M.shape[0]
            C.append(A)
            lower.append((np.full(m, -np.inf) if low is None else low) - offset)
            upper.append((np.full(m, np.inf) if high is None else high) - offset)
        T, wheel = rows.wheel_torque
        if wheel is not None:
            C.append(T @ A)
            lower.append(-wheel - T @ offset)
            upper.append(wheel - T @ offset)
        self.C, self.lower, self.upper = np.vstack(C), np.concatenate(lower), np.concatenate(upper)


ACTIVE_SET_ITERATIONS = 8   # active-set changes tried before handing the tick to OSQP


def _active_set_solution(z, B, w, bounds: _Inequalities, a0) -> np.ndarray | None:
    """The task program's optimum by a primal active-set method, certified by the KKT conditions; None when
    it does not settle within ACTIVE_SET_ITERATIONS (then OSQP solves the tick).

    With the active rows E = [B; C_act] held at e = [w; their bounds], the minimizer of ½|a − z|² is
    a = z − Eᵀλ with (E Eᵀ) λ = E z − e. It is the QP's optimum when every other row holds and each active
    row's multiplier pushes the right way (λ ≥ 0 at an upper bound, ≤ 0 at a lower one): the KKT conditions
    of a convex program. Starts from the unconstrained optimum a0 and no active row; adds the most violated
    row, or drops the active row with the wrong sign, one at a time. Exact to round-off (OSQP's polished
    answer to ~1e-10), in ~10 µs where OSQP through MathematicalProgram takes ~100 (measured)."""
    C, lower, upper = bounds.C, bounds.lower, bounds.upper
    active = {}   # row → +1 at its upper bound, −1 at its lower one
    p = B.shape[0]
    a = a0
    for _ in range(ACTIVE_SET_ITERATIONS + 1):
        Ca = C @ a
        violation = np.maximum(Ca - upper, lower - Ca)
        worst = int(np.argmax(violation)) if violation.size else -1
        if worst >= 0 and violation[worst] > BOUND_TOLERANCE:
            active[worst] = 1.0 if Ca[worst] > upper[worst] else -1.0
        elif active and signs.min() < -1e-12:
            del active[index[int(np.argmin(signs))]]
        else:
            return a
        index = list(active)
        E = np.vstack([B, C[index]])
        e = np.concatenate([w, [upper[i] if active[i] > 0 else lower[i] for i in index]])
        # The small SPD solve in the kernels' Cholesky (numpy.linalg's wrappers cost ~10x the arithmetic).
        L, det = kernels.cholesky(E @ E.T)
        if det == 0.0:                   # dependent rows (a bound along the task): OSQP's case
            return None
        lam = kernels.cholesky_solve(L, E @ z - e)
        a = z - E.T @ lam
        if np.abs(E @ a - e).max(initial=0.0) > 1e-9 * (1.0 + np.abs(e).max(initial=0.0)):
            return None                  # nearly dependent rows: the solve lost the equalities
        signs = np.array([active[i] for i in index]) * lam[p:]
    return None


class _Program:
    """One MathematicalProgram over x = (a[, s]), built once; `update` writes a tick's coefficients.

    τ is not a variable: the dynamics (eq. 8) fix it, τ = P (M a + m) with P = (SᵀS)⁻¹ (I for orthonormal
    columns), so the torque bounds are rows in a. Half the variables and no equality for the dynamics: the
    same optimum as the program over (a, τ), solved in about half the time (measured, OSQP)."""

    def __init__(self, n: int, m: int, p: int, limits: QpLimits, slack: bool):
        self.prog = MathematicalProgram()
        self.slack_size = k = p if slack else 0
        size = m + k
        self.x = self.prog.NewContinuousVariables(size, "x")
        self._m, self._p = m, p
        # The coefficients' arrays, written in place per tick (Drake copies them on update).
        self._Q, self._b = np.eye(size), np.zeros(size)
        if k:
            self._Q[m:, m:] = TASK_SLACK_WEIGHT * np.eye(p)
        self._A_task = np.zeros((p, size))
        if k:
            self._A_task[:, m:] = -np.eye(p)
        self._cost = self.prog.AddQuadraticCost(self._Q, self._b, self.x, is_convex=True)
        self._task = self.prog.AddLinearEqualityConstraint(self._A_task, np.zeros(p), self.x)
        rows = ((m if limits.velocity is not None else 0) + (2 if limits.wheel_speed is not None else 0)
                + int(np.count_nonzero(_bounded_positions(limits, n))))
        self._G = np.zeros((rows, size))
        self._bands = self.prog.AddLinearConstraint(self._G, np.full(rows, -np.inf), np.full(rows, np.inf),
                                                    self.x) if rows else None
        low = np.full(m, -np.inf) if limits.torque_lower is None else limits.torque_lower
        high = np.full(m, np.inf) if limits.torque_upper is None else limits.torque_upper
        self._torque_bounds = (low, high) if (np.isfinite(low).any() or np.isfinite(high).any()) else None
        self._wheel = None if limits.wheel_torque is None else (limits.wheel_torque_map, limits.wheel_torque)
        torque_rows = (m if self._torque_bounds else 0) + (2 if self._wheel else 0)
        self._T = np.zeros((torque_rows, size))
        self._torques = self.prog.AddLinearConstraint(self._T, np.full(torque_rows, -np.inf),
                                                      np.full(torque_rows, np.inf), self.x) if torque_rows else None

    def update(self, M, m_bias, P, B, w, z, lam2, rows: _BoundRows) -> None:
        m, p = self._m, self._p
        Q, b = self._Q, self._b
        Q[:m, :m] = np.eye(m)
        b[:m] = -z
        if lam2 > 0.0:   # near a singularity: the task as a weighted term (the damped least-squares form)
            Q[:m, :m] += B.T @ B / lam2
            b[:m] -= B.T @ w / lam2
            self._A_task[:, :m] = 0.0
            self._task.evaluator().UpdateCoefficients(self._A_task, np.zeros(p))
        else:
            self._A_task[:, :m] = B
            self._task.evaluator().UpdateCoefficients(self._A_task, w)
        self._cost.evaluator().UpdateCoefficients(Q, b, is_convex=True)   # convex by construction: no check
        if self._bands is not None:
            self._G[:, :m] = rows.G
            self._bands.evaluator().UpdateCoefficients(self._G, rows.lower, rows.upper)
        if self._torques is not None:
            A, offset = (M, m_bias) if P is None else (P @ M, P @ m_bias)   # τ = A a + offset
            blocks, lower, upper = [], [], []
            if self._torque_bounds:
                low, high = self._torque_bounds
                blocks.append(A)
                lower.append(low - offset)
                upper.append(high - offset)
            if self._wheel:
                T, limit = self._wheel
                blocks.append(T @ A)
                lower.append(-limit - T @ offset)
                upper.append(limit - T @ offset)
            self._T[:, :m] = np.vstack(blocks)
            self._torques.evaluator().UpdateCoefficients(self._T, np.concatenate(lower), np.concatenate(upper))

"""The log of a run: recorded once per integrator step, never by a periodic event.

A periodic logger (LogVectorOutput with a period) ends integrator steps at its
sample times, so its period would change the simulated numbers. Instead the
simulator's monitor, called after every step, records the step's end time
and state, and the outputs are evaluated at them after the run (`StepRecorder`);
the summary is computed from those per-step rows, and a positive `log_period` only resamples what is saved
(`resample`): q by cubic Hermite with the logged q̇, the other columns
linearly between steps, r and the error recomputed from the resampled q.
"""

import math

import numpy as np

from drake_mm import kernels
from drake_mm.description.types import has_wheels
from drake_mm.model.constraints import DifferentialDrive
from drake_mm.viz.interpolation import distinct_times, hermite, hermite_basis, sample_times

# log.npz: key → (description, unit); shapes are (samples, columns).
LOG_FIELDS = {
    "t": ("time", "s"),
    "q": ("positions q (DH order)", "m, rad"),
    "v": ("q̇ = S(q) η", "m/s, rad/s"),
    "eta": ("actuator velocities η", "m/s, rad/s"),
    "tau": ("actuation τ", "N, N·m"),
    "r": ("task posture r = f(q)", "m, rad"),
    "r_des": ("reference r_d", "m, rad"),
    "rdot_des": ("reference rate ṙ_d", "m/s, rad/s"),
    "task_error": ("r̃ = r_d − r", "m, rad"),
    "constraint_residual": ("Aᵀ(q) q̇ (0 when rolling without slip)", "m/s"),
    "wheel_speeds": ("(left, right) wheel rates (differential drive)", "rad/s"),
    "wheel_torques": ("(left, right) wheel torques (differential drive)", "N·m"),
    # formulation contact only (contact_plant.ContactStateConverter): measured on the wheels.
    "wheel_lateral_slip": ("(left, right) wheel contact point velocity along the axle", "m/s"),
    "wheel_longitudinal_slip": ("(left, right) wheel contact point velocity along the rolling direction", "m/s"),
}
# Measured columns a station may log besides the state (its log_ports of these names).
SLIP_FIELDS = ("wheel_lateral_slip", "wheel_longitudinal_slip")


class StepRecorder:
    """Records every step end's (t, x) and evaluates the per-step log from them after the run.

    The monitor (sim/simulator.RunMonitor) calls `record` after every step. It stores the time
    and the diagram's whole state, continuous and discrete (the reference's active segment, a
    sampled controller's held τ, the drift rate ρ) in a preallocated table, doubled when full:
    a copy, no evaluation. `arrays` then sets a scratch context to each row and reads the log's
    ports there (q, q̇, η, τ, r_d, ṙ_d, r̈_d and the measured columns): the same computation at
    the same (t, x) as reading them in the monitor, so the same numbers. Read in the monitor,
    that evaluation would cost a whole evaluator + RAC + ID pass per step that the next step's
    first stage does not reuse (the integrator invalidates the cache in between).

    A diagram with abstract state (not a vector to copy) is read at every step instead
    (`eager`), as is any diagram when `eager=True` (the monitor's choice for a first-same-as-last
    scheme, whose last stage left these values in Drake's cache; and the oracle the log evaluated
    after the run is tested against). Either way r and ṙ = B η come from the station's model at
    the state when it is the simulated robot's (no model mismatch), else row by row (`with_derived`).
    """

    def __init__(self, station, eager: bool = False):
        self._station = station
        self._ports = station.log_ports
        self._eager = eager
        self._contexts = None
        robot = station.robot
        n, m, p = robot.num_positions, robot.num_actuators, robot.plant_model.task_size
        self._n, self._m, self._p = n, m, p
        # Measured columns (formulation contact's wheel slip), logged after the state's.
        self._extra = {k: self._ports[k].size() for k in SLIP_FIELDS if k in self._ports}
        self._width = 1 + 2 * n + m + m + 3 * p + sum(self._extra.values())   # a row of the log's ports
        self._data = None
        self._size = 0
        self._continuous = 0
        self._groups = []   # (start, end) of each discrete group in a row, after t and x_c
        self.task_rate = None   # ṙ = B η at the steps, set by `arrays` when the evaluation gave it
        self._model = self._model_context = None
        self._scratch = None   # the context the log is evaluated on after the run (not eager)

    def bind(self, root_context) -> None:
        """Uses this diagram context (the simulator's) from now on; sizes the table for the run."""
        self._eager = self._eager or root_context.num_abstract_states() > 0
        self._contexts = self._port_contexts(root_context)
        self._continuous = root_context.num_continuous_states()
        # A discrete plant (formulation contact): its own state is the physical one.
        self._plant_context = None if self._continuous else \
            self._station.plant.GetMyContextFromRoot(root_context)
        start = 1 + self._continuous
        self._groups = []
        for i in range(root_context.num_discrete_state_groups()):
            size = root_context.get_discrete_state(i).size()
            self._groups.append((start, start + size))
            start += size
        self._scratch = None if self._eager else root_context.Clone()
        self._model = self._model_port()
        self._model_context = None if self._model is None or not self._eager else \
            self._model.get_system().GetMyContextFromRoot(root_context)
        # One row per step: room for the steps of a run at max_step_size, doubled if it takes more.
        # An eager row: the ports' values, then r and B η from the model at the state if it is read.
        config = self._station.scenario.simulator_config
        expected = self._station.scenario.duration / max(config.max_step_size, 1e-3)
        eager_width = self._width + (0 if self._model is None else 2 * self._p)
        self._data = np.empty((int(min(max(expected, 256), 1 << 16)), eager_width if self._eager else start))
        self._size = 0

    def _port_contexts(self, root_context) -> dict:
        return {k: port.get_system().GetMyContextFromRoot(root_context) for k, port in self._ports.items()}

    def _port_row(self, ctx: dict) -> np.ndarray:
        """The log's port values at the contexts `ctx` (one row of the per-step table)."""
        ports = self._ports
        return np.concatenate([ports["plant_state"].Eval(ctx["plant_state"]),
                               ports["reduced_state"].Eval(ctx["reduced_state"])[self._n:],
                               ports["tau"].Eval(ctx["tau"]), ports["reference"].Eval(ctx["reference"])]
                              + [ports[k].Eval(ctx[k]) for k in self._extra])

    def record(self, root_context) -> bool:
        """Stores this step's row; False (and nothing stored) when its state is not finite."""
        if self._size == len(self._data):
            self._data = np.concatenate([self._data, np.empty_like(self._data)])
        row = self._data[self._size]
        row[0] = root_context.get_time()
        if self._eager:
            # The state is checked before any evaluation: a non-finite one fails the run, not a kernel.
            if not np.isfinite(self._physical_state(root_context)).all():
                return False
            width = self._width   # every value is evaluated before the row counts: a row is whole or absent
            row[1:width] = self._port_row(self._contexts)
            if self._model is not None:   # evaluated for τ already: the same object the controller read
                values = self._model.Eval(self._model_context).values
                row[width:width + self._p] = values.r
                row[width + self._p:] = values.B @ values.eta
        else:
            if self._continuous:
                row[1:1 + self._continuous] = root_context.get_continuous_state_vector().CopyToVector()
            for i, (a, b) in enumerate(self._groups):
                row[a:b] = root_context.get_discrete_state(i).value()
            physical = row[1:1 + self._continuous] if self._continuous else self._physical_state(root_context)
            if not np.isfinite(physical).all():
                return False
        self._size += 1
        return True

    def _physical_state(self, root_context) -> np.ndarray:
        """The plant's state: the diagram's continuous state, or (formulation contact) the discrete plant's
        (q, v). Other discrete state may be NaN by design (the projection's step start before the first
        step, a controller's of the user's before its first measurement): not the run's to judge."""
        if self._continuous:
            return root_context.get_continuous_state_vector().CopyToVector()
        return self._station.plant.GetPositionsAndVelocities(self._plant_context)

    def current(self, root_context) -> tuple[np.ndarray, np.ndarray]:
        """(q, η) at `root_context` (the live view's, at its own pace)."""
        ports, ctx, n = self._ports, self._contexts, self._n
        return ports["plant_state"].Eval(ctx["plant_state"])[:n], ports["reduced_state"].Eval(ctx["reduced_state"])[n:]

    def __len__(self) -> int:
        return self._size

    def _model_port(self):
        """The station's `model_at_state` output when it is the simulated robot's model (no model
        mismatch: otherwise it is the controller's), else None."""
        station = self._station
        if station.mismatch.get("model_mismatch") or not station.station.HasOutputPort("model_at_state"):
            return None
        return station.station.GetOutputPort("model_at_state")

    def _port_rows(self):
        """(rows, r, Bη): the log's port values at every recorded step (t first), and r = f(q) and
        ṙ = B η where the evaluation gave them (the station's model at state), else None."""
        recorded = self._data[:self._size]
        if self._eager:
            width, p = self._width, self._p
            if self._model is None:
                return recorded, None, None
            return recorded[:, :width], recorded[:, width:width + p], recorded[:, width + p:]
        scratch, ctx = self._scratch, self._port_contexts(self._scratch)
        model = self._model
        model_context = None if model is None else model.get_system().GetMyContextFromRoot(scratch)
        rows = np.empty((self._size, self._width))
        r = np.empty((self._size, self._p)) if model is not None else None
        rate = np.empty((self._size, self._p)) if model is not None else None
        for k, x in enumerate(recorded):
            scratch.SetTime(x[0])
            if self._continuous:
                scratch.SetContinuousState(x[1:1 + self._continuous])
            for i, (a, b) in enumerate(self._groups):
                scratch.SetDiscreteState(i, x[a:b])
            try:
                rows[k, 1:] = self._port_row(ctx)
            except (RuntimeError, ValueError, FloatingPointError):
                # The state the run failed at: its evaluation is what ended the run (the next
                # step's first stage raised it); a row is whole or absent.
                if k == self._size - 1:
                    rows, r, rate = rows[:k], None if r is None else r[:k], None if rate is None else rate[:k]
                    break
                raise
            if model is not None:   # already computed for τ: the same object the controller read
                values = model.Eval(model_context).values
                r[k] = values.r
                rate[k] = values.B @ values.eta
        rows[:, 0] = recorded[:len(rows), 0]
        return rows, r, rate

    def arrays(self) -> dict:
        """The per-step log with r, the error, Aᵀq̇ (exact, from q and q̇) and the wheels; with
        `task_rate` ṙ = B η at the steps for the summary's peak error (not a log.npz column)."""
        n, m, p = self._n, self._m, self._p
        r = rate = None
        if self._data is None:
            rows = np.zeros((0, self._width))
        else:
            rows, r, rate = self._port_rows()
        columns = np.cumsum([0, 1, n, n, m, m, p, p])
        t, q, v, eta, tau, r_des, rdot_des = (rows[:, a:b] for a, b in zip(columns[:-1], columns[1:]))
        log = {"t": t[:, 0], "q": q, "v": v, "eta": eta, "tau": tau, "r_des": r_des, "rdot_des": rdot_des}
        start = columns[-1] + p   # after r̈_d
        for key, size in self._extra.items():
            log[key] = rows[:, start:start + size]
            start += size
        self.task_rate = rate
        return with_derived(self._station.robot, log, r)


def with_derived(robot, log: dict, r: np.ndarray | None = None) -> dict:
    """Adds r (unless given), task_error, constraint_residual (and the wheels) computed from q, q̇, η, τ."""
    q, v, size, p = log["q"], log["v"], len(log["t"]), robot.plant_model.task_size
    if r is None:
        r = np.array([robot.task_pose(qi) for qi in q]).reshape(size, p)
    error = task_errors(robot, log["r_des"], r)
    residual = constraint_residuals(robot, q, v)
    out = {"t": log["t"], "q": q, "v": v, "eta": log["eta"], "r": r, "r_des": log["r_des"],
           "rdot_des": log["rdot_des"], "task_error": error, "tau": log["tau"], "constraint_residual": residual}
    out.update({k: log[k] for k in SLIP_FIELDS if k in log})
    description = robot.description
    if has_wheels(description):
        # Column-wise through the formulas (no input checks: a failed run's last row may be non-finite).
        rw, b = description.base.wheel_radius, description.base.axle_track
        out["wheel_speeds"] = np.column_stack(DifferentialDrive.wheel_speeds(out["eta"].T, rw, b)).reshape(size, 2)
        out["wheel_torques"] = np.column_stack(DifferentialDrive.wheel_torques(out["tau"].T, rw, b)).reshape(size, 2)
    return out


def task_errors(robot, r_des: np.ndarray, r: np.ndarray) -> np.ndarray:
    """r̃ = r_d − r row by row (kernels.task_error), column-wise unless a frame is a pose (its
    rotation error is not a difference)."""
    codes = robot.plant_model.task_code
    if any(code == kernels.POSE for code in codes):
        return np.array([robot.task_error(rd, ri) for rd, ri in zip(r_des, r)]).reshape(r.shape)
    error = r_des - r
    for frame, code in enumerate(codes):   # 3 rows per frame; kernels.wrap_angle's formula on ψ_e's column
        if code == kernels.PLANAR_POSTURE:
            error[:, 3 * frame + 2] = (error[:, 3 * frame + 2] + math.pi) % (2 * math.pi) - math.pi
    return error


def constraint_residuals(robot, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
    """Aᵀ(q) q̇ row by row; for a built-in base kind its leaf formula runs on the columns at once
    (A's entries are element-wise in q)."""
    constraint, size, k = robot.constraint, len(q), robot.num_constraints
    if not hasattr(constraint, "code") or size == 0:   # a custom constraint: its own A(q)
        return np.array([robot.constraint_residual(qi, vi) for qi, vi in zip(q, qdot)]).reshape(size, k)
    A = np.zeros((q.shape[1], k, size))   # A(q) per row, the rows on the last axis
    kernels.LEAVES[constraint.code].py_func(kernels.CONSTRAINT_MATRIX, q.T, q.T, constraint.wheelbase, A,
                                            np.zeros(0))
    return np.einsum("nks,sn->sk", A, qdot)


def drift_distance(t: np.ndarray, residual: np.ndarray) -> float:
    """∫ |Aᵀq̇| dt over the run (m for a differential drive), by the trapezoid over the steps'
    end values (the norm over the constraints); 0 for fewer than two steps or k = 0."""
    if len(t) < 2 or residual.shape[1] == 0:
        return 0.0
    speed = np.linalg.norm(residual, axis=1)
    return float(np.diff(t) @ (0.5 * (speed[1:] + speed[:-1])))


def slip_summary(log: dict) -> dict:
    """max_lateral_slip_speed, max_longitudinal_slip_speed (m/s, over both wheels and every step)
    and slip_distance (m: how far the wheel that slid more slid over the floor, Σ h_k |v_slip,k|,
    each step's end velocity over the step, as the discrete plant moves); None without slip columns
    (the ideal formulations assume rolling)."""
    if not all(k in log for k in SLIP_FIELDS):
        return {"max_lateral_slip_speed": None, "max_longitudinal_slip_speed": None, "slip_distance": None}
    lateral, longitudinal = log["wheel_lateral_slip"], log["wheel_longitudinal_slip"]
    if len(log["t"]) < 2:
        return {"max_lateral_slip_speed": 0.0, "max_longitudinal_slip_speed": 0.0, "slip_distance": 0.0}
    speed = np.hypot(lateral, longitudinal)[1:]
    return {"max_lateral_slip_speed": float(np.max(np.abs(lateral))),
            "max_longitudinal_slip_speed": float(np.max(np.abs(longitudinal))),
            "slip_distance": float(np.max(np.diff(log["t"]) @ speed))}


def resample(robot, log: dict, period: float, reference=None) -> dict:
    """The per-step `log` at `sample_times(...)`: q by cubic Hermite with q̇ (exact at the steps),
    v, η, τ linearly, r_d from `reference(t)` when given (exact) else linearly; r, the error and
    the wheels recomputed; Aᵀq̇ linearly between the steps' exact values."""
    t = log["t"]
    if period <= 0 or len(t) < 2:
        return log
    keep = distinct_times(t)
    t, rows = t[keep], {k: v[keep] for k, v in log.items() if k != "t"}
    if len(t) < 2:
        return log
    times = sample_times(t[0], t[-1], period)

    def linear(a):
        return np.column_stack([np.interp(times, t, a[:, k]) for k in range(a.shape[1])]).reshape(len(times), -1)

    out = {"t": times, "q": hermite(t, rows["q"], rows["v"], times), "v": linear(rows["v"]),
           "eta": linear(rows["eta"]), "tau": linear(rows["tau"]), "rdot_des": linear(rows["rdot_des"]),
           "r_des": np.array([reference(s) for s in times]) if reference is not None else linear(rows["r_des"])}
    out.update({k: linear(rows[k]) for k in SLIP_FIELDS if k in rows})
    out = with_derived(robot, out)
    out["constraint_residual"] = linear(rows["constraint_residual"])
    return out


def peak_error_norm(robot, log: dict, points_per_step: int = 16, reference_rate=None, task_rate=None,
                    reference_breaks=None) -> float:
    """max_t |r̃(t)| over the continuous trajectory, not only at the step ends.

    Between two steps r̃ is the cubic Hermite through the steps' r̃ and ṙ̃ = ṙ_d − B η
    (exact at the steps), so a peak that falls inside a long step is found to O(h⁴)
    instead of being missed. For a pose task (whose rotation error's rate is not
    ω_d − ω exactly) the step values are used as they are.

    Args:
        reference_rate: optional ṙ_d(t), right-continuous. A step that starts at a break of the
            reference (where ṙ_d jumps) starts on the new segment, while the row logged at that
            instant holds the old one; with this, each step's starting slope is the new one.
        task_rate: ṙ = B η at the steps if the caller has it (StepRecorder.task_rate), else
            computed here from q and η.
        reference_breaks: the times at which ṙ_d may jump; when given, `reference_rate` is called
            only at the steps at those times (elsewhere it is the logged ṙ_d).
    """
    t, e = log["t"], log["task_error"]
    if len(t) == 0:
        return math.nan
    at_steps = float(np.max(np.linalg.norm(e, axis=1)))
    if len(t) < 2 or robot.plant_model.task_kind == "pose":
        return at_steps
    rate = task_rate if task_rate is not None else np.array(
        [robot.posture_kinematics(q) @ eta for q, eta in zip(log["q"], log["eta"])])
    edot = log["rdot_des"] - rate
    if reference_rate is None:
        edot_start = edot
    elif reference_breaks is None:
        edot_start = np.array([reference_rate(s) for s in t]) - rate
    else:
        edot_start = edot.copy()
        for k in np.flatnonzero(np.isin(t, reference_breaks)):
            edot_start[k] = reference_rate(t[k]) - rate[k]
    h00, h10, h01, h11 = hermite_basis(np.linspace(0.0, 1.0, points_per_step + 1)[None, :, None])
    between = 0.0
    for a in range(0, len(t) - 1, 4096):   # in blocks: memory stays small for 100k-step runs
        b = min(a + 4096, len(t) - 1)
        h = np.diff(t[a:b + 1])[:, None, None]
        inside = (h00 * e[a:b, None] + h10 * h * edot_start[a:b, None]
                  + h01 * e[a + 1:b + 1, None] + h11 * h * edot[a + 1:b + 1, None])
        with np.errstate(invalid="ignore"):
            between = max(between, float(np.nanmax(np.linalg.norm(inside, axis=2), initial=0.0)))
    return max(at_steps, float(between))

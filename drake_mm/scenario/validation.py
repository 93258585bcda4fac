"""Checks a loaded Scenario against its robot: types, sizes, finiteness and ranges.

Sizes come from the robot: n positions, m = n − k actuators, p task coordinates (3, or 6
for a 'pose' task). Every error is a ScenarioError naming the scenario's source, the
field and the fix; a problem inside a robot file names that file and its field.
"""

import math

import numpy as np
from pydrake.systems.analysis import GetIntegrationSchemes

from drake_mm.description.types import DescriptionError
from drake_mm.description.checks import validate
from drake_mm.model.description_cache import cached_description
from drake_mm.io.errors import InputError, raising_as
from drake_mm.model.mismatch import per_item, perturbed_description
from drake_mm.scenario.config import FORMULATIONS, REFERENCE_KINDS, Scenario, ScenarioError
from drake_mm.scenario.contact_config import WHEEL_CONTACTS
from drake_mm.scenario.controller_config import CONTROLLER_KINDS, MAX_CONTROL_RATE, NULL_SPACE_OBJECTIVES, TASK_SOURCES
from drake_mm.scenario.controller_defaults import DEFAULT_K0, DEFAULT_K1
from drake_mm.io.typed_yaml import require_finite

# Ranges (s): a shorter reference segment makes Drake's PiecewisePolynomial abort (breaks
# closer than ~2e-16 s) or the quintic's 1/T^5 overflow; a shorter positive log period
# makes the simulator stop at every sample, forever.
MIN_SEGMENT_DURATION = 1e-6
MIN_LOG_PERIOD = 1e-6
# A run needs at least (duration − start_time) / max_step_size steps (exactly that many
# with a fixed step); beyond this many it would not finish in hours and its per-step log
# would not fit in memory (the paper's example takes ~500 steps).
MAX_STEPS = 10_000_000
# s: the contact plant's longest step (its controller samples at this period).
MAX_CONTACT_TIME_STEP = 0.01


def task_size_of(description) -> int:
    """p, the number of task coordinates: per task frame 6 for a 'pose' (x, y, z, roll, pitch, yaw), else 3."""
    return sum(frame.size for frame in description.task_frames())


def validate_scenario(scenario: Scenario, source: str | None = None) -> None:
    """Checks types, sizes against the robot (n positions, m = n − k actuators, p task
    coordinates: 3, or 6 for a 'pose' task, per task frame), finiteness and ranges.

    About 0.2 ms: the robot's description is the shared, cached one (model/description_cache.py).
    (The station also warns about unreachable goals: scenario.reach.)

    Args:
        source: what an error names (e.g. "--scenario_text"); default the scenario's `source`.

    Raises:
        ScenarioError naming the source and the field; a problem inside the robot file names
        that file and its field.
    """
    src = source or scenario.source or "<scenario>"
    description = _robot_description(scenario.robot, src, "robot")
    n = description.num_positions
    m = description.num_actuators
    p = task_size_of(description)
    with raising_as(ScenarioError):
        _validate_run(scenario, src, n, m)
        _validate_reference(scenario.reference, src, p)
        _validate_controller(scenario.controller, src, n, m, p)
        _validate_simulator(scenario, src)
        _validate_mismatch(scenario, src, description)
        _validate_contact(scenario, src, description)


def _robot_description(robot: str, src: str, field: str):
    """The description of a scenario's robot (or model_mismatch.robot): a problem inside
    the file names that file and its field; one with the name itself names `field`."""
    try:
        return cached_description(robot)
    except DescriptionError as e:
        if e.field:
            raise
        raise ScenarioError(src, field, f"{robot!r} {e.problem}") from None


def _one_of(value, choices, src: str, field: str, what: str) -> None:
    if value not in choices:
        raise ScenarioError(src, field, f"unknown {what} {value!r}; expected one of {list(choices)}")


def _validate_run(scenario: Scenario, src: str, n: int, m: int) -> None:
    """The top-level fields: formulation, initial state, duration, logging and step floor, γ."""
    _one_of(scenario.formulation, FORMULATIONS, src, "formulation", "formulation")
    for field, size, what in (("initial_positions", n, "q0, one per DH row"),
                              ("initial_velocities", m, "η0, one per actuator (n − k)")):
        value = getattr(scenario, field)
        if value is not None:
            require_finite(value, src, field, size=size, hint=f" ({what})")
    if scenario.position_limits is not None:
        _validate_position_limits(scenario.position_limits, src, n)
    require_finite(scenario.duration, src, "duration", positive=True, hint=" (the end time of the run, s)")
    require_finite(scenario.log_period, src, "log_period", nonnegative=True)
    if 0 < scenario.log_period < MIN_LOG_PERIOD:
        raise ScenarioError(src, "log_period", f"is {scenario.log_period:g} s; expected 0 (log every step) or at "
                            f"least {MIN_LOG_PERIOD:g} s")
    require_finite(scenario.min_step_size, src, "min_step_size", nonnegative=True, hint=" (0 disables it)")
    require_finite(scenario.constraint_stabilization, src, "constraint_stabilization", nonnegative=True,
                   hint=" (γ in 1/s; 0 disables the drift correction)")


def _validate_position_limits(limits, src: str, n: int) -> None:
    """position_limits: n pairs [lower, upper], no NaN, lower ≤ upper (±inf for an open side)."""
    if len(limits) != n:
        raise ScenarioError(src, "position_limits", f"has {len(limits)} pairs; expected {n}, one [lower, upper] "
                            "per coordinate of q (-.inf/.inf for an open side)")
    for i, pair in enumerate(limits):
        field = f"position_limits[{i}]"
        if len(pair) != 2 or any(isinstance(x, bool) or not isinstance(x, (int, float)) or x != x for x in pair):
            raise ScenarioError(src, field, f"is {pair!r}; expected [lower, upper], two numbers (no NaN)")
        if pair[0] > pair[1]:
            raise ScenarioError(src, field, f"lower {pair[0]:g} is above upper {pair[1]:g}; expected lower ≤ upper")


def _validate_reference(ref, src: str, p: int) -> None:
    """reference: p task coordinates per point, and segments Drake's PiecewisePolynomial accepts."""
    _one_of(ref.kind, REFERENCE_KINDS, src, "reference.kind", "reference")
    if ref.start is not None:
        require_finite(ref.start, src, "reference.start", size=p, hint=" (task coordinates)")
    require_finite(ref.start_time, src, "reference.start_time", nonnegative=True)
    if ref.kind in ("line", "quintic"):
        if ref.goal is None:
            raise ScenarioError(src, "reference.goal", f"missing; expected {p} task coordinates")
        require_finite(ref.goal, src, "reference.goal", size=p, hint=" (task coordinates)")
        require_finite(ref.duration, src, "reference.duration", positive=True)
        durations, field = [ref.duration], "reference.duration"
    else:
        if not ref.points:
            raise ScenarioError(src, "reference.points", "missing; expected a list of waypoints after the start")
        for i, point in enumerate(ref.points):
            require_finite(point, src, f"reference.points[{i}]", size=p, hint=" (task coordinates)")
        require_finite(ref.durations, src, "reference.durations", size=len(ref.points), positive=True,
                       hint=" (one per segment, as many as points)")
        _one_of(ref.interpolation, ("line", "quintic"), src, "reference.interpolation", "interpolation")
        durations, field = ref.durations, "reference.durations"
    # The trajectory's breaks: Drake needs them increasing and apart; a quintic divides by T^5.
    breaks = ref.start_time + np.concatenate([[0.0], np.cumsum(durations)])
    for i, gap in enumerate(np.diff(breaks)):
        name = field if field == "reference.duration" else f"{field}[{i}]"
        if not (math.isfinite(breaks[i + 1]) and gap >= MIN_SEGMENT_DURATION):
            raise ScenarioError(src, name, f"is {durations[i]:g} s, which after reference.start_time = "
                                f"{ref.start_time:g} s leaves a segment of {gap:g} s; expected segments of at least "
                                f"{MIN_SEGMENT_DURATION:g} s ending at a finite time")


def _validate_controller(c, src: str, n: int, m: int, p: int) -> None:
    """controller: stable gains, one per task coordinate; damping, null space and priority levels; the
    kind, rate, sensor noise and delay."""
    hurwitz = (" (ë + K1 ė + K0 e = 0 is stable iff s² + K1_i s + K0_i is Hurwitz for every i, which for "
               "diagonal gains is exactly K0_i > 0 and K1_i > 0)")
    for name, gains in (("K0", c.K0), ("K1", c.K1)):
        check_gains(gains, src, f"controller.{name}", p, "task coordinate", hurwitz)
    require_finite(c.damped_least_squares.threshold, src, "controller.damped_least_squares.threshold",
                   nonnegative=True, hint=" (0 disables the damping)")
    require_finite(c.damped_least_squares.max_damping, src, "controller.damped_least_squares.max_damping",
                   nonnegative=True)
    ns = c.null_space
    _one_of(ns.objective, NULL_SPACE_OBJECTIVES, src, "controller.null_space.objective", "objective")
    require_finite(ns.gain, src, "controller.null_space.gain", nonnegative=True)
    require_finite(ns.damping, src, "controller.null_space.damping", nonnegative=True)
    if ns.preferred_arm_positions is not None:
        require_finite(ns.preferred_arm_positions, src, "controller.null_space.preferred_arm_positions",
                       size=n - 3, hint=" (the arm joints q[3:], n − 3)")
    check_priority_tasks(c.priority, n, p, src, "controller.priority")
    _one_of(c.kind, CONTROLLER_KINDS, src, "controller.kind", "controller kind")
    if c.rate is not None:
        require_finite(c.rate, src, "controller.rate", positive=True, hint=" (Hz; leave it out for a continuous rac)")
        if c.rate > MAX_CONTROL_RATE:
            raise ScenarioError(src, "controller.rate", f"is {c.rate:g} Hz; expected at most {MAX_CONTROL_RATE:g} Hz "
                                "(a period of at least 10 µs)")
    _validate_sensing(c, src, n, m)
    if c.kind == "qp":
        if c.priority:
            raise ScenarioError(src, "controller.priority", "is given with kind qp; expected one of them (the QP's "
                                "task is the RAC's, its lowest task the null-space motion)")
        if ns.objective == "manipulability":
            raise ScenarioError(src, "controller.null_space.objective", "is manipulability with kind qp; expected "
                                "posture or none")


def _validate_sensing(c, src: str, n: int, m: int) -> None:
    """controller.noise and controller.delay_periods: non-negative deviations (one per coordinate or one
    for all), a seed numpy takes, a whole number of periods, and a rate to count them in."""
    if c.noise is not None:
        for field, size, what in (("q", n, "position, m or rad"), ("eta", m, "actuator velocity, m/s or rad/s")):
            value = getattr(c.noise, field)
            name = f"controller.noise.{field}"
            if isinstance(value, (list, tuple)):
                require_finite(value, src, name, size=size, hint=f" (one standard deviation per {what}, "
                               "or one number for all)")
            require_finite(value, src, name, nonnegative=True, hint=" (a standard deviation; 0 for none)")
        require_finite(c.noise.seed, src, "controller.noise.seed", nonnegative=True,
                       hint=" (numpy's Generator takes seeds ≥ 0)")
    require_finite(c.delay_periods, src, "controller.delay_periods", nonnegative=True,
                   hint=" (controller periods; 0 for none)")
    if c.delay_periods != int(c.delay_periods):
        raise ScenarioError(src, "controller.delay_periods", f"is {c.delay_periods:g}; expected a whole number of "
                            "controller periods (the delay is K / controller.rate)")
    if c.sample_rate() is None:
        for field, given in (("noise", c.noise is not None), ("delay_periods", c.delay_periods != 0)):
            if given:
                raise ScenarioError(src, f"controller.{field}", "is given without controller.rate; expected a rate "
                                    "(Hz) for the sampled controller that sees it, e.g. controller: {rate: 500}")


def check_gains(gains, source: str, field: str, size: int, what: str, hint: str = "") -> None:
    """Diagonal gains: one positive number per `what` (`size` of them) or one number for all.

    Raises:
        InputError(source, field, problem) with the fix.
    """
    if isinstance(gains, (list, tuple)):
        require_finite(gains, source, field, size=size, hint=f" (one per {what}), or one number for all (e.g. "
                       f"{field.rpartition('.')[2]}: {DEFAULT_K0 if field.endswith('K0') else DEFAULT_K1:g})")
    require_finite(gains, source, field, positive=True, hint=hint)


def check_priority_tasks(tasks, n: int, p: int, source: str = "<tasks>", field: str = "controller.priority") -> None:
    """Checks named levels over rows of r (source "task") or coordinates of q ("configuration").

    Each task needs a unique, non-empty name (a configuration task's input port is named
    after it), a known source, distinct indices in range (0..p−1 for rows of the task
    vector r, 0..n−1 for coordinates of q), and, where given, positive finite gains (one per
    index, or one number for all) and one finite target per index. An empty list is valid
    (no hierarchy).

    Raises:
        InputError(source, "<field>[i].<name|source|indices|K0|K1|target>", problem).
    """
    names = set()
    for i, task in enumerate(tasks):
        f = f"{field}[{i}]"
        if not task.name or task.name in names:
            raise InputError(source, f"{f}.name", f"expected a unique, non-empty name, got {task.name!r}")
        names.add(task.name)
        if task.source not in TASK_SOURCES:
            raise InputError(source, f"{f}.source", f"unknown source {task.source!r}; expected one of "
                             f"{list(TASK_SOURCES)}")
        bound = p if task.source == "task" else n
        what = "rows of the task vector r" if task.source == "task" else "coordinates of q"
        indices = list(task.indices)
        if not indices or len(set(indices)) != len(indices) or min(indices) < 0 or max(indices) >= bound:
            raise InputError(source, f"{f}.indices", f"expected distinct {what} in 0..{bound - 1}, got {indices}")
        for gains in ("K0", "K1"):
            if getattr(task, gains) is not None:
                check_gains(getattr(task, gains), source, f"{f}.{gains}", len(indices), "index")
        if task.target is not None:
            require_finite(task.target, source, f"{f}.target", size=len(indices))


def _validate_simulator(scenario: Scenario, src: str) -> None:
    """simulator_config, and the step counts it implies with duration and log_period."""
    cfg = scenario.simulator_config
    _one_of(cfg.integration_scheme, GetIntegrationSchemes(), src, "simulator_config.integration_scheme",
            "integration scheme")
    require_finite(cfg.accuracy, src, "simulator_config.accuracy", positive=True)
    require_finite(cfg.max_step_size, src, "simulator_config.max_step_size", positive=True)
    require_finite(cfg.start_time, src, "simulator_config.start_time")
    if not cfg.start_time < scenario.duration:
        raise ScenarioError(src, "simulator_config.start_time", f"is {cfg.start_time:g} s; expected less than "
                            f"duration = {scenario.duration:g} s (the run's end time)")
    require_finite(cfg.target_realtime_rate, src, "simulator_config.target_realtime_rate", nonnegative=True,
                   hint=" (0 runs as fast as possible)")
    span = scenario.duration - cfg.start_time
    if span / cfg.max_step_size > MAX_STEPS:
        # Blame what makes the span long: a start_time far before 0 is not the duration's fault.
        if span / 0.1 <= MAX_STEPS:
            field, value = "simulator_config.max_step_size", f"{cfg.max_step_size:g} s"
        elif scenario.duration >= -cfg.start_time:
            field, value = "duration", f"{scenario.duration:g} s"
        else:
            field, value = "simulator_config.start_time", f"{cfg.start_time:g} s"
        raise ScenarioError(src, field, f"is {value}, so the run needs at least {span / cfg.max_step_size:.3g} "
                            f"steps ((duration - start_time) / max_step_size); expected at most {MAX_STEPS:.0e} "
                            "steps (a shorter duration, a start_time nearer 0 or a larger max_step_size)")
    if scenario.log_period > 0 and span / scenario.log_period > MAX_STEPS:
        raise ScenarioError(src, "log_period", f"is {scenario.log_period:g} s, {span / scenario.log_period:.3g} "
                            f"samples over the run; expected at most {MAX_STEPS:.0e} samples (a larger log_period)")
    if scenario.min_step_size > cfg.max_step_size:
        raise ScenarioError(src, "min_step_size", f"is {scenario.min_step_size:g} s; expected at most "
                            f"simulator_config.max_step_size = {cfg.max_step_size:g} s (or 0 to disable it)")


def _validate_mismatch(scenario: Scenario, src: str, nominal) -> None:
    """model_mismatch: sizes (one per link / DH row, or a single value), positive scales,
    an explicit robot with the same joints and base, and a valid perturbed description."""
    mm = scenario.model_mismatch
    if all(getattr(mm, f) is None for f in mm.FIELDS):   # given fields are checked even if they change nothing
        return
    base = nominal
    if mm.robot is not None:
        base = _robot_description(mm.robot, src, "model_mismatch.robot")
        ours = nominal.position_joints
        theirs = base.position_joints
        if theirs != ours or base.base.kind != nominal.base.kind:
            raise ScenarioError(src, "model_mismatch.robot", f"{mm.robot!r} has joints {theirs} and base "
                                f"{base.base.kind!r}; expected the controller's robot's joints {ours} and base "
                                f"{nominal.base.kind!r} (only its parameters may differ)")
    if base.robot_file is not None:   # its links live in its own file, not in description.links
        for field in ("mass_scale", "inertia_scale", "center_of_mass_offset", "length_scale"):
            if getattr(mm, field) is not None:
                raise ScenarioError(src, f"model_mismatch.{field}", "scales a DH description's links and rows; "
                                    "a robot_file robot has none (they are in its URDF/SDFormat file); expected "
                                    "model_mismatch.robot: a description of the perturbed robot (e.g. one whose "
                                    "robot_file is an edited copy of the file)")
    L, n = len(base.links), len(base.joints)
    links_hint = f" (one per link, {L}: {[link.joint for link in base.links]}, or a single value)"
    for field, count, hint in (("mass_scale", L, links_hint), ("inertia_scale", L, links_hint),
                               ("length_scale", n, f" (one per DH row, {n}, or a single value; scales a and d)")):
        value = getattr(mm, field)
        if value is not None:
            size = len(value) if len(value) in (1, count) else count
            require_finite(value, src, f"model_mismatch.{field}", size=size, positive=True, hint=hint)
    if mm.center_of_mass_offset is not None:
        offsets = mm.center_of_mass_offset
        if len(offsets) not in (1, L):
            raise ScenarioError(src, "model_mismatch.center_of_mass_offset", f"has {len(offsets)} entries; "
                                f"expected one [dx, dy, dz] (m) per link, {L}: {[k.joint for k in base.links]}, "
                                "or a single one for all")
        for i, offset in enumerate(per_item(offsets, L)):
            require_finite(offset, src, f"model_mismatch.center_of_mass_offset[{i}]", size=3,
                           hint=" ([dx, dy, dz] in metres, in the link's DH frame)")
    try:
        validate(perturbed_description(nominal, mm, load=lambda _: base))
    except InputError as e:   # validate's checks raise plain InputErrors
        raise ScenarioError(src, "model_mismatch", f"gives an invalid plant robot: {e.field}: {e.problem}") from None


def _validate_contact(scenario: Scenario, src: str, description) -> None:
    """contact: checked always (a file may set it before choosing the formulation); formulation
    contact needs a differential drive whose wheels the robot file sizes."""
    c = scenario.contact
    if not 0 < c.time_step <= MAX_CONTACT_TIME_STEP:
        require_finite(c.time_step, src, "contact.time_step", positive=True)
        raise ScenarioError(src, "contact.time_step", f"is {c.time_step:g} s; expected at most "
                            f"{MAX_CONTACT_TIME_STEP:g} s (the controller is sampled at this period)")
    for field in ("static", "dynamic"):
        if getattr(c.friction, field) is not None:
            require_finite(getattr(c.friction, field), src, f"contact.friction.{field}", nonnegative=True,
                           hint=" (a Coulomb friction coefficient)")
    if c.friction.dynamic is not None and c.friction.dynamic > c.friction.static:
        raise ScenarioError(src, "contact.friction.dynamic", f"is {c.friction.dynamic:g}, more than "
                            f"contact.friction.static = {c.friction.static:g}; expected dynamic ≤ static")
    _one_of(c.wheel_contact, WHEEL_CONTACTS, src, "contact.wheel_contact", "wheel contact")
    for field, unit in (("wheel_mass", "kg"), ("wheel_width", "m"), ("wheel_stall_torque", "N·m"),
                        ("wheel_no_load_speed", "rad/s"), ("wheel_stiffness", "N/m"), ("hydroelastic_modulus", "Pa")):
        require_finite(getattr(c, field), src, f"contact.{field}", positive=True, hint=f" ({unit})")
    if scenario.formulation != "contact":
        return
    span = scenario.duration - scenario.simulator_config.start_time
    if span / c.time_step > MAX_STEPS:
        raise ScenarioError(src, "contact.time_step", f"is {c.time_step:g} s, {span / c.time_step:.3g} steps over "
                            f"the run; expected at most {MAX_STEPS:.0e} steps (a larger time_step or a shorter "
                            "duration)")
    base = description.base
    if base.kind != "differential_drive" or not (base.wheel_radius and base.axle_track):
        what = (f"base kind {base.kind!r}" if base.kind != "differential_drive"
                else "a differential drive without base.wheel_radius and base.axle_track")
        raise ScenarioError(src, "formulation", f"contact needs a differential-drive robot with "
                            f"base.wheel_radius and base.axle_track (its wheels), but {scenario.robot!r} has "
                            f"{what}; expected formulation projection or reduced, or such a robot")


__all__ = ["validate_scenario", "task_size_of", "check_gains", "check_priority_tasks", "MAX_STEPS", "MIN_SEGMENT_DURATION", "MIN_LOG_PERIOD",
           "MAX_CONTACT_TIME_STEP"]

"""Scenarios: what to simulate, as data (Drake's typed YAML, two passes).

A scenario file is loaded into `Scenario`, then `--scenario_text` YAML is
merged on top of it, as drake/examples/hardware_sim does. Bundled scenarios
live in `diagrams/<name>.yaml`.
"""

import copy
import dataclasses
import math
import typing
import warnings
from pathlib import Path

import numpy as np
from pydrake.common.yaml import yaml_load_typed
from pydrake.systems.analysis import GetIntegrationSchemes, SimulatorConfig

from drake_mm.contact_plant import WHEEL_CONTACTS, ContactConfig
from drake_mm.controllers import NULL_SPACE_OBJECTIVES, ControllerConfig
from drake_mm.mismatch import ModelMismatch, per_item
from drake_mm.description_cache import cached_description
from drake_mm.resources import diagrams_dir, resolve_bundled_or_path
from drake_mm.errors import InputError, raising_as
from drake_mm.schema_check import check_structure, read_input_file, read_untyped, require_finite

DIAGRAMS_DIR = diagrams_dir()   # diagrams/ in a checkout, drake_mm.diagrams when installed
FORMULATIONS = ("projection", "reduced", "contact")
REFERENCE_KINDS = ("line", "quintic", "waypoints")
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
# For the goal warning: an average speed a wheeled base plausibly reaches (m/s).
PLAUSIBLE_BASE_SPEED = 2.0


class ScenarioError(InputError):
    """A malformed scenario; the message names file, field and fix."""


class ScenarioWarning(UserWarning):
    """A scenario that is valid but very likely not what was meant (e.g. an unreachable goal)."""


@dataclasses.dataclass
class ReferenceConfig:
    """r_d(t) in task space. The default kind is the paper's line.

    For a 'pose' task each point is (x, y, z, roll, pitch, yaw) (m, rad; Drake's
    R = Rz(yaw) Ry(pitch) Rx(roll)), and lines and quintics interpolate these six
    numbers, i.e. the orientation moves along the RPY straight line, not the
    SO(3) geodesic; give goal angles close to the start's (no 2π jumps) for the
    short way round. The controller's orientation error is nevertheless exact
    for any rotation: log(R_d R_eᵀ), its norm the rotation angle.
    """
    kind: str = "line"          # line | quintic | waypoints
    start: typing.Optional[typing.List[float]] = None   # default: the initial pose f(q0)
    goal: typing.Optional[typing.List[float]] = None    # line and quintic
    duration: float = 5.0       # s, line and quintic
    start_time: float = 0.0     # s; the reference holds `start` before it
    points: typing.List[typing.List[float]] = dataclasses.field(default_factory=list)  # waypoints after start
    durations: typing.List[float] = dataclasses.field(default_factory=list)            # s, one per segment
    interpolation: str = "line"  # waypoints: line | quintic


def _default_simulator_config() -> SimulatorConfig:
    # The cheapest setting that meets, on the paper example and in both formulations, final
    # task error ≤ 1e-6, max |Aᵀq̇| ≤ 1e-8 at every step end and a peak error within 2e-6
    # of the analytic one (`drake-mm bench` prints the table it comes from; README,
    # Performance): runge_kutta3 at 1e-6, ~1.6k evaluations for the 10 s run.
    return SimulatorConfig(integration_scheme="runge_kutta3", accuracy=1e-6, max_step_size=0.1,
                           use_error_control=True, target_realtime_rate=0.0)


@dataclasses.dataclass
class Scenario:
    """One closed-loop run of a robot tracking a task-space reference."""
    robot: str = "paper_5dof"   # bundled robot name or path (relative to this file)
    initial_positions: typing.Optional[typing.List[float]] = None    # q0, default zeros
    initial_velocities: typing.Optional[typing.List[float]] = None   # η0 (actuator velocities), default zeros
    duration: float = 10.0      # s of simulated time
    reference: ReferenceConfig = dataclasses.field(default_factory=ReferenceConfig)
    controller: ControllerConfig = dataclasses.field(default_factory=ControllerConfig)
    # projection (MultibodyPlant + ConstraintProjection) | reduced (eq. 8) | contact (wheels on a
    # floor with friction, a discrete plant: see `contact`)
    formulation: str = "projection"
    constraint_stabilization: float = 20.0   # γ (1/s) of the projection's drift correction
    # projection formulation: after each step whose drift |Aᵀq̇| exceeds 1e-10, put q̇ back on
    # Aᵀq̇ = 0 (mass-weighted projector), so the residual does not depend on the accuracy.
    velocity_projection: bool = True
    simulator_config: SimulatorConfig = dataclasses.field(default_factory=_default_simulator_config)
    # s between the saved log's samples; 0 saves every integrator step. The run itself is
    # logged per step either way (a positive period resamples afterwards: it never changes
    # the steps, the summary or the numbers at the steps).
    log_period: float = 0.0
    # An error-controlled step below this (s) stops the run as failed instead of
    # grinding on: near a singularity the integrator would otherwise shrink forever.
    min_step_size: float = 1e-8
    # The simulated robot differs from the controller's (drake_mm/mismatch.py); empty: none.
    model_mismatch: ModelMismatch = dataclasses.field(default_factory=ModelMismatch)
    # formulation contact: the floor, the wheels' friction and the discrete plant's step (contact_plant.py).
    contact: ContactConfig = dataclasses.field(default_factory=ContactConfig)
    # Where the scenario came from, for error messages and relative robot paths (not a YAML field).
    source: typing.Optional[str] = dataclasses.field(default=None, metadata={"yaml": False})


def bundled_scenario_names() -> list[str]:
    return sorted(p.stem for p in DIAGRAMS_DIR.glob("*.yaml") if not p.stem.startswith("sweep_"))   # sweep files


def resolve_scenario_path(name_or_path: str | Path) -> Path:
    """A bundled scenario's name ('paper_5dof') or a path to a scenario file."""
    return resolve_bundled_or_path(name_or_path, DIAGRAMS_DIR, bundled_scenario_names, "scenario", ScenarioError)


def _merge(text: str, source: str, defaults: Scenario) -> Scenario:
    data = read_untyped(text, source)
    if data is None:
        return defaults
    check_structure(data, Scenario, source)
    try:
        return yaml_load_typed(schema=Scenario, data=text, defaults=defaults, allow_yaml_with_no_schema=False)
    except Exception as e:   # Drake's loader, e.g. an unknown SimulatorConfig field
        raise ScenarioError(source, "", f"could not be loaded by Drake's YAML loader ({e}); expected a "
                            "scenario like diagrams/paper_5dof.yaml") from None


def target_kind(target: str) -> str:
    """'scenario' or 'robot': what `drake-mm simulate/teleop TARGET` names.

    A bundled name is a scenario if there is one of that name (its q0, gains and
    formulation), else a robot; a file is a robot description if it has a DH table
    (`joints`) or points at a whole-robot file (`robot_file`), else a scenario.

    Raises:
        ScenarioError naming TARGET if it is neither.
    """
    from drake_mm.description import bundled_robot_names
    text = str(target)
    path = Path(text)
    if path.suffix in (".yaml", ".yml") or "/" in text or path.exists():
        if not path.is_file():
            raise ScenarioError(text, "", "file does not exist; expected a scenario or robot description .yaml")
        data = read_untyped(read_input_file(path, "scenario or robot description"), text)
        return "robot" if isinstance(data, dict) and ("joints" in data or "robot_file" in data) else "scenario"
    if text in bundled_scenario_names():
        return "scenario"
    if text in bundled_robot_names():
        return "robot"
    raise ScenarioError(text, "", f"is neither a file nor a bundled scenario {bundled_scenario_names()} or robot "
                        f"{bundled_robot_names()}; expected one of them or a path")


def load_scenario(name_or_path: str | Path | None = None, scenario_text: str = "") -> Scenario:
    """Loads a scenario file (or the defaults), then merges `scenario_text` on top.

    Each pass is validated against its robot, so an error names the part that
    introduced it: the file, or "--scenario_text". A goal that looks out of reach
    is a ScenarioWarning (once, after both passes), not an error.

    Raises:
        ScenarioError (or DescriptionError for its robot) naming the file and the field.
    """
    scenario = Scenario()
    warn_source = None   # the pass that last set what the reach warning looks at
    with raising_as(ScenarioError):
        if name_or_path is not None:
            path = resolve_scenario_path(name_or_path)
            scenario = _merge(read_input_file(path, "scenario .yaml"), str(path), scenario)
            scenario.source = warn_source = str(path)
            _resolve_robot_relative_to(scenario, path)
            validate_scenario(scenario)
        if scenario_text:
            file_source = scenario.source
            scenario = _merge(scenario_text, "--scenario_text", scenario)
            scenario.source = "--scenario_text"
            validate_scenario(scenario)
            data = read_untyped(scenario_text, "--scenario_text")
            if warn_source is None or (isinstance(data, dict) and set(data) & _REACH_FIELDS):
                warn_source = "--scenario_text"
            scenario.source = file_source
        warn_if_goal_looks_unreachable(scenario, warn_source)
    return scenario


# The fields warn_if_goal_looks_unreachable reads.
_REACH_FIELDS = {"robot", "initial_positions", "reference"}


def _resolve_robot_relative_to(scenario: Scenario, path: Path) -> None:
    """A robot path in a scenario file is relative to that file, as a user would expect."""
    for holder in (scenario, scenario.model_mismatch):
        robot = holder.robot
        if robot is None:
            continue
        if ("/" in robot or robot.endswith((".yaml", ".yml"))) and not Path(robot).is_absolute():
            candidate = path.parent / robot
            if candidate.is_file():
                holder.robot = str(candidate)


def task_size_of(description) -> int:
    """p, the number of task coordinates: 6 for a 'pose' task (x, y, z, roll, pitch, yaw), else 3."""
    return 6 if description.task.kind == "pose" else 3


def validate_scenario(scenario: Scenario) -> None:
    """Checks types, sizes against the robot (n positions, m = n − k actuators, p task
    coordinates: 3, or 6 for a 'pose' task), finiteness and ranges. (load_scenario also warns about unreachable goals.)"""
    from drake_mm.constraints import make_base_constraint
    from drake_mm.description import DescriptionError, resolve_robot_path

    try:
        resolve_robot_path(scenario.robot)
        description = cached_description(scenario.robot)
    except DescriptionError as e:
        if e.field:   # a problem inside the file names that file and its field
            raise
        raise ScenarioError(scenario.source or "<scenario>", "robot", f"{scenario.robot!r} {e.problem}") from None
    n = description.num_positions
    m = make_base_constraint(description).num_actuators
    p = task_size_of(description)
    with raising_as(ScenarioError):
        _validate(scenario, n, m, p)
        _validate_mismatch(scenario, description)
        _validate_contact(scenario, description)


def _validate_contact(scenario: Scenario, description) -> None:
    """contact: checked always (a file may set it before choosing the formulation); formulation
    contact needs a differential drive whose wheels the robot file sizes."""
    src, c = scenario.source or "<scenario>", scenario.contact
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
    if c.wheel_contact not in WHEEL_CONTACTS:
        raise ScenarioError(src, "contact.wheel_contact", f"unknown wheel contact {c.wheel_contact!r}; "
                            f"expected one of {list(WHEEL_CONTACTS)}")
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


def _validate_mismatch(scenario: Scenario, nominal) -> None:
    """model_mismatch: sizes (one per link / DH row, or a single value), positive scales,
    an explicit robot with the same joints and base, and a valid perturbed description."""
    from drake_mm.description import DescriptionError, resolve_robot_path, validate
    from drake_mm.mismatch import perturbed_description

    mm = scenario.model_mismatch
    if all(getattr(mm, f) is None for f in mm.FIELDS):   # given fields are checked even if they change nothing
        return
    src = scenario.source or "<scenario>"
    base = nominal
    if mm.robot is not None:
        try:
            resolve_robot_path(mm.robot)
            base = cached_description(mm.robot)
        except DescriptionError as e:
            raise ScenarioError(src, "model_mismatch.robot", f"{mm.robot!r}: {e}") from None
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
    for field in ("mass_scale", "inertia_scale"):
        value = getattr(mm, field)
        if value is not None:
            require_finite(value, src, f"model_mismatch.{field}", size=len(value) if len(value) in (1, L) else L,
                           positive=True, hint=links_hint)
    if mm.length_scale is not None:
        value = mm.length_scale
        require_finite(value, src, "model_mismatch.length_scale", size=len(value) if len(value) in (1, n) else n,
                       positive=True, hint=f" (one per DH row, {n}, or a single value; scales a and d)")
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


def _validate_priority(tasks, src, n: int, p: int) -> None:
    """controller.priority: named levels over rows of r (source task) or coordinates of q."""
    from drake_mm.controllers import TASK_SOURCES

    names = set()
    for i, task in enumerate(tasks):
        f = f"controller.priority[{i}]"
        if not task.name or task.name in names:
            raise ScenarioError(src, f"{f}.name", f"expected a unique, non-empty name, got {task.name!r}")
        names.add(task.name)
        if task.source not in TASK_SOURCES:
            raise ScenarioError(src, f"{f}.source", f"unknown source {task.source!r}; expected one of "
                                f"{list(TASK_SOURCES)}")
        bound = p if task.source == "task" else n
        what = "rows of the task vector r" if task.source == "task" else "coordinates of q"
        if (not task.indices or len(set(task.indices)) != len(task.indices)
                or min(task.indices) < 0 or max(task.indices) >= bound):
            raise ScenarioError(src, f"{f}.indices", f"expected distinct {what} in 0..{bound - 1}, "
                                f"got {task.indices}")
        k = len(task.indices)
        for gains in ("K0", "K1"):
            if getattr(task, gains) is not None:
                require_finite(getattr(task, gains), src, f"{f}.{gains}", size=k, positive=True)
        if task.target is not None:
            require_finite(task.target, src, f"{f}.target", size=k)


def _validate(scenario: Scenario, n: int, m: int, p: int) -> None:
    src = scenario.source or "<scenario>"

    def err(field, problem):
        return ScenarioError(src, field, problem)

    def one_of(value, choices, field, what):
        if value not in choices:
            raise err(field, f"unknown {what} {value!r}; expected one of {list(choices)}")

    one_of(scenario.formulation, FORMULATIONS, "formulation", "formulation")
    for field, size, what in (("initial_positions", n, "q0, one per DH row"),
                              ("initial_velocities", m, "η0, one per actuator (n − k)")):
        value = getattr(scenario, field)
        if value is not None:
            require_finite(value, src, field, size=size, hint=f" ({what})")
    require_finite(scenario.duration, src, "duration", positive=True, hint=" (the end time of the run, s)")
    require_finite(scenario.log_period, src, "log_period", nonnegative=True)
    if 0 < scenario.log_period < MIN_LOG_PERIOD:
        raise err("log_period", f"is {scenario.log_period:g} s; expected 0 (log every step) or at least "
                  f"{MIN_LOG_PERIOD:g} s")
    require_finite(scenario.min_step_size, src, "min_step_size", nonnegative=True, hint=" (0 disables it)")
    require_finite(scenario.constraint_stabilization, src, "constraint_stabilization", nonnegative=True,
                   hint=" (γ in 1/s; 0 disables the drift correction)")

    ref = scenario.reference
    one_of(ref.kind, REFERENCE_KINDS, "reference.kind", "reference")
    if ref.start is not None:
        require_finite(ref.start, src, "reference.start", size=p, hint=" (task coordinates)")
    require_finite(ref.start_time, src, "reference.start_time", nonnegative=True)
    if ref.kind in ("line", "quintic"):
        if ref.goal is None:
            raise err("reference.goal", f"missing; expected {p} task coordinates")
        require_finite(ref.goal, src, "reference.goal", size=p, hint=" (task coordinates)")
        require_finite(ref.duration, src, "reference.duration", positive=True)
        durations, field = [ref.duration], "reference.duration"
    else:
        if not ref.points:
            raise err("reference.points", "missing; expected a list of waypoints after the start")
        for i, point in enumerate(ref.points):
            require_finite(point, src, f"reference.points[{i}]", size=p, hint=" (task coordinates)")
        require_finite(ref.durations, src, "reference.durations", size=len(ref.points), positive=True,
                       hint=" (one per segment, as many as points)")
        one_of(ref.interpolation, ("line", "quintic"), "reference.interpolation", "interpolation")
        durations, field = ref.durations, "reference.durations"
    # The trajectory's breaks: Drake needs them increasing and apart; a quintic divides by T^5.
    breaks = ref.start_time + np.concatenate([[0.0], np.cumsum(durations)])
    for i, gap in enumerate(np.diff(breaks)):
        name = field if field == "reference.duration" else f"{field}[{i}]"
        if not (math.isfinite(breaks[i + 1]) and gap >= MIN_SEGMENT_DURATION):
            raise err(name, f"is {durations[i]:g} s, which after reference.start_time = {ref.start_time:g} s "
                      f"leaves a segment of {gap:g} s; expected segments of at least {MIN_SEGMENT_DURATION:g} s "
                      "ending at a finite time")

    c = scenario.controller
    hurwitz = (" (ë + K1 ė + K0 e = 0 is stable iff s² + K1_i s + K0_i is Hurwitz for every i, which for "
               "diagonal gains is exactly K0_i > 0 and K1_i > 0)")
    for name, gains in (("K0", c.K0), ("K1", c.K1)):
        require_finite(gains, src, f"controller.{name}", size=p, hint=" (one per task coordinate)")
        require_finite(gains, src, f"controller.{name}", positive=True, hint=hurwitz)
    require_finite(c.damped_least_squares.threshold, src, "controller.damped_least_squares.threshold",
                   nonnegative=True, hint=" (0 disables the damping)")
    require_finite(c.damped_least_squares.max_damping, src, "controller.damped_least_squares.max_damping",
                   nonnegative=True)
    ns = c.null_space
    one_of(ns.objective, NULL_SPACE_OBJECTIVES, "controller.null_space.objective", "objective")
    require_finite(ns.gain, src, "controller.null_space.gain", nonnegative=True)
    require_finite(ns.damping, src, "controller.null_space.damping", nonnegative=True)
    if ns.preferred_arm_positions is not None:
        require_finite(ns.preferred_arm_positions, src, "controller.null_space.preferred_arm_positions",
                       size=n - 3, hint=" (the arm joints q[3:], n − 3)")
    _validate_priority(c.priority, src, n, p)

    cfg = scenario.simulator_config
    schemes = GetIntegrationSchemes()
    one_of(cfg.integration_scheme, schemes, "simulator_config.integration_scheme", "integration scheme")
    require_finite(cfg.accuracy, src, "simulator_config.accuracy", positive=True)
    require_finite(cfg.max_step_size, src, "simulator_config.max_step_size", positive=True)
    require_finite(cfg.start_time, src, "simulator_config.start_time")
    if not cfg.start_time < scenario.duration:
        raise err("simulator_config.start_time", f"is {cfg.start_time:g} s; expected less than duration = "
                  f"{scenario.duration:g} s (the run's end time)")
    require_finite(cfg.target_realtime_rate, src, "simulator_config.target_realtime_rate", nonnegative=True,
                   hint=" (0 runs as fast as possible)")
    span = scenario.duration - cfg.start_time
    if span / cfg.max_step_size > MAX_STEPS:
        field, value = (("duration", f"{scenario.duration:g} s") if span / 0.1 > MAX_STEPS
                        else ("simulator_config.max_step_size", f"{cfg.max_step_size:g} s"))
        raise err(field, f"is {value}, so the run needs at least {span / cfg.max_step_size:.3g} steps "
                  f"(duration / max_step_size); expected at most {MAX_STEPS:.0e} steps (a shorter duration or "
                  "a larger max_step_size)")
    if scenario.log_period > 0 and span / scenario.log_period > MAX_STEPS:
        raise err("log_period", f"is {scenario.log_period:g} s, {span / scenario.log_period:.3g} samples over "
                  f"the run; expected at most {MAX_STEPS:.0e} samples (a larger log_period)")
    if scenario.min_step_size > cfg.max_step_size:
        raise err("min_step_size", f"is {scenario.min_step_size:g} s; expected at most "
                  f"simulator_config.max_step_size = {cfg.max_step_size:g} s (or 0 to disable it)")


def warn_if_goal_looks_unreachable(scenario: Scenario, source: str | None = None) -> None:
    """Warns (ScenarioWarning, never fails) about goals the robot very likely cannot track.

    A mobile manipulator's workspace is unbounded in x-y (the base drives), so
    the checks are about time and height, with generous bounds:
    - x-y: the end effector moves at most (base travel) + (arm swing); we warn
      when the goal is farther from the start than PLAUSIBLE_BASE_SPEED (2 m/s,
      a fast indoor base) times the segment's duration plus twice the arm's reach.
    - z, for a 'position' or 'pose' task with only revolute arm joints: the base keeps
      frame {3} at a fixed height, and the arm cannot reach farther than the sum
      of its |a_i| + |d_i| and the end-effector offset from it.
    The start is reference.start, or the pose f(q0) the run starts from.
    `source` names the file (or --scenario_text) in the message.
    """
    from drake_mm.model import Robot

    ref = scenario.reference
    src = source or scenario.source or "<scenario>"
    description = cached_description(scenario.robot)
    robot = Robot(description)
    q0 = np.zeros(robot.num_positions) if scenario.initial_positions is None else np.asarray(
        scenario.initial_positions, float)
    start = robot.task_pose(q0) if ref.start is None else np.asarray(ref.start, float)
    arm = description.joints[3:]
    reach = sum(abs(j.a) + abs(j.d) for j in arm) + float(np.linalg.norm(description.task.end_effector_offset[:3]))
    if description.arm_model is not None:   # the file's joint offsets and the mount (an upper bound)
        reach += description.arm_model.reach
    if ref.kind == "waypoints":
        targets = [(f"reference.points[{i}]", np.asarray(p, float), T, f"reference.durations[{i}]")
                   for i, (p, T) in enumerate(zip(ref.points, ref.durations))]
    else:
        targets = [("reference.goal", np.asarray(ref.goal, float), ref.duration, "reference.duration")]
    base_height = None
    if description.task.kind in ("position", "pose") and all(
            t == "revolute" for _, t in description.position_joints[3:]):
        X_W3 = robot.handles.base_body.EvalPoseInWorld(robot.plant.CreateDefaultContext())
        base_height = float(X_W3.translation()[2])
    previous = start
    for field, target, T, duration_field in targets:
        distance = float(np.linalg.norm(target[:2] - previous[:2]))
        limit = PLAUSIBLE_BASE_SPEED * T + 2 * reach
        if distance > limit:
            where = "the start" if previous is start else "the previous waypoint"
            warnings.warn(f"{src}: {field}: is {distance:.3g} m from {where} in x-y, more than a "
                          f"base at {PLAUSIBLE_BASE_SPEED:g} m/s plus the arm's swing covers in {duration_field} "
                          f"= {T:g} s; expected at most {limit:.3g} m, or a longer duration", ScenarioWarning,
                          stacklevel=3)
        if base_height is not None and abs(target[2] - base_height) > reach + 1e-9:
            warnings.warn(f"{src}: {field}: z = {target[2]:g} m is out of the arm's reach; expected z within "
                          f"{base_height:g} ± {reach:.3g} m (the base keeps the arm at a fixed height)",
                          ScenarioWarning, stacklevel=3)
        previous = target


def merge_scenario_text(scenario: Scenario, text: str, source: str = "--scenario_text") -> Scenario:
    """A copy of a loaded scenario with `text` merged on top and validated (as load_scenario's
    second pass, without re-reading the file). Warnings are load_scenario's business."""
    with raising_as(ScenarioError):
        file_source = scenario.source
        merged = _merge(text, source, copy.deepcopy(scenario))
        merged.source = source
        validate_scenario(merged)
        merged.source = file_source
    return merged


def with_overrides(scenario: Scenario, **fields) -> Scenario:
    """A copy with top-level fields replaced; the original is never mutated."""
    return dataclasses.replace(copy.deepcopy(scenario), **fields)


__all__ = ["Scenario", "ReferenceConfig", "ScenarioError", "ScenarioWarning", "load_scenario", "validate_scenario",
           "warn_if_goal_looks_unreachable",
           "with_overrides", "merge_scenario_text"]

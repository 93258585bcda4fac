"""Scenarios: what to simulate, as data (Drake's typed YAML, two passes).

A scenario file is loaded into `Scenario`, then `--scenario_text` YAML is
merged on top of it, as drake/examples/hardware_sim does. Bundled scenarios
live in `diagrams/<name>.yaml`.
"""

import copy
import dataclasses
import typing
from pathlib import Path

from pydrake.common.yaml import yaml_load_typed
from pydrake.systems.analysis import SimulatorConfig

from drake_mm.controllers import NULL_SPACE_OBJECTIVES, ControllerConfig
from drake_mm.schema_check import InputError, check_structure, raising_as, read_untyped, require_finite

DIAGRAMS_DIR = Path(__file__).resolve().parent.parent / "diagrams"
FORMULATIONS = ("projection", "reduced")
REFERENCE_KINDS = ("line", "quintic", "waypoints")


class ScenarioError(InputError):
    """A malformed scenario; the message names file, field and fix."""


@dataclasses.dataclass
class ReferenceConfig:
    """r_d(t) in task space. The default kind is the paper's line."""
    kind: str = "line"          # line | quintic | waypoints
    start: typing.Optional[typing.List[float]] = None   # default: the initial pose f(q0)
    goal: typing.Optional[typing.List[float]] = None    # line and quintic
    duration: float = 5.0       # s, line and quintic
    start_time: float = 0.0     # s; the reference holds `start` before it
    points: typing.List[typing.List[float]] = dataclasses.field(default_factory=list)  # waypoints after start
    durations: typing.List[float] = dataclasses.field(default_factory=list)            # s, one per segment
    interpolation: str = "line"  # waypoints: line | quintic


def _default_simulator_config() -> SimulatorConfig:
    # Measured on the paper example (see README, Performance): runge_kutta5 at 1e-9
    # keeps the projection's max |Aᵀq̇| near 1.5e-9 and the final task error at its
    # physical floor (2e-9) in 3.2k evaluations; runge_kutta3 needs 7k for the same.
    return SimulatorConfig(integration_scheme="runge_kutta5", accuracy=1e-9, max_step_size=0.1,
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
    formulation: str = "projection"   # projection (MultibodyPlant + ConstraintProjection) | reduced (eq. 8)
    constraint_stabilization: float = 20.0   # γ (1/s) of the projection's drift correction
    simulator_config: SimulatorConfig = dataclasses.field(default_factory=_default_simulator_config)
    # s between log samples; 0 logs every integrator step. A positive period also makes
    # the integrator stop at every sample, which costs steps when it is short.
    log_period: float = 0.0
    # An error-controlled step below this (s) stops the run as failed instead of
    # grinding on: near a singularity the integrator would otherwise shrink forever.
    min_step_size: float = 1e-8
    # Where the scenario came from, for error messages and relative robot paths.
    source: typing.Optional[str] = None


def bundled_scenario_names() -> list[str]:
    return sorted(p.stem for p in DIAGRAMS_DIR.glob("*.yaml"))


def resolve_scenario_path(name_or_path: str | Path) -> Path:
    text = str(name_or_path)
    path = Path(text)
    if path.suffix in (".yaml", ".yml") or "/" in text or path.exists():
        if not path.is_file():
            raise ScenarioError(text, "", "file does not exist; give a scenario .yaml or a bundled "
                                f"name {bundled_scenario_names()}")
        return path
    bundled = DIAGRAMS_DIR / f"{text}.yaml"
    if not bundled.is_file():
        raise ScenarioError(text, "", f"is neither a file nor a bundled scenario; expected one of "
                            f"{bundled_scenario_names()} or a path")
    return bundled


def _merge(text: str, source: str, defaults: Scenario) -> Scenario:
    data = read_untyped(text, source)
    if data is None:
        return defaults
    check_structure(data, Scenario, source)
    try:
        return yaml_load_typed(schema=Scenario, data=text, defaults=defaults, allow_yaml_with_no_schema=False)
    except Exception as e:   # Drake's loader, e.g. an unknown SimulatorConfig field
        raise ScenarioError(source, "", f"could not be loaded by Drake's YAML loader: {e}".replace("\n", " ")) from None


def load_scenario(name_or_path: str | Path | None = None, scenario_text: str = "") -> Scenario:
    """Loads a scenario file (or the defaults), then merges `scenario_text` on top.

    Each pass is validated against its robot, so an error names the part that
    introduced it: the file, or "--scenario_text".

    Raises:
        ScenarioError (or DescriptionError for its robot) naming the file and the field.
    """
    scenario = Scenario()
    with raising_as(ScenarioError):
        if name_or_path is not None:
            path = resolve_scenario_path(name_or_path)
            scenario = _merge(path.read_text(), str(path), scenario)
            scenario.source = str(path)
            _resolve_robot_relative_to(scenario, path)
            validate_scenario(scenario)
        if scenario_text:
            file_source = scenario.source
            scenario = _merge(scenario_text, "--scenario_text", scenario)
            scenario.source = "--scenario_text"
            validate_scenario(scenario)
            scenario.source = file_source
    return scenario


def _resolve_robot_relative_to(scenario: Scenario, path: Path) -> None:
    """A robot path in a scenario file is relative to that file, as a user would expect."""
    robot = scenario.robot
    if ("/" in robot or robot.endswith((".yaml", ".yml"))) and not Path(robot).is_absolute():
        candidate = path.parent / robot
        if candidate.is_file():
            scenario.robot = str(candidate)


def validate_scenario(scenario: Scenario) -> None:
    """Checks ranges, and sizes against the robot (n positions, m actuators, p = 3 task coordinates)."""
    from drake_mm.constraints import make_base_constraint
    from drake_mm.description import load_description

    from drake_mm.description import DescriptionError, resolve_robot_path

    try:
        resolve_robot_path(scenario.robot)
    except DescriptionError as e:
        raise ScenarioError(scenario.source or "<scenario>", "robot", f"{scenario.robot!r} {e.problem}") from None
    description = load_description(scenario.robot)
    n = description.num_positions
    m = make_base_constraint(description).num_actuators
    p = 3
    with raising_as(ScenarioError):
        _validate(scenario, n, m, p)


def _validate(scenario: Scenario, n: int, m: int, p: int) -> None:
    src = scenario.source or "<scenario>"

    def err(field, problem):
        return ScenarioError(src, field, problem)

    if scenario.formulation not in FORMULATIONS:
        raise err("formulation", f"unknown formulation {scenario.formulation!r}; expected one of {list(FORMULATIONS)}")
    for field, size in (("initial_positions", n), ("initial_velocities", m)):
        value = getattr(scenario, field)
        if value is not None:
            require_finite(value, src, field, size=size)
    require_finite(scenario.duration, src, "duration", positive=True)
    require_finite(scenario.log_period, src, "log_period", nonnegative=True)
    require_finite(scenario.min_step_size, src, "min_step_size", nonnegative=True)
    require_finite(scenario.constraint_stabilization, src, "constraint_stabilization", nonnegative=True)
    ref = scenario.reference
    if ref.kind not in REFERENCE_KINDS:
        raise err("reference.kind", f"unknown reference {ref.kind!r}; expected one of {list(REFERENCE_KINDS)}")
    if ref.start is not None:
        require_finite(ref.start, src, "reference.start", size=p)
    require_finite(ref.start_time, src, "reference.start_time", nonnegative=True)
    if ref.kind in ("line", "quintic"):
        if ref.goal is None:
            raise err("reference.goal", f"missing; expected {p} task coordinates")
        require_finite(ref.goal, src, "reference.goal", size=p)
        require_finite(ref.duration, src, "reference.duration", positive=True)
    else:
        if not ref.points:
            raise err("reference.points", "missing; expected a list of waypoints")
        for i, point in enumerate(ref.points):
            require_finite(point, src, f"reference.points[{i}]", size=p)
        require_finite(ref.durations, src, "reference.durations", size=len(ref.points), positive=True)
        if ref.interpolation not in ("line", "quintic"):
            raise err("reference.interpolation", "expected 'line' or 'quintic'")
    c = scenario.controller
    require_finite(c.K0, src, "controller.K0", size=p, positive=True)
    require_finite(c.K1, src, "controller.K1", size=p, positive=True)
    require_finite(c.damped_least_squares.threshold, src, "controller.damped_least_squares.threshold",
                   nonnegative=True)
    require_finite(c.damped_least_squares.max_damping, src, "controller.damped_least_squares.max_damping",
                   nonnegative=True)
    ns = c.null_space
    if ns.objective not in NULL_SPACE_OBJECTIVES:
        raise err("controller.null_space.objective", f"unknown objective {ns.objective!r}; expected one of "
                  f"{list(NULL_SPACE_OBJECTIVES)}")
    require_finite(ns.gain, src, "controller.null_space.gain", nonnegative=True)
    require_finite(ns.damping, src, "controller.null_space.damping", nonnegative=True)
    if ns.preferred_arm_positions is not None:
        require_finite(ns.preferred_arm_positions, src, "controller.null_space.preferred_arm_positions",
                       size=n - 3)
    cfg = scenario.simulator_config
    require_finite(cfg.accuracy, src, "simulator_config.accuracy", positive=True)
    require_finite(cfg.max_step_size, src, "simulator_config.max_step_size", positive=True)


def with_overrides(scenario: Scenario, **fields) -> Scenario:
    """A copy with top-level fields replaced; the original is never mutated."""
    return dataclasses.replace(copy.deepcopy(scenario), **fields)


__all__ = ["Scenario", "ReferenceConfig", "ScenarioError", "load_scenario", "validate_scenario",
           "with_overrides"]

"""The scenario's data: what to simulate, as dataclasses Drake's typed YAML loader fills.

Each field is commented where it is declared; `scenario.load_scenario` reads a file into
a `Scenario` and merges `--scenario_text` on top, `scenario.validation` checks the result. The
controllers', contact plant's and model mismatch's settings are data modules of their own beside it.
"""

import copy
import dataclasses
import typing

from pydrake.systems.analysis import SimulatorConfig

from drake_mm.io.errors import InputError
from drake_mm.scenario.contact_config import ContactConfig
from drake_mm.scenario.controller_config import ControllerConfig
from drake_mm.scenario.mismatch_config import ModelMismatch

FORMULATIONS = ("projection", "reduced", "contact")
REFERENCE_KINDS = ("line", "quintic", "waypoints")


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


# (integration_scheme, accuracy) each formulation gets unless the scenario sets either: the
# cheapest setting in the accuracy-vs-cost table `drake-mm bench` prints (README, Performance)
# that meets, on the paper example and with a factor 1.5 to spare, final task error ≤ 1e-6 and
# a peak error within 2e-6 of the analytic one, and for the projection a step-end |Aᵀq̇| ≤ 1e-7
# m/s (also on 6–7-DOF arms on a differential drive) and ∫|Aᵀq̇|dt ≤ 1e-6 m over the paper run.
# Cost: the evaluations, plus one per step where the log is evaluated after the run (sim/log.py).
# projection: runge_kutta3 @ 1e-6 (1596 evaluations; @ 2e-6 puma560_diffdrive drifts 1.1e-7 m/s,
#   bogacki_shampine3 drifts 1e-5 on the 6–7-DOF arms at any accuracy tried).
# reduced: bogacki_shampine3 @ 1e-5 (608 evaluations; it holds Aᵀq̇ = 0 exactly, so only the task
#   targets apply); its last stage is at the step's end, so the run's monitor reads that cache
#   (runge_kutta3 @ 1e-4, 444 + 146, is as cheap but its peak error is 1.8e-6 off).
# contact: a discrete plant; the integrator takes no steps.
FORMULATION_INTEGRATORS = {"projection": ("runge_kutta3", 1e-6), "reduced": ("bogacki_shampine3", 1e-5),
                           "contact": ("runge_kutta3", 1e-6)}


def _default_simulator_config() -> SimulatorConfig:
    scheme, accuracy = FORMULATION_INTEGRATORS["projection"]   # the default formulation's
    return SimulatorConfig(integration_scheme=scheme, accuracy=accuracy, max_step_size=0.1,
                           use_error_control=True, target_realtime_rate=0.0)


def integrator_for_formulation(before: "Scenario", after: "Scenario", sets_integrator: bool) -> "Scenario":
    """`after` (a scenario merged over `before`) with its formulation's integrator when neither
    scenario chose one: `before`'s (scheme, accuracy) is its formulation's default and the pass
    that made `after` sets neither (`sets_integrator` False). A new Scenario or `after` itself."""
    config = before.simulator_config
    defaulted = (config.integration_scheme, config.accuracy) == FORMULATION_INTEGRATORS.get(before.formulation)
    if sets_integrator or not defaulted or after.formulation not in FORMULATION_INTEGRATORS:
        return after
    scheme, accuracy = FORMULATION_INTEGRATORS[after.formulation]
    config = after.simulator_config
    if (config.integration_scheme, config.accuracy) == (scheme, accuracy):
        return after
    config = copy.deepcopy(config)   # a Drake struct (not a dataclass): set on a copy
    config.integration_scheme, config.accuracy = scheme, accuracy
    return dataclasses.replace(after, simulator_config=config)


@dataclasses.dataclass
class Scenario:
    """One closed-loop run of a robot tracking a task-space reference."""
    robot: str = "paper_5dof"   # bundled robot name or path (relative to this file)
    initial_positions: typing.Optional[typing.List[float]] = None    # q0, default zeros
    initial_velocities: typing.Optional[typing.List[float]] = None   # η0 (actuator velocities), default zeros
    # [lower, upper] per coordinate of q (m, rad; -.inf/.inf for an open side) in place of the robot's
    # own limits for this run (a tighter joint, a sweep over tightness); default: the robot's.
    position_limits: typing.Optional[typing.List[typing.List[float]]] = None
    duration: float = 10.0      # s of simulated time
    reference: ReferenceConfig = dataclasses.field(default_factory=ReferenceConfig)
    controller: ControllerConfig = dataclasses.field(default_factory=ControllerConfig)
    # projection (MultibodyPlant + ConstraintProjection) | reduced (eq. 8) | contact (wheels on a
    # floor with friction, a discrete plant: see `contact`)
    formulation: str = "projection"
    constraint_stabilization: float = 20.0   # γ (1/s) of the projection's drift correction
    # projection formulation: ConstraintProjection's per-step drift correction, which takes q̇ back
    # to Aᵀq̇ = 0 over each step (mass-weighted), so the drift does not accumulate.
    velocity_projection: bool = True
    simulator_config: SimulatorConfig = dataclasses.field(default_factory=_default_simulator_config)
    # s between the saved log's samples; 0 saves every integrator step. The run itself is
    # logged per step either way (a positive period resamples afterwards: it never changes
    # the steps, the summary or the numbers at the steps).
    log_period: float = 0.0
    # An error-controlled step below this (s) stops the run as failed instead of
    # grinding on: near a singularity the integrator would otherwise shrink forever.
    min_step_size: float = 1e-8
    # The simulated robot differs from the controller's (drake_mm/model/mismatch.py); empty: none.
    model_mismatch: ModelMismatch = dataclasses.field(default_factory=ModelMismatch)
    # formulation contact: the floor, the wheels' friction and the discrete plant's step (systems/contact_plant.py).
    contact: ContactConfig = dataclasses.field(default_factory=ContactConfig)
    # Where the scenario came from, for error messages and relative robot paths (not a YAML field).
    source: typing.Optional[str] = dataclasses.field(default=None, metadata={"yaml": False})
    # The pass (file or --scenario_text) that last set what the reach warning reads (robot,
    # initial_positions, reference): the station warns after loading, naming it (not a YAML field).
    reach_source: typing.Optional[str] = dataclasses.field(default=None, metadata={"yaml": False})


__all__ = ["Scenario", "ReferenceConfig", "ScenarioError", "ScenarioWarning", "FORMULATIONS", "REFERENCE_KINDS"]

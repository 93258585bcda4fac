"""The controllers' settings, as data: the RAC's gains and redundancy resolution, a task hierarchy.

systems/controllers.py and systems/priority_controller.py are built from them;
scenario/validation.py checks them against the robot.
"""

import dataclasses
import typing

import numpy as np

from drake_mm.scenario.controller_defaults import DEFAULT_K0, DEFAULT_K1, DEFAULT_NULL_SPACE_DAMPING

NULL_SPACE_OBJECTIVES = ("none", "posture", "manipulability")
CONTROLLER_KINDS = ("rac", "qp")   # the paper's cascade (eq. 9-11); the task-space QP under the limits
DEFAULT_QP_RATE = 500.0           # Hz: the QP runs sampled unless told otherwise
MAX_CONTROL_RATE = 1e5            # Hz: above it a "rate" is a typo (a 10 µs period)
TASK_SOURCES = ("task", "configuration")

# Diagonal gains: one per coordinate, or one number for all of them. `int` is there because
# Drake's typed loader matches a YAML scalar against the Union's types exactly (`K0: 16` is an int).
Gains = typing.Union[typing.List[float], float, int]


def per_coordinate(gains, size: int) -> np.ndarray:
    """`gains` as `size` values: a number is that value for every coordinate, a list is itself.

    Raises:
        ValueError if a list does not have `size` values.
    """
    values = np.asarray(gains, float)
    if values.ndim == 0:
        return np.full(size, float(values))
    if values.shape != (size,):
        raise ValueError(f"expected {size} gains (one per coordinate) or one number, got {values.size}")
    return values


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
    damping: float = DEFAULT_NULL_SPACE_DAMPING   # on η in the null space (1/s); 0 lets null motion drift
    # Arm joints q[3:] the posture objective pulls towards; default: the initial ones.
    preferred_arm_positions: typing.Optional[typing.List[float]] = None


@dataclasses.dataclass
class PriorityTask:
    """One level of the hierarchy.

    source "task": `indices` are rows of the robot's task vector r (errors as the robot's
    task_error, so ψ_e is wrapped). source "configuration": `indices` are coordinates of q;
    `wrap` wraps their errors to [-π, π) (headings, revolute joints); `target` is the
    constant q value held when the task's reference port is not connected.
    """
    name: str = ""
    indices: typing.List[int] = dataclasses.field(default_factory=list)
    source: str = "task"
    K0: typing.Optional[Gains] = None   # one per index or one for all; default DEFAULT_K0 each
    K1: typing.Optional[Gains] = None   # default DEFAULT_K1 each
    wrap: bool = False
    target: typing.Optional[typing.List[float]] = None

    def size(self) -> int:
        return len(self.indices)


@dataclasses.dataclass
class SensorNoiseConfig:
    """Gaussian noise on what a sampled controller sees: standard deviations of q (m, rad) and η (m/s,
    rad/s), one per coordinate or one number for all, drawn from numpy's Generator seeded with `seed`
    (the same seed, the same noise; the plant's true state is not touched)."""
    q: Gains = 0.0
    eta: Gains = 0.0
    seed: int = 0


@dataclasses.dataclass
class ControllerConfig:
    """Gains of ë + K1 ė + K0 e = 0 (eq. 10) as diagonals, and redundancy resolution.

    K0 and K1 are one value per task coordinate (3, or 6 for a 'pose' task) or one number for
    all of them; the default, one number, fits every task size.
    """
    K0: Gains = DEFAULT_K0
    K1: Gains = DEFAULT_K1
    damped_least_squares: DampedLeastSquaresConfig = dataclasses.field(
        default_factory=DampedLeastSquaresConfig)
    null_space: NullSpaceConfig = dataclasses.field(default_factory=NullSpaceConfig)
    # A strict hierarchy of tasks (drake_mm/systems/priority_controller.py), highest first; empty: the RAC above.
    priority: typing.List[PriorityTask] = dataclasses.field(default_factory=list)
    # rac: inverse dynamics (eq. 9) under the RAC (eq. 10-11), torques clipped to the limits; qp: the same
    # task and redundancy resolution as a QP under the torque, velocity and position limits
    # (drake_mm/systems/qp_controller.py).
    kind: str = "rac"
    # Hz: run the controller sampled, its actuation held between samples (zero-order hold); None:
    # continuous for rac, DEFAULT_QP_RATE for qp.
    rate: typing.Optional[float] = None
    # What the sampled controller sees (systems/sensor_model.py; both need a rate): noisy (q, η), and
    # measurements K whole periods old (a number of periods, not seconds: the delay is a whole number of them).
    noise: typing.Optional[SensorNoiseConfig] = None
    delay_periods: float = 0

    def sample_rate(self) -> float | None:
        """The control rate in Hz, None for a continuous controller."""
        return DEFAULT_QP_RATE if self.rate is None and self.kind == "qp" else self.rate

    def imperfect_sensing(self) -> bool:
        """Whether the controller sees anything but the true state now (noise above 0 or a delay)."""
        noise = self.noise
        noisy = noise is not None and (np.any(np.asarray(noise.q, float) != 0)
                                       or np.any(np.asarray(noise.eta, float) != 0))
        return bool(noisy or self.delay_periods != 0)


__all__ = ["CONTROLLER_KINDS", "ControllerConfig", "DEFAULT_QP_RATE", "DampedLeastSquaresConfig", "Gains",
           "MAX_CONTROL_RATE", "NULL_SPACE_OBJECTIVES", "NullSpaceConfig", "PriorityTask", "SensorNoiseConfig",
           "TASK_SOURCES", "per_coordinate"]

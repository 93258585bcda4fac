"""formulation: contact's settings, as data: the floor's friction, the wheels and the discrete plant's step.

systems/contact_plant.py builds the plant from them; scenario/validation.py checks them.
"""

import dataclasses
import typing

WHEEL_CONTACTS = ("point", "hydroelastic")


@dataclasses.dataclass
class FrictionConfig:
    """Coulomb friction of the drive wheels on the floor (both surfaces get these values, so
    Drake's combination 2 μ₁μ₂/(μ₁ + μ₂) gives them back)."""
    static: float = 1.0
    dynamic: typing.Optional[float] = None   # default: the static coefficient; at most it


@dataclasses.dataclass
class ContactConfig:
    """formulation: contact (the other formulations ignore it)."""
    # s, the discrete plant's step: also the controller's sample period (its τ is held over a
    # step). At 1 ms the paper example's lateral slip is 8e-5 m/s (it scales with the step) and
    # its 10 s run costs ~5 s of CPU (README, Wheels on a real floor; tests/test_contact.py).
    time_step: float = 1e-3
    friction: FrictionConfig = dataclasses.field(default_factory=FrictionConfig)
    wheel_contact: str = "point"     # point (a sphere of the wheel's radius) | hydroelastic (a compliant cylinder)
    wheel_mass: float = 0.1          # kg per drive wheel (a solid disc): the robot file models none
    wheel_width: float = 0.04        # m, the hydroelastic cylinder's length and the disc's inertia
    # Each wheel motor's torque-speed envelope (contact_plant.motor_envelope): a Pioneer 3-DX class
    # drive; the paper example needs < 1 N·m at < 5 rad/s, far inside it.
    wheel_stall_torque: float = 5.0     # N·m
    wheel_no_load_speed: float = 25.0   # rad/s (2.4 m/s with the paper robot's 97.5 mm wheels)
    wheel_stiffness: float = 1e6     # N/m, point contact of a wheel (~0.05 mm under the paper base's weight)
    hydroelastic_modulus: float = 1e8   # Pa, of the compliant wheel (hydroelastic only; a hard tyre)


__all__ = ["ContactConfig", "FrictionConfig", "WHEEL_CONTACTS"]

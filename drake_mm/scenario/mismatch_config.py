"""The simulated robot's differences from the controller's, as data (model/mismatch.py applies them).

The controller keeps the nominal description; the simulated plant gets a perturbed one: an
explicit description (`robot`), and/or relative changes of the nominal (or explicit) one,
each per link (description.links order) or per DH row, or one value for all (see
drake_mm/model/mismatch.py for what each scales).
"""

import dataclasses
import typing


@dataclasses.dataclass
class ModelMismatch:
    """What the simulated robot differs in from the controller's (all optional)."""
    robot: typing.Optional[str] = None          # explicit description (name or path) for the plant
    mass_scale: typing.Optional[typing.List[float]] = None
    inertia_scale: typing.Optional[typing.List[float]] = None
    center_of_mass_offset: typing.Optional[typing.List[typing.List[float]]] = None   # m
    length_scale: typing.Optional[typing.List[float]] = None

    FIELDS: typing.ClassVar[tuple] = ("robot", "mass_scale", "inertia_scale", "center_of_mass_offset",
                                      "length_scale")

    @property
    def active(self) -> bool:
        """Whether the plant's robot differs: a field that is given and changes something
        (a scale of 1.0 or an offset of zero everywhere leaves the robot as it is)."""
        return bool(self.perturbed_fields())

    def perturbed_fields(self) -> list[str]:
        """The fields that change the robot (an explicit `robot` always counts)."""
        identity = {"mass_scale": 1.0, "inertia_scale": 1.0, "length_scale": 1.0}
        changed = []
        for f in self.FIELDS:
            value = getattr(self, f)
            if value is None:
                continue
            if f in identity and all(float(x) == identity[f] for x in value):
                continue
            if f == "center_of_mass_offset" and all(float(x) == 0.0 for offset in value for x in offset):
                continue
            changed.append(f)
        return changed


__all__ = ["ModelMismatch"]

"""load_description: a robot description file to a checked RobotDescription in SI units.

The file is read with the input guards (drake_mm/io/yaml_input.py), checked against the
schema with field paths and loaded by Drake's typed loader (io/typed_yaml.load_typed),
its values checked (description/checks), and the files it names parsed by Drake: a
whole-robot file expanded into base rows and an arm (robot_file), an arm file's joints
and meshes (model/arm_check), and every joint's moved inertia (plant_builder). Those
last steps build scratch plants, which is why loading sits in the plant layer while
the checks of the file's own fields sit below it.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

from drake_mm.model.arm_check import complete_arm_model
from drake_mm.description.checks import check_actuators, check_fields
from drake_mm.description.paths import resolve_robot_path
from drake_mm.description.types import Actuators, ArmFileNote, DescriptionError, RobotDescription
from drake_mm.description.values import to_si
from drake_mm.io.errors import raising_as
from drake_mm.model.plant_builder import check_moving_inertias
from drake_mm.model.robot_file import expand_robot_file
from drake_mm.io.typed_yaml import load_typed
from drake_mm.io.yaml_input import read_input_file


def load_description(name_or_path: str | Path | None = None, *, text: str | None = None,
                     source: str | None = None) -> RobotDescription:
    """Loads, validates and converts a description to SI units (m, rad).

    Args:
        name_or_path: a bundled robot name or a path to a YAML file.
        text: YAML text instead of a file (then `source` names it in errors).

    Raises:
        DescriptionError naming the file and field of the first problem found.
    """
    if text is None:
        path = resolve_robot_path(name_or_path)
        source = str(path)
        with raising_as(DescriptionError):
            text = read_input_file(path, "robot description .yaml")
    source = source or "<robot description>"
    raw = load_typed(RobotDescription, text, source, DescriptionError,
                     "a robot description like models/paper_5dof.yaml")
    raw.source = source
    with raising_as(DescriptionError):   # require_finite's checks raise plain InputErrors
        if raw.robot_file is not None:
            raw = expand_robot_file(raw)
        check_fields(raw)
        if raw.arm_model is not None:
            complete_arm_model(raw)
        check_actuators(raw)
        raw.actuators = actuator_limits_with_files(raw)
        si = to_si(raw)
        check_moving_inertias(si)   # builds a plant: after the cheap checks
    return si


_OVERRIDDEN: set = set()   # (description, arm file) pairs whose override note was given: once per process


def arm_actuator_index(d: RobotDescription) -> dict:
    """{arm file joint name: its rate's index in η}.

    Every base kind's η ends with the rates of the coordinates after its own, in q's order
    (model/constraints.py), and the arm file's joints are q's last; with the drive wheels' angles
    in q (differential_drive_wheels) η is the two wheel rates, then the other coordinates after
    the base's three (model/wheel_rolling.py)."""
    names = [name for name, _ in d.arm_model.joints]
    if d.base.kind == "differential_drive_wheels":
        wheels = list(d.robot_file.wheel_joints)
        order = wheels + [n for n in d.position_names[3:] if n not in wheels]
        return {name: order.index(name) for name in names}
    return {name: d.num_actuators - len(names) + k for k, name in enumerate(names)}


def actuator_limits_with_files(d: RobotDescription) -> Actuators:
    """d.actuators with an arm file's velocity and effort limits filled in (arm_model loaded, if any).

    A number in the description's lists stays (it overrides the file's, said once as an
    ArmFileNote; .inf: no limit); an absent list or a null entry takes the file's limit, else inf;
    the base's entries (v, φ̇ or ẋ, ẏ, φ̇) have none in any file. A list with no finite entry is
    None: no limit."""
    arm, m = d.arm_model, d.num_actuators
    index = arm_actuator_index(d) if arm is not None else {}
    names = [name for name, _ in arm.joints] if arm is not None else []
    from_file = {"velocity_limits": dict(zip(names, arm.velocity_limits)) if arm is not None else {},
                 "torque_limits": dict(zip(names, arm.effort_limits)) if arm is not None else {}}
    out, overridden, fields = {}, [], []
    for field, what in (("velocity_limits", "velocity"), ("torque_limits", "effort")):
        given = getattr(d.actuators, field)
        values = [None] * m if given is None else list(given)
        changed = []
        for name, i in index.items():
            file_value = from_file[field].get(name, math.inf)
            if values[i] is None:
                values[i] = file_value
            elif math.isfinite(file_value) and values[i] != file_value:
                changed.append(f"{what} limit of {name} {file_value:g} -> {values[i]:g}")
        values = [math.inf if x is None else float(x) for x in values]
        out[field] = values if any(math.isfinite(v) for v in values) else None
        if changed:
            fields.append(f"actuators.{field}")
            overridden += changed
    key = (d.source, arm.path if arm is not None else None)
    if overridden and key not in _OVERRIDDEN:   # loads repeat (the description cache, each Robot)
        _OVERRIDDEN.add(key)
        source = Path(d.source).name if d.source else "<robot description>"
        line = (f"{source}: {' and '.join(fields)} override {Path(arm.path).name}'s own limits for "
                f"{len(overridden)} entr{'y' if len(overridden) == 1 else 'ies'}")
        note = ArmFileNote(f"{line}: {'; '.join(overridden)}")
        note.summary = line   # the line a terminal shows; notes.txt and -v list each entry
        note.details = overridden
        warnings.warn(note, stacklevel=3)
    return Actuators(torque_limits=out["torque_limits"], velocity_limits=out["velocity_limits"])

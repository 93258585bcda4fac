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

from pathlib import Path

from drake_mm.model.arm_check import complete_arm_model
from drake_mm.description.checks import check_actuators, check_fields
from drake_mm.description.paths import resolve_robot_path
from drake_mm.description.types import DescriptionError, RobotDescription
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
        si = to_si(raw)
        check_moving_inertias(si)   # builds a plant: after the cheap checks
    return si

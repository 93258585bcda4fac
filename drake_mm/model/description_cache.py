"""Robot descriptions parsed once per process and file content."""

from __future__ import annotations

import copy

from drake_mm.description.paths import resolve_robot_path
from drake_mm.description.types import DescriptionError
from drake_mm.io.errors import raising_as
from drake_mm.model.loader import load_description
from drake_mm.io.yaml_input import read_input_file

_DESCRIPTIONS: dict = {}   # (resolved path, file text) -> RobotDescription, per process


def cached_description(name_or_path):
    """load_description, parsed once per process and file content (a copy each call).

    A sweep worker validates and builds hundreds of scenarios of one robot; parsing
    and validating its YAML each time would cost ~20 ms per use.
    """
    path = resolve_robot_path(name_or_path)
    with raising_as(DescriptionError):
        key = (str(path.resolve()), read_input_file(path, "robot description .yaml"))
    if key not in _DESCRIPTIONS:
        if len(_DESCRIPTIONS) > 64:
            _DESCRIPTIONS.clear()
        _DESCRIPTIONS[key] = load_description(name_or_path)
    return copy.deepcopy(_DESCRIPTIONS[key])

"""Robot descriptions parsed once per process and file content, and shared.

A sweep worker validates and builds hundreds of scenarios of one robot; parsing and
validating its YAML each time would cost ~20 ms per use, and a deep copy per use ~1 ms
(three per loaded scenario before they were shared). So every caller gets the same
RobotDescription: it is immutable by convention, as Drake's loaded configs are. Derive a
changed one with `dataclasses.replace` (model/mismatch.py's `perturbed_description` does),
never by assigning to its fields.
"""

from __future__ import annotations

from drake_mm.description.paths import resolve_robot_path
from drake_mm.description.types import DescriptionError, RobotDescription
from drake_mm.io.errors import raising_as
from drake_mm.model.loader import load_description
from drake_mm.io.yaml_input import read_input_file

_DESCRIPTIONS: dict = {}   # (resolved path, file text) -> RobotDescription, per process
_MAX_DESCRIPTIONS = 64     # a sweep over generated robot files must not grow the cache without bound


def cached_description(name_or_path) -> RobotDescription:
    """load_description, parsed once per process and file content: the shared object (do not mutate it).

    The file is read on every call (a few µs), so an edited file is parsed again.
    """
    path = resolve_robot_path(name_or_path)
    with raising_as(DescriptionError):
        key = (str(path.resolve()), read_input_file(path, "robot description .yaml"))
    if key not in _DESCRIPTIONS:
        if len(_DESCRIPTIONS) >= _MAX_DESCRIPTIONS:
            _DESCRIPTIONS.clear()
        _DESCRIPTIONS[key] = load_description(name_or_path)
    return _DESCRIPTIONS[key]


__all__ = ["cached_description"]

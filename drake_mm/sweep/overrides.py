"""A run's scenario: the varied values, as YAML merged over the base scenario.

Paths are dotted scenario fields with optional [i] indices. A scalar for a list
field (model_mismatch.mass_scale: 1.5, controller.K0: 4) means that one value for
every entry; an index into a list the base does not set edits the list's default
(zeros, unit scales, no offsets). The override is merged with load_scenario's own
validation, so an invalid value is an InputError that the run reports as its row.
"""

import copy
import dataclasses
import hashlib
import math
import typing
import warnings
from pathlib import Path

import numpy as np
import yaml

from drake_mm.io.errors import InputError
from drake_mm.sweep.spec import SweepError, SweepSpec, parse_path

def file_digest(path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def base_scenario(name, text):
    """The base Scenario loaded afresh (its warnings silenced: a sweep's rows, not warnings, say how
    a run went). Raises what load_scenario raises."""
    from drake_mm.scenario.loading import load_scenario
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load_scenario(name, text)


class BaseScenarios:
    """The base scenarios of one sweep, each loaded once and shared by the sweep's runs.

    Whoever runs a sweep makes one and passes it down: to the validation, the fingerprint and
    every run in that process (sweep/runner.py); a local pool or Dask worker gets its own from
    the sweep's executor when the sweep starts there (a loaded Scenario does not pickle:
    SimulatorConfig). Keyed by content (the name, the text and the scenario file's digest), so
    a base edited between resumes is loaded again. The scenarios are shared: merge over a copy
    (override_scenario does), never mutate one.
    """

    def __init__(self):
        self._loaded = {}

    def get(self, name, text):
        """The loaded base `name` with `text` merged (raises InputError as load_scenario)."""
        from drake_mm.scenario.loading import resolve_scenario_path
        try:
            digest = file_digest(resolve_scenario_path(name))
        except (InputError, OSError):
            digest = None   # load_scenario reports it
        key = (name, text, digest)
        if key not in self._loaded:
            self._loaded[key] = base_scenario(name, text)
        return self._loaded[key]


def override_scenario(base, values: dict, source: str):
    """The validated Scenario of `values` (path -> value) over `base` (raises InputError)."""
    from drake_mm.scenario.loading import merge_scenario_text
    # YAML flow text, not JSON: JSON has no infinity (an open limit, position_limits: [-.inf, .inf]).
    text = yaml.safe_dump(build_override(base, values), default_flow_style=True, width=math.inf)
    return merge_scenario_text(base, text, source)


def validate_spec(spec: SweepSpec, bases: BaseScenarios | None = None) -> None:
    """The base scenario, and one override of each path, validated before any run.

    A grid path passes if any of its values gives a valid scenario (a sweep may probe
    invalid values on purpose: those become "invalid" rows); a random path is tried at
    the middle of its distribution.

    Args:
        bases: the sweep's loaded bases (a fresh BaseScenarios if None).

    Raises:
        SweepError naming the sweep file and the field (exit 2).
    """
    try:
        base = (bases or BaseScenarios()).get(spec.scenario, spec.scenario_text)
    except InputError as e:
        raise SweepError(spec.source, "scenario", f"{spec.scenario!r} is not a valid scenario ({e})") from None
    tries = {f"grid.{p}": (p, v) for p, v in spec.grid.items()}
    tries.update({f"random.{p}": (p, [dist.middle]) for p, dist in spec.random.items()})
    for field, (path, values) in tries.items():
        first = None
        for value in values:
            try:
                override_scenario(base, {path: value}, f"sweep check {field}")
                break
            except SweepError as e:   # the path itself is wrong: no value can fix it
                raise SweepError(spec.source, field, e.problem) from None
            except InputError as e:
                first = first or e
        else:
            raise SweepError(spec.source, field, f"no value gives a valid scenario; the first: {first.field}: "
                             f"{first.problem}")


def build_override(base, values: dict) -> dict:
    """The nested override mapping for `values` (path -> value) over the loaded base scenario."""
    override = {}
    lists = {}   # the (top) list path -> the list being edited, for index paths
    for path, value in values.items():
        parts = parse_path(path)
        value = _plain(value)
        first_index = next((i for i, p in enumerate(parts) if isinstance(p, int)), None)
        if first_index is None:
            if _is_list_type(_field_type(parts)) and not isinstance(value, list):
                value = _broadcast(base, parts, value)
            _set(override, parts, value)
            continue
        head = tuple(parts[:first_index])
        if head not in lists:
            lists[head] = _list_to_edit(base, head, path)
        target = lists[head]
        rest = parts[first_index:]
        try:
            for p in rest[:-1]:
                target = target[p]
            target[rest[-1]] = value
        except (IndexError, TypeError):
            raise SweepError("<sweep>", path, "index out of range for the base scenario's list") from None
    for head, lst in lists.items():
        _set(override, list(head), lst)
    return override


def _list_to_edit(base, head: tuple, path: str) -> list:
    """A copy of the base's list at `head` (or its default), for index paths to change."""
    try:
        current = _get(base, head)
    except (AttributeError, IndexError, KeyError, TypeError):
        raise SweepError("<sweep>", path, "does not name a scenario list") from None
    current = copy.deepcopy(_plain(current)) if current is not None else _default_list(base, head)
    if head in (("controller", "K0"), ("controller", "K1")) and not isinstance(current, list):
        from drake_mm.model.description_cache import cached_description
        from drake_mm.scenario.validation import task_size_of
        current = [current] * task_size_of(cached_description(base.robot))   # one number for all, spelled out
    if not isinstance(current, list):
        raise SweepError("<sweep>", path, f"indexes {'.'.join(map(str, head))}, which is not a list "
                         "in the base scenario; expected the whole value instead")
    if head[-1] in ("mass_scale", "inertia_scale", "length_scale") and len(current) == 1:
        current = current * len(_default_list(base, head))   # a broadcast value, spelled out
    return current


def _field_type(parts):
    """The annotated type at a path of Scenario fields (None when not a dataclass field)."""
    from drake_mm.scenario.config import Scenario
    cls = Scenario
    tp = None
    for part in parts:
        if isinstance(part, int) or not dataclasses.is_dataclass(cls):
            return None
        hints = typing.get_type_hints(cls)
        if part not in hints:
            return None
        tp = hints[part]
        inner = [a for a in typing.get_args(tp) if a is not type(None)] or [tp]
        cls = inner[0] if typing.get_origin(tp) is typing.Union else tp
    return tp


def _is_list_type(tp) -> bool:
    if tp is None:
        return False
    if typing.get_origin(tp) is typing.Union:
        return any(_is_list_type(a) for a in typing.get_args(tp))
    return typing.get_origin(tp) is list


def _default_list(base, parts):
    """The list an index path changes when the base has none (zeros, unit scales, no offsets)."""
    from drake_mm.model.description_cache import cached_description
    d = cached_description(base.robot)
    n = d.num_positions
    m = d.num_actuators   # n − k: k = 1 differential drive, 2 car-like, 0 omni
    head = ".".join(str(p) for p in parts)
    defaults = {"initial_positions": [0.0] * n, "initial_velocities": [0.0] * m,
                "model_mismatch.mass_scale": [1.0] * len(d.links),
                "model_mismatch.inertia_scale": [1.0] * len(d.links),
                "model_mismatch.length_scale": [1.0] * n,
                "model_mismatch.center_of_mass_offset": [[0.0, 0.0, 0.0] for _ in d.links],
                "position_limits": [[float(lo), float(hi)] for lo, hi in zip(*d.position_limits())]}
    return copy.deepcopy(defaults.get(head))


def _broadcast(base, parts, value) -> list:
    """A scalar for a list field: that value for every entry of the base's list (controller.K0: 4
    is [4, 4, 4]); the mismatch scales take a single value as one for all, [value]."""
    if parts[0] == "model_mismatch":
        return [value]
    try:
        current = _get(base, parts)
    except (AttributeError, IndexError, KeyError, TypeError):
        current = None
    if isinstance(current, list) and current and not isinstance(current[0], list):
        return [value] * len(current)
    if isinstance(current, (int, float)) and not isinstance(current, bool):
        return value   # the field takes one number for all (controller.K0 at its default)
    default = _default_list(base, tuple(parts))
    return [value] * len(default) if default else [value]


def _get(obj, parts):
    for part in parts:
        obj = obj[part] if isinstance(part, int) else getattr(obj, part)
    return obj


def _set(tree: dict, parts, value):
    for p in parts[:-1]:
        tree = tree.setdefault(p, {})
    tree[parts[-1]] = value


def _plain(value):
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_plain(v) for v in value]
    return value

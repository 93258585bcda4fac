"""Structural checks of YAML data against a dataclass schema, with field paths.

Drake's typed loader (`yaml_load_typed`) does the real loading, but its errors
on malformed input rarely name the field ("AssertionError: name"). We walk the
untyped YAML first so that every structural mistake is reported as
`<file>: <field.path>: <problem>`.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import typing
from pathlib import Path

import yaml


class InputError(ValueError):
    """A malformed robot description or scenario: names the file and the field."""

    def __init__(self, source: str | Path | None, field: str, problem: str):
        self.source = str(source) if source is not None else "<data>"
        self.field = field
        self.problem = problem
        where = f"{self.source}: {field}" if field else self.source
        super().__init__(f"{where}: {problem}")


@contextlib.contextmanager
def raising_as(error_type):
    """Re-raises any InputError inside the block as `error_type` (same message)."""
    try:
        yield
    except InputError as e:
        if isinstance(e, error_type):
            raise
        raise error_type(e.source, e.field, e.problem) from None


class _TagTolerantLoader(yaml.SafeLoader):
    """Reads Drake's tags (`!Rpy`, `!UniformDiscrete`, ...) as plain data."""


def _construct_tagged(loader, tag_suffix, node):
    if isinstance(node, yaml.MappingNode):
        return loader.construct_mapping(node, deep=True)
    if isinstance(node, yaml.SequenceNode):
        return loader.construct_sequence(node, deep=True)
    return loader.construct_scalar(node)


_TagTolerantLoader.add_multi_constructor("!", _construct_tagged)


def read_untyped(text: str, source) -> typing.Any:
    """Parses YAML text, turning syntax errors into an InputError."""
    try:
        return yaml.load(text, Loader=_TagTolerantLoader)
    except yaml.YAMLError as e:
        raise InputError(source, "", f"is not valid YAML ({e})".replace("\n", " ")) from None


def _is_number(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _describe(x) -> str:
    text = repr(x)
    return text if len(text) < 60 else text[:57] + "..."


def check_structure(data, schema, source, path: str = "") -> None:
    """Raises InputError at the first place where `data` does not fit `schema`.

    Handles dataclasses, List[T], Optional[T], Union[float, str], float, int,
    str and bool. Other types (Drake's own config structs) are left to Drake.
    """
    origin = typing.get_origin(schema)
    args = typing.get_args(schema)
    where = path or "(top level)"
    if dataclasses.is_dataclass(schema) and getattr(schema, "__module__", "").startswith("drake_mm"):
        if data is None and path == "":
            raise InputError(source, "", "is empty; expected a mapping of fields")
        if not isinstance(data, dict):
            raise InputError(source, where, f"expected a mapping with fields "
                             f"{[f.name for f in dataclasses.fields(schema)]}, got {_describe(data)}")
        hints = typing.get_type_hints(schema)
        known = {f.name for f in dataclasses.fields(schema)}
        for key, value in data.items():
            sub = f"{path}.{key}" if path else str(key)
            if key not in known:
                raise InputError(source, sub, f"unknown field; expected one of {sorted(known)}")
            check_structure(value, hints[key], source, sub)
        return
    if origin is typing.Union:
        if data is None and type(None) in args:
            return
        non_none = [a for a in args if a is not type(None)]
        if set(non_none) == {float, str}:
            if not (_is_number(data) or isinstance(data, str)):
                raise InputError(source, where, f"expected a number or an expression such as "
                                 f"'pi/2', got {_describe(data)}")
            return
        if len(non_none) == 1:
            check_structure(data, non_none[0], source, path)
        return
    if origin in (list, typing.List):
        if not isinstance(data, list):
            raise InputError(source, where, f"expected a list, got {_describe(data)}")
        for i, item in enumerate(data):
            check_structure(item, args[0], source, f"{path}[{i}]")
        return
    if schema is float:
        if not _is_number(data):
            raise InputError(source, where, f"expected a number, got {_describe(data)}")
        return
    if schema is int:
        if not isinstance(data, int) or isinstance(data, bool):
            raise InputError(source, where, f"expected an integer, got {_describe(data)}")
        return
    if schema is str:
        if not isinstance(data, str):
            raise InputError(source, where, f"expected a string, got {_describe(data)}")
        return
    if schema is bool:
        if not isinstance(data, bool):
            raise InputError(source, where, f"expected true or false, got {_describe(data)}")


def require_finite(values, source, field: str, size: int | None = None, positive=False,
                   nonnegative=False) -> None:
    """Checks a number or a list of numbers for size, finiteness and sign."""
    seq = values if isinstance(values, (list, tuple)) else [values]
    if size is not None and len(seq) != size:
        raise InputError(source, field, f"expected {size} values, got {len(seq)}")
    for i, x in enumerate(seq):
        name = f"{field}[{i}]" if isinstance(values, (list, tuple)) else field
        if x is None or not math.isfinite(float(x)):
            raise InputError(source, name, f"expected a finite number, got {x}")
        if positive and not x > 0:
            raise InputError(source, name, f"expected a positive number, got {x}")
        if nonnegative and not x >= 0:
            raise InputError(source, name, f"expected a non-negative number, got {x}")

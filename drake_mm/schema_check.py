"""Structural checks of YAML data against a dataclass schema, with field paths.

Drake's typed loader (`yaml_load_typed`) does the real loading, but its errors
on malformed input rarely name the field ("AssertionError: name"). We walk the
untyped YAML first so that every structural mistake is reported as
`<file>: <field.path>: <problem>; expected <what would be right>`, on one line.

The walk knows our dataclasses, List/Optional/Union, float/int/str/bool, and
Drake's own config structs (anything with pydrake's `__fields__`, e.g.
SimulatorConfig and schema.Transform), including their `!Tag` variants.
"""

from __future__ import annotations

import dataclasses
import math
import os
import re
import stat
import typing
from pathlib import Path

import numpy as np
import yaml

from drake_mm.errors import InputError, one_line


class _Mapping(dict):
    """A YAML mapping that remembers its type tag and any key given twice."""
    yaml_tag: str | None = None
    duplicates: tuple = ()


class _Sequence(list):
    yaml_tag: str | None = None


class _Scalar(str):
    yaml_tag: str | None = None


class _TagTolerantLoader(yaml.SafeLoader):
    """Reads Drake's tags (`!Rpy`, `!UniformDiscrete`, ...) as data that keeps its tag,
    finds keys given twice, and reads 1e3 as a number (YAML 1.2, as Drake does)."""

    def duplicate_keys(self, node) -> tuple:
        seen, duplicates = set(), []
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                continue   # `<<: *anchor` overrides are the point of a merge
            key = self.construct_object(key_node, deep=True)
            try:
                if key in seen:
                    duplicates.append((key, key_node.start_mark.line + 1))
                seen.add(key)
            except TypeError:   # unhashable: construct_mapping reports it
                pass
        return tuple(duplicates)


# PyYAML (YAML 1.1) reads `1e3` and `1e-9` as strings; Drake (YAML 1.2) as numbers.
_TagTolerantLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float", re.compile(r"^[-+]?[0-9][0-9_]*(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"))


def _construct_map(loader, node):
    data = _Mapping()
    yield data
    duplicates = loader.duplicate_keys(node)
    data.update(loader.construct_mapping(node, deep=True))
    data.duplicates = duplicates


def _construct_tagged(loader, tag_suffix, node):
    if isinstance(node, yaml.MappingNode):
        data = _Mapping(loader.construct_mapping(node, deep=True))
        data.duplicates = loader.duplicate_keys(node)
    elif isinstance(node, yaml.SequenceNode):
        data = _Sequence(loader.construct_sequence(node, deep=True))
    else:
        data = _Scalar(loader.construct_scalar(node))
    data.yaml_tag = tag_suffix
    return data


_TagTolerantLoader.add_constructor("tag:yaml.org,2002:map", _construct_map)
_TagTolerantLoader.add_multi_constructor("!", _construct_tagged)


# Input files are a few kB; these bounds stop a wrong or hostile file in milliseconds
# instead of minutes of parsing (an 800 kB file took 27 s) or gigabytes of memory (a
# YAML "billion laughs": anchors and aliases that expand exponentially).
MAX_INPUT_BYTES = 256 * 1024
MAX_YAML_VALUES = 100_000


def read_input_file(path: str | Path, what: str = "YAML file") -> str:
    """The text of an input file, or an InputError that says why it cannot be read.

    Refused in one line each: a missing path, a directory, a FIFO or device (whose
    read would block), a file larger than MAX_INPUT_BYTES, one without read
    permission, and one that is not UTF-8 text (e.g. saved as Latin-1).
    """
    path = Path(path)
    try:
        info = os.stat(path)
    except FileNotFoundError:
        raise InputError(path, "", f"file does not exist; expected a {what}") from None
    except OSError as e:
        raise InputError(path, "", f"cannot be read ({e.strerror or e}); expected a readable {what}") from None
    if stat.S_ISDIR(info.st_mode):
        raise InputError(path, "", f"is a directory; expected a {what}")
    if not stat.S_ISREG(info.st_mode):
        raise InputError(path, "", f"is not a regular file (a FIFO, socket or device); expected a {what}")
    if info.st_size > MAX_INPUT_BYTES:
        raise InputError(path, "", f"is {info.st_size / 1024:.0f} kB; expected a {what} of at most "
                         f"{MAX_INPUT_BYTES // 1024} kB")
    try:
        with open(path, "rb") as f:
            data = f.read(MAX_INPUT_BYTES + 1)
    except OSError as e:
        raise InputError(path, "", f"cannot be read ({e.strerror or e}); expected a readable {what}") from None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise InputError(path, "", f"is not UTF-8 text (byte 0x{data[e.start]:02x} at offset {e.start}); "
                         f"expected a UTF-8 {what} (re-save it as UTF-8)") from None


def _expanded_values(root) -> int:
    """How many nodes the YAML document has once every alias is expanded (linear time)."""
    sizes: dict = {}

    def size(node):
        key = id(node)
        if key not in sizes:
            sizes[key] = 1   # a recursive alias counts once (PyYAML then reports it)
            if isinstance(node, yaml.SequenceNode):
                sizes[key] = 1 + sum(size(n) for n in node.value)
            elif isinstance(node, yaml.MappingNode):
                sizes[key] = 1 + sum(size(k) + size(v) for k, v in node.value)
        return sizes[key]
    return size(root)


def read_untyped(text: str, source) -> typing.Any:
    """Parses YAML text, turning syntax errors, excessive size and alias bombs into an InputError."""
    if len(text) > MAX_INPUT_BYTES:
        raise InputError(source, "", f"is {len(text) / 1024:.0f} kB of YAML; expected at most "
                         f"{MAX_INPUT_BYTES // 1024} kB")
    loader = None
    try:
        loader = _TagTolerantLoader(text)   # may already reject a control character
        node = loader.get_single_node()
        if node is None:
            return None
        count = _expanded_values(node)
        if count > MAX_YAML_VALUES:
            raise InputError(source, "", f"expands to {count:.3g} values (anchors and aliases repeating each "
                             f"other?); expected at most {MAX_YAML_VALUES} values")
        return loader.construct_document(node)
    except yaml.YAMLError as e:
        raise InputError(source, "", f"is not valid YAML ({e}); expected a YAML mapping of fields") from None
    except RecursionError:
        raise InputError(source, "", "is nested too deeply; expected a YAML mapping of fields") from None
    finally:
        if loader is not None:
            loader.dispose()


def _is_number(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _describe(x) -> str:
    text = repr(x)
    if isinstance(x, (_Mapping, _Sequence, _Scalar)):
        text = repr(type(x).__mro__[1](x))
    return text if len(text) < 60 else text[:57] + "..."


def _key_text(key) -> str:
    text = str(key)
    return text if re.fullmatch(r"[A-Za-z0-9_]+", text) else repr(key)


def _is_drake_struct(schema) -> bool:
    """A pydrake config struct (SimulatorConfig, schema.Transform, Rotation.Rpy, ...)."""
    return (isinstance(schema, type) and schema.__module__.startswith("pydrake")
            and isinstance(getattr(schema, "__fields__", None), tuple))


def _tag_of(cls) -> str:
    # 'DeterministicVector𝓣3𝓤' is written !DeterministicVector in YAML.
    return cls.__name__.split("𝓣")[0]


def _vector_size(cls) -> int | None:
    match = re.search(r"𝓣(\d+)𝓤", cls.__name__)
    return int(match.group(1)) if match else None


def _fields_of(schema) -> dict:
    """{name: type} of the fields a YAML file may set."""
    if dataclasses.is_dataclass(schema):
        hints = typing.get_type_hints(schema)
        return {f.name: hints[f.name] for f in dataclasses.fields(schema) if f.metadata.get("yaml", True)}
    return {f.name: f.type for f in schema.__fields__}


def check_structure(data, schema, source, path: str = "", vector_size: int | None = None,
                    tag_checked: bool = False) -> None:
    """Raises InputError at the first place where `data` does not fit `schema`.

    Args:
        vector_size: the size of an np.ndarray field, from Drake's 'Vector𝓣3𝓤' class names.
        tag_checked: the data's tag already chose this schema (a variant alternative).
    """
    origin = typing.get_origin(schema)
    args = typing.get_args(schema)
    where = path or "(top level)"
    is_variant = origin is typing.Union and any(_is_drake_struct(a) for a in args)
    tag = None if tag_checked else getattr(data, "yaml_tag", None)
    if tag is not None and not is_variant:
        raise InputError(source, where, f"has an unexpected tag !{tag}; expected a plain value "
                         "(tags choose between Drake's variants, e.g. rotation: !Rpy)")
    ours = dataclasses.is_dataclass(schema) and getattr(schema, "__module__", "").startswith("drake_mm")
    if ours or _is_drake_struct(schema):
        if data is None and path == "":
            raise InputError(source, "", "is empty; expected a mapping of fields")
        fields = _fields_of(schema)
        if not isinstance(data, dict):
            raise InputError(source, where, f"is {_describe(data)}; expected a mapping with fields "
                             f"{list(fields)}")
        for key, line in getattr(data, "duplicates", ()):
            sub = f"{path}.{_key_text(key)}" if path else _key_text(key)
            raise InputError(source, sub, f"is given twice (again on line {line}); expected each field once")
        size = _vector_size(schema)
        for key, value in data.items():
            sub = f"{path}.{_key_text(key)}" if path else _key_text(key)
            if key not in fields:
                raise InputError(source, sub, f"unknown field; expected one of {sorted(fields)}")
            check_structure(value, fields[key], source, sub, size)
        return
    if origin is typing.Union:
        if data is None and type(None) in args:
            return
        non_none = [a for a in args if a is not type(None)]
        if is_variant:
            _check_variant(data, non_none, tag, source, path, vector_size)
            return
        if set(non_none) == {float, str}:
            if not (_is_number(data) or isinstance(data, str)):
                raise InputError(source, where, f"is {_describe(data)}; expected a number or an "
                                 "expression such as 'pi/2'")
            return
        if len(non_none) == 1:
            check_structure(data, non_none[0], source, path)
        return
    if origin in (list, typing.List):
        if not isinstance(data, list):
            raise InputError(source, where, f"is {_describe(data)}; expected a list")
        for i, item in enumerate(data):
            check_structure(item, args[0], source, f"{path}[{i}]")
        return
    if schema is np.ndarray:
        if not isinstance(data, list) or not all(_is_number(x) for x in data):
            raise InputError(source, where, f"is {_describe(data)}; expected a list of "
                             f"{vector_size or 'some'} numbers")
        if vector_size is not None and len(data) != vector_size:
            raise InputError(source, where, f"has {len(data)} values; expected {vector_size} values")
        return
    if schema is float:
        if not _is_number(data):
            raise InputError(source, where, f"is {_describe(data)}; expected a number")
        return
    if schema is int:
        if not isinstance(data, int) or isinstance(data, bool):
            raise InputError(source, where, f"is {_describe(data)}; expected an integer")
        return
    if schema is str:
        if not isinstance(data, str):
            raise InputError(source, where, f"is {_describe(data)}; expected a string")
        return
    if schema is bool:
        if not isinstance(data, bool):
            raise InputError(source, where, f"is {_describe(data)}; expected true or false")


def _check_variant(data, choices, tag, source, path, vector_size) -> None:
    """Drake's std::variant fields: a `!Tag` picks the alternative, no tag the first one."""
    where = path or "(top level)"
    tagged = {_tag_of(c): c for c in choices if _is_drake_struct(c) and not c.__name__.startswith("_")}
    names = [f"!{t}" for t in tagged]
    if tag is not None:
        if tag not in tagged:
            raise InputError(source, where, f"has an unknown tag !{tag}; expected one of {names}")
        check_structure(data, tagged[tag], source, path, _vector_size(tagged[tag]) or vector_size,
                        tag_checked=True)
        return
    first = choices[0]
    size = next((_vector_size(c) for c in choices if _vector_size(c)), vector_size)
    if _is_drake_struct(first) and isinstance(data, dict) and not set(data) <= set(_fields_of(first)):
        raise InputError(source, where, f"has no type tag; expected one of {names} before the mapping, "
                         "e.g. !Rpy {deg: [0, 90, 0]}")
    check_structure(data, first, source, path, size)


def require_finite(values, source, field: str, size: int | None = None, positive=False,
                   nonnegative=False, max_abs: float | None = None, unit: str = "", hint: str = "") -> None:
    """Checks a number or a list of numbers for size, finiteness, sign and magnitude.

    Args:
        max_abs: the largest magnitude accepted (in `unit`, named in the message).
        hint: appended to sign and magnitude messages (why the range is what it is).
    """
    seq = values if isinstance(values, (list, tuple)) else [values]
    if size is not None and len(seq) != size:
        raise InputError(source, field, f"has {len(seq)} values; expected {size} values{hint}")
    for i, x in enumerate(seq):
        name = f"{field}[{i}]" if isinstance(values, (list, tuple)) else field
        if not _is_number(x) or not math.isfinite(float(x)):
            raise InputError(source, name, f"is {_describe(x)}; expected a finite number")
        if positive and not x > 0:
            raise InputError(source, name, f"is {x!r}; expected a positive number{hint}")
        if nonnegative and not x >= 0:
            raise InputError(source, name, f"is {x!r}; expected a non-negative number{hint}")
        if max_abs is not None and abs(x) > max_abs:
            raise InputError(source, name, f"is {x!r}{unit}; expected at most {max_abs:g}{unit} "
                             f"in magnitude{hint}")

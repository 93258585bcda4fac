"""Where a YAML file does not fit its dataclass schema, named as a field path, in one line.

Drake's typed loader (`yaml_load_typed`) does the loading, but on malformed input it
names at most the leaf key and never where it stands: `links[0].colour` in a robot
description is "The fields ['colour'] were unknown to the schema", `links[0].mass: heavy`
is "could not convert string to float: 'heavy'", a three-value `translation` given two
is a pybind11 TypeError listing overloads, and a key given twice or a `source:` line
(a field the loader fills, not the file) loads without a word. So `check_structure`
walks the untyped tree first (drake_mm/io/yaml_input.py) and reports the first mismatch as
`<file>: <field.path>: <problem>; expected <what would be right>`; `load_typed` then runs
Drake's loader and turns what it still refuses into the same one-line form.

The walk knows our dataclasses, List/Optional/Union, float/int/str/bool, and Drake's
config structs: pybind11 classes bound with DefAttributesUsingSerialize, whose
`__fields__` Drake's loader reads too (SimulatorConfig, schema.Transform), with the
`!Tag` of each variant alternative spelled as Drake matches it (`pretty_class_name`).
"""

from __future__ import annotations

import dataclasses
import math
import re
import typing

import numpy as np
import yaml
from pydrake.common import pretty_class_name
from pydrake.common import yaml as drake_yaml
from pydrake.common.yaml import yaml_load_typed

from drake_mm.io.errors import InputError, one_line_error, raising_as
from drake_mm.io.yaml_input import plain, read_exponents_as_numbers, read_untyped

# Drake's Python loader reads the text with PyYAML (YAML 1.1): `1e-3` is a string there, which a float
# field takes (converted) but a number-or-list field (noise: {q: 1e-3}) refuses. Its loader class is
# private; what it reads is made YAML 1.2's here, as drake_mm's own reading (yaml_input) already is.
read_exponents_as_numbers(drake_yaml._SchemaLoader)


def _is_number(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


# Scalar fields: what fits each (YAML's true is a bool, not the number 1) and how to say it.
_PRIMITIVES = {
    float: (_is_number, "a number"),
    int: (lambda x: isinstance(x, int) and not isinstance(x, bool), "an integer"),
    str: (lambda x: isinstance(x, str), "a string"),
    bool: (lambda x: isinstance(x, bool), "true or false"),
}


def _describe(x) -> str:
    text = repr(plain(x))
    return text if len(text) < 60 else text[:57] + "..."


def _key_text(key) -> str:
    text = str(key)
    return text if re.fullmatch(r"[A-Za-z0-9_]+", text) else repr(key)


def _is_drake_struct(schema) -> bool:
    """A pydrake config struct (SimulatorConfig, schema.Transform, Rotation.Rpy, ...)."""
    return (isinstance(schema, type) and schema.__module__.startswith("pydrake")
            and isinstance(getattr(schema, "__fields__", None), tuple))


def _tag_of(cls) -> str:
    # DeterministicVector[3] is written !DeterministicVector: the base name, as Drake's loader matches tags.
    return pretty_class_name(cls).split("[", 1)[0]


def _vector_size(cls) -> int | None:
    match = re.fullmatch(r"[^\[]*\[(\d+)\]", pretty_class_name(cls))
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
        vector_size: the size of an np.ndarray field, from its variant's class (DeterministicVector[3]).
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
        lists = [a for a in non_none if typing.get_origin(a) in (list, typing.List)]
        numbers = [a for a in non_none if a in (float, int)]
        if lists and numbers and len(lists) + len(numbers) == len(non_none):   # a list, or one number for all
            if not _is_number(data):
                if not isinstance(data, list):
                    raise InputError(source, where, f"is {_describe(data)}; expected a number or a list of numbers")
                check_structure(data, lists[0], source, path)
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
    if schema in _PRIMITIVES:
        fits, expected = _PRIMITIVES[schema]
        if not fits(data):
            raise InputError(source, where, f"is {_describe(data)}; expected {expected}")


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


def load_typed(schema, text: str, source, error: type[InputError], example: str, defaults=None):
    """`text` loaded into `schema` by Drake's typed loader after check_structure, or `error` in one line.

    Args:
        example: what the file should be like, for what only Drake's loader refuses, e.g.
            'a robot description like models/paper_5dof.yaml'.
        defaults: the object the file's fields are merged into (e.g. a scenario's first pass).

    Returns:
        the loaded object, or `defaults` (None without them) for an empty document.
    """
    with raising_as(error):
        data = read_untyped(text, source)
        if data is None and defaults is not None:
            return defaults
        check_structure(data, schema, source)
    try:
        return yaml_load_typed(schema=schema, data=text, defaults=defaults, allow_yaml_with_no_schema=False)
    except (RuntimeError, ValueError, yaml.YAMLError) as e:   # what the walk does not know of Drake's rules
        raise error(source, "", f"could not be loaded by Drake's YAML loader ({one_line_error(e)}); expected "
                    f"{example}") from None

"""Reading input YAML safely: the file's bytes, then its untyped tree, each refused in one line.

Input files are a few kB of text a user (or a sweep, or a script) hands over. Before
any schema sees them, the guards here turn what would hang, blow up memory or print a
traceback into an InputError: a FIFO whose read blocks, a file of megabytes, text that
is not UTF-8, invalid YAML, and a "billion laughs" of anchors and aliases.

The untyped tree keeps what a schema check needs and PyYAML drops: each mapping's
keys given twice, and the `!Tag` of Drake's variant fields (`rotation: !Rpy ...`).
Numbers follow YAML 1.2, as Drake's C++ loader (yaml-cpp) reads them: PyYAML's
YAML 1.1 rules would make `1e3` a string.
"""

from __future__ import annotations

import os
import re
import stat
import typing
from pathlib import Path

import yaml

from drake_mm.io.errors import InputError
from drake_mm.io.file_access import FILE_CAPS


class YamlMapping(dict):
    """A YAML mapping that remembers its type tag and any key given twice."""
    yaml_tag: str | None = None
    duplicates: tuple = ()


class YamlSequence(list):
    yaml_tag: str | None = None


class YamlScalar(str):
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


# PyYAML (YAML 1.1) reads `1e3` and `1e-9` as strings; YAML 1.2 (and Drake's C++ loader) as numbers.
YAML_12_FLOAT = re.compile(r"^[-+]?[0-9][0-9_]*(?:\.[0-9_]*)?[eE][-+]?[0-9]+$")


def read_exponents_as_numbers(loader_class) -> None:
    """Makes `loader_class` (a PyYAML SafeLoader subclass) read `1e-3` as the number YAML 1.2 says it is;
    the resolver table is the subclass's own copy, so yaml.SafeLoader itself is left as it is."""
    loader_class.add_implicit_resolver("tag:yaml.org,2002:float", YAML_12_FLOAT, list("-+0123456789"))


read_exponents_as_numbers(_TagTolerantLoader)


def _construct_map(loader, node):
    data = YamlMapping()
    yield data
    duplicates = loader.duplicate_keys(node)
    data.update(loader.construct_mapping(node, deep=True))
    data.duplicates = duplicates


def _construct_tagged(loader, tag_suffix, node):
    if isinstance(node, yaml.MappingNode):
        data = YamlMapping(loader.construct_mapping(node, deep=True))
        data.duplicates = loader.duplicate_keys(node)
    elif isinstance(node, yaml.SequenceNode):
        data = YamlSequence(loader.construct_sequence(node, deep=True))
    else:
        data = YamlScalar(loader.construct_scalar(node))
    data.yaml_tag = tag_suffix
    return data


_TagTolerantLoader.add_constructor("tag:yaml.org,2002:map", _construct_map)
_TagTolerantLoader.add_multi_constructor("!", _construct_tagged)


# Input files are a few kB; these bounds stop a wrong or hostile file in milliseconds
# instead of minutes of parsing (an 800 kB file took 27 s) or gigabytes of memory (a
# YAML "billion laughs": anchors and aliases that expand exponentially).
MAX_INPUT_BYTES = FILE_CAPS["yaml"].max_bytes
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


_INT_TAG = "tag:yaml.org,2002:int"


def _refuse_unreadable_numbers(root, loader, source) -> None:
    """An InputError naming the field of the first integer beyond a float's range (~1.8e308).

    Every number an input gives ends up a float (or an index, a count, a seed far below that), but
    Python reads any integer: `duration: 1000...0` with 400 digits reached Drake's loader as an int
    that float() cannot convert (OverflowError), and over 4300 digits int() itself refuses (Python's
    limit on integer text), both as tracebacks. Walked on the composed nodes, before anything is
    constructed, so the path is the one the user wrote (aliases visited once).
    """
    todo, seen = [(root, "")], set()
    while todo:
        node, path = todo.pop()
        if id(node) in seen:
            continue
        seen.add(id(node))
        if isinstance(node, yaml.MappingNode):
            for key, value in reversed(node.value):
                name = str(key.value) if isinstance(key, yaml.ScalarNode) else "?"
                name = name if re.fullmatch(r"[A-Za-z0-9_]+", name) else repr(name)
                todo.append((key, path))
                todo.append((value, f"{path}.{name}" if path else name))
        elif isinstance(node, yaml.SequenceNode):
            todo.extend((item, f"{path}[{i}]") for i, item in reversed(list(enumerate(node.value))))
        elif isinstance(node, yaml.ScalarNode) and node.tag == _INT_TAG:
            digits = sum(c.isdigit() for c in node.value)
            try:
                float(yaml.SafeLoader.construct_yaml_int(loader, node))
                continue
            except (OverflowError, ValueError):   # beyond a float; beyond Python's 4300 digits of int text
                pass
            raise InputError(source, path or "(top level)", f"is an integer of {digits} digits, beyond a float's "
                             "range (about 1.8e308); expected a finite number")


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
        _refuse_unreadable_numbers(node, loader, source)
        return loader.construct_document(node)
    except yaml.YAMLError as e:
        raise InputError(source, "", f"is not valid YAML ({e}); expected a YAML mapping of fields") from None
    except RecursionError:
        raise InputError(source, "", "is nested too deeply; expected a YAML mapping of fields") from None
    finally:
        if loader is not None:
            loader.dispose()


def plain(x):
    """A value of the tree without its YAML extras (tag, duplicates): a dict, list or str."""
    for cls in (YamlMapping, YamlSequence, YamlScalar):
        if isinstance(x, cls):
            return cls.__mro__[1](x)
    return x

"""The files a description names: bundled robots, description paths, its URDF/SDFormat model files.

A robot is named by a bundled name ('paper_5dof', a file of models/) or a path. A
description names its arm or whole-robot file as 'package://NAME/<file>' or as a
path relative to the description file (to the current directory for a description
given as text); `resolve_model_file` is the one rule for both.
"""

from __future__ import annotations

from pathlib import Path

from drake_mm.description.types import PACKAGE_NAME, DescriptionError, RobotDescription
from drake_mm.description.file_text import find_package
from drake_mm.io.resources import models_dir, resolve_bundled_or_path

MODEL_FILE_SUFFIXES = (".urdf", ".sdf", ".xml")


def bundled_robot_path(name: str) -> Path:
    return models_dir() / f"{name}.yaml"   # models/ in a checkout, drake_mm.models when installed


def bundled_robot_names() -> list[str]:
    return sorted(p.stem for p in models_dir().glob("*.yaml"))


def resolve_robot_path(name_or_path: str | Path) -> Path:
    """A bundled name ('paper_5dof') or a path to a description file."""
    return resolve_bundled_or_path(name_or_path, models_dir(), bundled_robot_names, "robot description",
                                   DescriptionError)


def description_directory(d: RobotDescription) -> Path:
    """What relative paths in `d` are relative to: its file's directory, or the current one for text."""
    return Path(d.source).resolve().parent if d.source and Path(d.source).is_file() else Path.cwd()


def resolve_model_file(d: RobotDescription, field: str, text: str,
                       packages: list[tuple[str, str]]) -> tuple[Path, str, list[tuple[str, str]]]:
    """A URDF/SDFormat file named by `text` (the value of `field`), how it was found, and the packages
    the description may read with it.

    One rule for an arm_model's and a robot_file's file: 'package://NAME/<file>' resolves through
    `packages` ((name, directory) pairs), drake_mm (models/), then `file_text.find_package` from the
    description's directory (a package.xml there or above, ROS_PACKAGE_PATH, an ancestor called
    NAME, a pip-installed ROS package such as example-robot-data's). Anything else is a path
    relative to the description file.

    Returns:
        (path, how it was found, `packages` plus the package found by the search, if any: the
        description names it, so it may read that package's files, e.g. the file's meshes).

    Raises:
        DescriptionError naming `field`: no text, an unknown package, no such file, not .urdf/.sdf.
    """
    naming = "'package://NAME/<file>' or a path relative to the description file"
    if not text:
        raise DescriptionError(d.source, field, f"missing; expected a URDF or SDFormat file ({naming})")
    packages = list(packages)
    if text.startswith("package://"):
        name, _, rest = text[len("package://"):].partition("/")
        known = dict(packages)
        how = f"package://{name}/ is "
        if name in known:
            directory, how = Path(known[name]), how + f"{field.split('.')[0]}.packages'"
        elif name == PACKAGE_NAME:
            directory, how = models_dir(), how + "drake_mm's models/"
        else:
            found = find_package(name, description_directory(d))
            if found is None:
                raise DescriptionError(d.source, field, f"{text!r}: unknown package {name!r}; expected "
                                       f"{field.split('.')[0]}.packages: [{{name: {name}, path: <its directory>}}]"
                                       f", a package.xml named {name} next to the description, ROS_PACKAGE_PATH, "
                                       "or the pip package that installs it")
            directory, how = found[0], how + found[1]
            packages.append((name, str(Path(directory).resolve())))
        path = directory / rest
    else:
        path = Path(text) if Path(text).is_absolute() else description_directory(d) / text
        how = "a path"
    if not path.is_file():
        raise DescriptionError(d.source, field, f"{text!r}: file {str(path)!r} does not exist; expected a URDF or "
                               f"SDFormat file ({naming})")
    if path.suffix.lower() not in MODEL_FILE_SUFFIXES:
        raise DescriptionError(d.source, field, f"{text!r} is not a .urdf or .sdf file")
    return path.resolve(), how, packages

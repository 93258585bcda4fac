"""An arm_model section's checks that need no parser: the mount, the file and its packages, locked joints.

What a description says about its arm file is checked here, from the description and
the file's XML; what only Drake's parser knows (the joints in plant order, frames,
meshes, inertias) is checked when the loader parses the file (drake_mm/model/arm_check.py).
"""

from __future__ import annotations

from pathlib import Path

from drake_mm.io import file_access
from drake_mm.description.paths import description_directory, resolve_model_file
from drake_mm.description.types import LENGTH_UNITS, PACKAGE_NAME, ArmModel, DescriptionError, RobotDescription
from drake_mm.description.values import angle, check_fixed_pose, err, lengths
from drake_mm.io.errors import raising_as
from drake_mm.io.resources import models_dir
from drake_mm.description.file_text import ArmFileError, read_joint_types

MOVABLE_TYPES = ("revolute", "continuous", "prismatic")   # as URDF/SDFormat write them


def check_arm_fields(d: RobotDescription, names: list[str]) -> None:
    """Checks d.arm_model against the DH rows `names` and the file's XML, and fills its
    resolved_packages, resolved_locked and path (the file's real path)."""
    arm = d.arm_model
    if arm.mount_joint not in names[2:]:
        raise err(d, "arm_model.mount_joint", f"is {arm.mount_joint!r}; expected a DH row carrying a body, "
                  f"one of {names[2:]} (e.g. the heading {names[2]!r} for frame {{3}})")
    check_fixed_pose(d, arm.mount_pose, "arm_model.mount_pose")
    arm.resolved_packages = check_packages(d, arm.packages, arm.field)
    field = f"{arm.field}.file"
    path, _, arm.resolved_packages = resolve_model_file(d, field, arm.file, arm.resolved_packages)
    # What a description may read (drake_mm/io/file_access.py): the arm file, and below its meshes.
    with raising_as(DescriptionError):
        path = file_access.check_under_roots(path, d.source, arm_roots(d), field, arm.file)
    arm.resolved_locked = _locked_joints(d, arm, path)
    arm.path = str(path)


def arm_roots(d: RobotDescription) -> list[Path]:
    """The directories d's arm file and its meshes may lie in (drake_mm/io/file_access.py)."""
    return file_access.roots(d.source, models_dir(), d.arm_model.resolved_packages)


def check_packages(d: RobotDescription, packages: list, section: str) -> list[tuple[str, str]]:
    """`packages` (ArmPackage list of `section`: arm_model or robot_file) as (name, real directory), each checked."""
    pairs = []
    for i, package in enumerate(packages):
        f = f"{section}.packages[{i}]"
        if not package.name or package.name == PACKAGE_NAME:
            raise err(d, f"{f}.name", f"is {package.name!r}; expected the name in the file's package://NAME/ "
                      f"URLs (not {PACKAGE_NAME!r}, which is models/)")
        directory = Path(package.path)
        if not directory.is_absolute():
            directory = description_directory(d) / directory
        if not directory.is_dir():
            raise err(d, f"{f}.path", f"{package.path!r}: directory {str(directory)!r} does not exist; expected "
                      "the package's directory (absolute or relative to the description file)")
        pairs.append((package.name, str(directory.resolve())))
    return pairs


def _locked_joints(d: RobotDescription, arm: ArmModel, path: Path) -> list[tuple[str, float]]:
    """arm.locked_joints as (name, position in rad or m), the unit by the file's joint type."""
    try:
        types = read_joint_types(path)
    except ArmFileError as e:
        raise err(d, f"{arm.field}.file", f"{arm.file!r} {e}") from None
    movable = sorted(name for name, kind in types.items() if kind in MOVABLE_TYPES)
    pairs, seen = [], set()
    for i, lock in enumerate(arm.locked_joints):
        f = f"{arm.field}.locked_joints[{i}]"
        if lock.name in seen:
            raise err(d, f"{f}.name", f"{lock.name!r} is given twice; expected each joint once")
        if lock.name not in movable:
            raise err(d, f"{f}.name", f"is {lock.name!r}, not a revolute, continuous or prismatic joint of "
                      f"{arm.file!r}; expected one of {movable}")
        seen.add(lock.name)
        pairs.append((lock.name, locked_position(d, lock.position, types[lock.name], f"{f}.position")))
    return pairs


def locked_position(d: RobotDescription, position, joint_type: str, field: str) -> float:
    """A locked joint's position in m (a prismatic joint: length_unit) or rad (else: angle_unit)."""
    if joint_type != "prismatic":
        return angle(d, position, field)
    if isinstance(position, str):
        raise err(d, field, f"is {position!r}; expected a number in {d.length_unit}")
    lengths(d, position, field)
    return float(position) / LENGTH_UNITS[d.length_unit]

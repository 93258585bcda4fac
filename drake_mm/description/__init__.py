"""Robot descriptions as data: the dataclasses a description file is loaded into, its numbers
and units, the files it names, and the checks of its fields.

Knows no Drake plant, parser or system: `drake_mm.model.load_description` parses the files
a description names with Drake and returns the checked description.
"""

from drake_mm.description.types import (
    ANGLE_UNITS, BASE_CONSTRAINTS, BASE_KINDS, DH_CONVENTIONS, JOINT_TYPES, LENGTH_UNITS, PACKAGE_NAME,
    TASK_KINDS, Actuators, ArmFileNote, ArmModel, ArmPackage, Base, DescriptionError, DhJoint, Link,
    LockedJoint, RobotDescription, RobotFile, Task, TaskFrame, Visual, has_wheels)
from drake_mm.description.paths import bundled_robot_names, bundled_robot_path, resolve_robot_path
from drake_mm.description.values import parse_angle_expression, to_si
from drake_mm.description.checks import validate

__all__ = [
    "ANGLE_UNITS", "BASE_CONSTRAINTS", "BASE_KINDS", "DH_CONVENTIONS", "JOINT_TYPES", "LENGTH_UNITS",
    "PACKAGE_NAME", "TASK_KINDS", "Actuators", "ArmFileNote", "ArmModel", "ArmPackage", "Base",
    "DescriptionError", "DhJoint", "Link", "LockedJoint", "RobotDescription", "RobotFile", "Task", "TaskFrame",
    "Visual",
    "bundled_robot_names", "bundled_robot_path", "has_wheels", "parse_angle_expression", "resolve_robot_path",
    "to_si", "validate"
]

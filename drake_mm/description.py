"""Robot descriptions: the public names, from the modules that define them.

`from drake_mm.description import load_description, RobotDescription, DescriptionError`
keeps working as the description code is split by idea:

- description_types: the dataclasses (the file's schema), units and limits, DescriptionError
- description_paths: bundled robots, resolve_robot_path, the model files a description names
- description_values: angle expressions, lengths, fixed poses, to_si
- description_checks / description_arm: validate, the checks of the file's own fields
- robot_loader: load_description (which parses the files a description names with Drake)
- arm_file: configure_parser and the parsing of arm files into a plant

This module imports the loader, so it sits in the plant layer with it; code below
that layer imports description_types and its neighbours directly.
"""

from drake_mm.arm_file import configure_parser
from drake_mm.description_checks import validate
from drake_mm.description_paths import MODELS_DIR, bundled_robot_names, bundled_robot_path, resolve_robot_path
from drake_mm.description_types import (ANGLE_UNITS, BASE_CONSTRAINTS, BASE_KINDS, DH_CONVENTIONS, JOINT_TYPES,
                                        LENGTH_UNITS, PACKAGE_NAME, TASK_KINDS, Actuators, ArmFileNote, ArmModel,
                                        ArmPackage, Base, DescriptionError, DhJoint, Link, LockedJoint,
                                        RobotDescription, RobotFile, Task, Visual)
from drake_mm.description_values import parse_angle_expression, to_si
from drake_mm.errors import one_line_error
from drake_mm.robot_loader import load_description

__all__ = [
    "ANGLE_UNITS", "BASE_CONSTRAINTS", "BASE_KINDS", "DH_CONVENTIONS", "JOINT_TYPES", "LENGTH_UNITS", "MODELS_DIR",
    "PACKAGE_NAME", "TASK_KINDS", "Actuators", "ArmFileNote", "ArmModel", "ArmPackage", "Base", "DescriptionError",
    "DhJoint", "Link", "LockedJoint", "RobotDescription", "RobotFile", "Task", "Visual", "bundled_robot_names",
    "bundled_robot_path", "configure_parser", "load_description", "one_line_error", "parse_angle_expression",
    "resolve_robot_path", "to_si", "validate",
]

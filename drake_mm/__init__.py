"""drake_mm: wheeled mobile manipulators on Drake.

The whole robot is one stationary chain whose base joints carry nonholonomic
constraints (Salazar-Silva et al.). Start with `load_robot("paper_5dof")`.
"""

from drake_mm.description import DescriptionError, RobotDescription, load_description
from drake_mm.model import Robot, load_robot
from drake_mm.schema_check import InputError

__all__ = ["DescriptionError", "InputError", "Robot", "RobotDescription", "load_description", "load_robot"]

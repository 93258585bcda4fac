"""The paper's model (eq. 1-8) on Drake's MultibodyPlant: description files parsed by Drake, the
plants (PlanarJoint base or the literal DH chain), the base kinds' A(q), S(q), and the `Robot` API.
"""

from drake_mm.model.loader import load_description
from drake_mm.model.description_cache import cached_description
from drake_mm.model.arm_file import configure_parser
from drake_mm.model.plant_builder import RobotHandles, add_robot
from drake_mm.model.constraints import (
    CarLike, CustomConstraint, DifferentialDrive, Omnidirectional, make_base_constraint)
from drake_mm.model.plant_model import ModelAtState, PlantModel, scalar_type_of
from drake_mm.model.robot import Robot, load_robot

__all__ = [
    "CarLike", "CustomConstraint", "DifferentialDrive", "ModelAtState", "Omnidirectional", "PlantModel", "Robot",
    "RobotHandles", "add_robot", "cached_description", "configure_parser", "load_description", "load_robot",
    "make_base_constraint", "scalar_type_of"
]

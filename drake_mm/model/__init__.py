"""The paper's model (eq. 1-8) on Drake's MultibodyPlant: description files parsed by Drake, the
plants (PlanarJoint base or the literal DH chain), the base kinds' A(q), S(q), and the `Robot` API.
"""

from drake_mm.io.faces import lazy_names

# Each public name and the module that defines it, imported on first use (drake_mm/io/faces.py).
_NAMES = {
    "configure_parser": "drake_mm.model.arm_file",
    "CarLike": "drake_mm.model.constraints",
    "CustomConstraint": "drake_mm.model.constraints",
    "DifferentialDrive": "drake_mm.model.constraints",
    "Omnidirectional": "drake_mm.model.constraints",
    "make_base_constraint": "drake_mm.model.constraints",
    "cached_description": "drake_mm.model.description_cache",
    "load_description": "drake_mm.model.loader",
    "RobotHandles": "drake_mm.model.plant_builder",
    "add_robot": "drake_mm.model.plant_builder",
    "ModelAtState": "drake_mm.model.plant_model",
    "PlantModel": "drake_mm.model.plant_model",
    "scalar_type_of": "drake_mm.model.plant_model",
    "Robot": "drake_mm.model.robot",
    "load_robot": "drake_mm.model.robot",
}
__getattr__, __dir__ = lazy_names(__name__, _NAMES)
__all__ = sorted(_NAMES)

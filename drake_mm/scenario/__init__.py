"""Scenarios: what to simulate, as data (Drake's typed YAML, two passes), and their checks.

The controllers', the contact plant's and the model mismatch's settings are data here too;
drake_mm.systems builds its LeafSystems from them.
"""

from drake_mm.scenario.config import ReferenceConfig, Scenario, ScenarioError, ScenarioWarning
from drake_mm.scenario.contact_config import ContactConfig, FrictionConfig
from drake_mm.scenario.controller_config import (
    ControllerConfig, DampedLeastSquaresConfig, NullSpaceConfig, PriorityTask, per_coordinate)
from drake_mm.scenario.loading import (
    bundled_scenario_names, load_scenario, merge_scenario_text, resolve_scenario_path)
from drake_mm.scenario.mismatch_config import ModelMismatch
from drake_mm.scenario.reach import warn_if_goal_looks_unreachable
from drake_mm.scenario.validation import validate_scenario

__all__ = [
    "ContactConfig", "ControllerConfig", "DampedLeastSquaresConfig", "FrictionConfig", "ModelMismatch",
    "NullSpaceConfig", "PriorityTask", "ReferenceConfig", "Scenario", "ScenarioError", "ScenarioWarning",
    "bundled_scenario_names", "load_scenario", "merge_scenario_text", "per_coordinate", "resolve_scenario_path",
    "validate_scenario", "warn_if_goal_looks_unreachable"
]

"""Scenarios: what to simulate, as data (Drake's typed YAML, two passes), and their checks.
"""

from drake_mm.scenario.config import ReferenceConfig, Scenario, ScenarioError, ScenarioWarning
from drake_mm.scenario.loading import (
    bundled_scenario_names, load_scenario, merge_scenario_text, resolve_scenario_path)
from drake_mm.scenario.validation import validate_scenario

__all__ = [
    "ReferenceConfig", "Scenario", "ScenarioError", "ScenarioWarning", "bundled_scenario_names", "load_scenario",
    "merge_scenario_text", "resolve_scenario_path", "validate_scenario"
]

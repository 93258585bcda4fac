"""Scenarios: what to simulate, as data (Drake's typed YAML, two passes).

A scenario file is loaded into `Scenario`, then `--scenario_text` YAML is
merged on top of it, as drake/examples/hardware_sim does. Bundled scenarios
live in `diagrams/<name>.yaml`. The dataclasses are in scenario_config, the
checks in scenario_validation and the reach warning in scenario_reach; this
module loads, merges and copies, and re-exports their public names.
"""

import copy
import dataclasses
from pathlib import Path

from drake_mm.description.paths import bundled_robot_names
from drake_mm.io.errors import raising_as
from drake_mm.io.resources import diagrams_dir, names_a_path, resolve_bundled_or_path
from drake_mm.scenario.config import (FORMULATIONS, REFERENCE_KINDS, ReferenceConfig, Scenario,  # noqa: F401
                                      ScenarioError, ScenarioWarning)
from drake_mm.scenario.reach import REACH_FIELDS, warn_if_goal_looks_unreachable
from drake_mm.scenario.validation import task_size_of, validate_scenario  # noqa: F401 (re-exported)
from drake_mm.io.typed_yaml import load_typed
from drake_mm.io.yaml_input import read_input_file, read_untyped

DIAGRAMS_DIR = diagrams_dir()   # diagrams/ in a checkout, drake_mm.diagrams when installed


def bundled_scenario_names() -> list[str]:
    return sorted(p.stem for p in DIAGRAMS_DIR.glob("*.yaml") if not p.stem.startswith("sweep_"))   # sweep files


def resolve_scenario_path(name_or_path: str | Path) -> Path:
    """A bundled scenario's name ('paper_5dof') or a path to a scenario file."""
    return resolve_bundled_or_path(name_or_path, DIAGRAMS_DIR, bundled_scenario_names, "scenario", ScenarioError)


def _merge(text: str, source: str, defaults: Scenario) -> Scenario:
    """`text` merged over `defaults` by Drake's typed loader (an empty text: `defaults`)."""
    return load_typed(Scenario, text, source, ScenarioError, "a scenario like diagrams/paper_5dof.yaml", defaults)


def target_kind(target: str) -> str:
    """'scenario' or 'robot': what `drake-mm simulate/teleop TARGET` names.

    A bundled name is a scenario if there is one of that name (its q0, gains and
    formulation), else a robot; a file is a robot description if it has a DH table
    (`joints`) or points at a whole-robot file (`robot_file`), else a scenario.

    Raises:
        ScenarioError naming TARGET if it is neither.
    """
    text = str(target)
    if not names_a_path(text):
        if text in bundled_scenario_names():
            return "scenario"
        if text in bundled_robot_names():
            return "robot"
        raise ScenarioError(text, "", f"is neither a file nor a bundled scenario {bundled_scenario_names()} or robot "
                            f"{bundled_robot_names()}; expected one of them or a path")
    if not Path(text).is_file():
        raise ScenarioError(text, "", "file does not exist; expected a scenario or robot description .yaml")
    data = read_untyped(read_input_file(Path(text), "scenario or robot description"), text)
    return "robot" if isinstance(data, dict) and ("joints" in data or "robot_file" in data) else "scenario"


def load_scenario(name_or_path: str | Path | None = None, scenario_text: str = "") -> Scenario:
    """Loads a scenario file (or the defaults), then merges `scenario_text` on top.

    Each pass is validated against its robot, so an error names the part that
    introduced it: the file, or "--scenario_text". A goal that looks out of reach
    is a ScenarioWarning (once, after both passes), not an error.

    Raises:
        ScenarioError (or DescriptionError for its robot) naming the file and the field.
    """
    scenario = Scenario()
    warn_source = None   # the pass that last set what the reach warning looks at
    with raising_as(ScenarioError):
        if name_or_path is not None:
            path = resolve_scenario_path(name_or_path)
            scenario = _merge(read_input_file(path, "scenario .yaml"), str(path), scenario)
            scenario.source = warn_source = str(path)
            _resolve_robot_relative_to(scenario, path)
            validate_scenario(scenario)
        if scenario_text:
            file_source = scenario.source
            scenario = _merge(scenario_text, "--scenario_text", scenario)
            scenario.source = "--scenario_text"
            validate_scenario(scenario)
            data = read_untyped(scenario_text, "--scenario_text")
            if warn_source is None or (isinstance(data, dict) and set(data) & REACH_FIELDS):
                warn_source = "--scenario_text"
            scenario.source = file_source
        warn_if_goal_looks_unreachable(scenario, warn_source)
    return scenario


def _resolve_robot_relative_to(scenario: Scenario, path: Path) -> None:
    """A robot path in a scenario file is relative to that file, as a user would expect."""
    for holder in (scenario, scenario.model_mismatch):
        robot = holder.robot
        if robot is None:
            continue
        if ("/" in robot or robot.endswith((".yaml", ".yml"))) and not Path(robot).is_absolute():
            candidate = path.parent / robot
            if candidate.is_file():
                holder.robot = str(candidate)


def merge_scenario_text(scenario: Scenario, text: str, source: str = "--scenario_text") -> Scenario:
    """A copy of a loaded scenario with `text` merged on top and validated (as load_scenario's
    second pass, without re-reading the file). Warnings are load_scenario's business."""
    with raising_as(ScenarioError):
        file_source = scenario.source
        merged = _merge(text, source, copy.deepcopy(scenario))
        merged.source = source
        validate_scenario(merged)
        merged.source = file_source
    return merged


def with_overrides(scenario: Scenario, **fields) -> Scenario:
    """A copy with top-level fields replaced; the original is never mutated."""
    return dataclasses.replace(copy.deepcopy(scenario), **fields)


__all__ = ["Scenario", "ReferenceConfig", "ScenarioError", "ScenarioWarning", "load_scenario", "validate_scenario",
           "warn_if_goal_looks_unreachable", "with_overrides", "merge_scenario_text", "target_kind",
           "bundled_scenario_names", "resolve_scenario_path", "task_size_of"]

"""Scenarios: what to simulate, as data (Drake's typed YAML, two passes).

A scenario file is loaded into `Scenario`, then `--scenario_text` YAML is
merged on top of it, as drake/examples/hardware_sim does. Bundled scenarios
live in `diagrams/<name>.yaml`. The dataclasses are in scenario.config (and the
controllers', contact's and mismatch's settings beside it), the checks in
scenario.validation and the reach warning in scenario.reach; this module loads,
merges and copies. Each pass gives a new Scenario: nothing here mutates one it was given.
"""

import copy
import dataclasses
from pathlib import Path

from drake_mm.description.paths import bundled_robot_names
from drake_mm.io.errors import raising_as
from drake_mm.io.resources import diagrams_dir, names_a_path, resolve_bundled_or_path
from drake_mm.scenario.config import Scenario, ScenarioError, integrator_for_formulation
from drake_mm.scenario.reach import REACH_FIELDS
from drake_mm.scenario.validation import validate_scenario
from drake_mm.io.typed_yaml import load_typed
from drake_mm.io.yaml_input import read_input_file, read_untyped


def bundled_scenario_names() -> list[str]:
    # diagrams/ in a checkout, drake_mm.diagrams when installed; sweep_*.yaml are sweep files
    return sorted(p.stem for p in diagrams_dir().glob("*.yaml") if not p.stem.startswith("sweep_"))


def resolve_scenario_path(name_or_path: str | Path) -> Path:
    """A bundled scenario's name ('paper_5dof') or a path to a scenario file."""
    return resolve_bundled_or_path(name_or_path, diagrams_dir(), bundled_scenario_names, "scenario", ScenarioError)


def _merge(text: str, source: str, defaults: Scenario) -> Scenario:
    """`text` merged over `defaults` by Drake's typed loader: a new Scenario (an empty text: `defaults`),
    with its formulation's integrator if neither sets one (config.integrator_for_formulation)."""
    loaded = load_typed(Scenario, text, source, ScenarioError, "a scenario like diagrams/paper_5dof.yaml", defaults)
    loaded = copy.deepcopy(loaded) if loaded is defaults else loaded   # Drake's loader copies `defaults` itself
    data = read_untyped(text, source) if text.strip() else None
    config = data.get("simulator_config") if isinstance(data, dict) else None
    sets = isinstance(config, dict) and bool({"integration_scheme", "accuracy"} & set(config))
    return integrator_for_formulation(defaults, loaded, sets)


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

    The result is validated against its robot once; an error names the part that introduced
    it: the file (if the file alone is invalid), else "--scenario_text". Whether the goal looks
    out of reach is checked where the robot's kinematics exist, when the station is built
    (scenario.reach), and warned about naming the pass that set the goal.

    Raises:
        ScenarioError (or DescriptionError for its robot) naming the file and the field.
    """
    with raising_as(ScenarioError):
        scenario = Scenario()
        if name_or_path is not None:
            path = resolve_scenario_path(name_or_path)
            scenario = _merge(read_input_file(path, "scenario .yaml"), str(path), scenario)
            scenario = dataclasses.replace(_with_robot_relative_to(scenario, path), source=str(path),
                                           reach_source=str(path))
        if not scenario_text:
            validate_scenario(scenario)
            return scenario
        merged = _merged_text(scenario, scenario_text, "--scenario_text")
        try:
            validate_scenario(merged, "--scenario_text")
        except ScenarioError:
            if name_or_path is not None:
                validate_scenario(scenario)   # the file's own error first, as a user reads them
            raise
    return merged


def _merged_text(scenario: Scenario, text: str, source: str) -> Scenario:
    """`text` merged over `scenario` (a new Scenario that keeps its file as `source`); the reach
    warning names `source` if the text sets what it reads, or if there is no file."""
    merged = _merge(text, source, scenario)
    data = read_untyped(text, source)
    sets_reach = isinstance(data, dict) and bool(set(data) & REACH_FIELDS)
    reach_source = source if sets_reach or scenario.reach_source is None else scenario.reach_source
    return dataclasses.replace(merged, source=scenario.source, reach_source=reach_source)


def _with_robot_relative_to(scenario: Scenario, path: Path) -> Scenario:
    """A robot path in a scenario file is relative to that file, as a user would expect (a new Scenario)."""
    def resolved(robot):
        if robot is None or not ("/" in robot or robot.endswith((".yaml", ".yml"))) or Path(robot).is_absolute():
            return robot
        candidate = path.parent / robot
        return str(candidate) if candidate.is_file() else robot
    return dataclasses.replace(scenario, robot=resolved(scenario.robot), model_mismatch=dataclasses.replace(
        scenario.model_mismatch, robot=resolved(scenario.model_mismatch.robot)))


def merge_scenario_text(scenario: Scenario, text: str, source: str = "--scenario_text") -> Scenario:
    """A new scenario: `text` merged over a loaded one and validated (load_scenario's second pass,
    without re-reading the file); an error names `source`. `scenario` is left as it was."""
    with raising_as(ScenarioError):
        merged = _merged_text(scenario, text, source)
        validate_scenario(merged, source)
    return merged


def with_overrides(scenario: Scenario, **fields) -> Scenario:
    """A copy with top-level fields replaced; the original is never mutated."""
    return dataclasses.replace(copy.deepcopy(scenario), **fields)


__all__ = ["load_scenario", "with_overrides", "merge_scenario_text", "target_kind", "bundled_scenario_names",
           "resolve_scenario_path"]

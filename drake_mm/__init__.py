"""drake_mm: wheeled mobile manipulators on Drake.

The whole robot is one stationary chain whose base joints carry nonholonomic
constraints (Salazar-Silva et al.). Start with `load_robot("paper_5dof")` for the
model, or `run_scenario(load_scenario("paper_5dof"), "out/run")` for a closed-loop run
(`make_station` gives the robot's Drake diagram, `build_closed_loop` the whole loop).
"""

from drake_mm.io.faces import lazy_names

# Each public name and the module that defines it, imported on first use (drake_mm/io/faces.py).
_NAMES = {
    "DescriptionError": "drake_mm.description.types",
    "RobotDescription": "drake_mm.description.types",
    "InputError": "drake_mm.io.errors",
    "load_description": "drake_mm.model.loader",
    "Robot": "drake_mm.model.robot",
    "load_robot": "drake_mm.model.robot",
    "Scenario": "drake_mm.scenario.config",
    "ScenarioError": "drake_mm.scenario.config",
    "load_scenario": "drake_mm.scenario.loading",
    "RunResult": "drake_mm.sim.run",
    "run_closed_loop": "drake_mm.sim.run",
    "run_scenario": "drake_mm.sim.run",
    "ClosedLoop": "drake_mm.station.closed_loop",
    "build_closed_loop": "drake_mm.station.closed_loop",
    "make_controller": "drake_mm.station.closed_loop",
    "StationDiagram": "drake_mm.station.station",
    "make_station": "drake_mm.station.station",
}
__getattr__, __dir__ = lazy_names(__name__, _NAMES)
__all__ = sorted(_NAMES)

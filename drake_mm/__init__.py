"""drake_mm: wheeled mobile manipulators on Drake.

The whole robot is one stationary chain whose base joints carry nonholonomic
constraints (Salazar-Silva et al.). Start with `load_robot("paper_5dof")` for the
model, or `run_scenario(load_scenario("paper_5dof"), "out/run")` for a closed-loop run
(`make_station` gives the robot's Drake diagram, `build_closed_loop` the whole loop).
"""

from drake_mm.description.types import DescriptionError, RobotDescription
from drake_mm.model.loader import load_description
from drake_mm.model.robot import Robot, load_robot
from drake_mm.scenario.config import Scenario, ScenarioError
from drake_mm.scenario.loading import load_scenario
from drake_mm.io.errors import InputError
from drake_mm.sim.run import RunResult, run_closed_loop, run_scenario
from drake_mm.station.closed_loop import ClosedLoop, build_closed_loop, make_controller
from drake_mm.station.station import StationDiagram, make_station

__all__ = ["ClosedLoop", "DescriptionError", "InputError", "Robot", "RobotDescription", "RunResult", "Scenario",
           "ScenarioError", "StationDiagram", "build_closed_loop", "load_description", "load_robot", "load_scenario",
           "make_controller", "make_station", "run_closed_loop", "run_scenario"]

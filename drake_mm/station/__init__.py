"""The station (a scenario's robot and physics as a Drake Diagram) and the closed loop around it.
"""

from drake_mm.station.closed_loop import ClosedLoop, build_closed_loop, make_controller, make_reference
from drake_mm.station.formulations import Contact, Formulation, Projection, Reduced, formulation_of
from drake_mm.station.station import StationDiagram, make_station

__all__ = [
    "ClosedLoop", "Contact", "Formulation", "Projection", "Reduced", "StationDiagram", "build_closed_loop",
    "formulation_of", "make_controller", "make_reference", "make_station",
]

"""One scenario wired into one Drake diagram.
"""

from drake_mm.station.builder import Station, build_station, set_initial_state

__all__ = [
    "Station", "build_station", "set_initial_state"
]

"""Running a station on Drake's Simulator: the monitor, the per-step log, how a run ends, the
summary, and the files a run leaves behind.
"""

from drake_mm.sim.simulator import RunMonitor, advance, prepare_simulator
from drake_mm.sim.run import RunResult, run_closed_loop, run_scenario

__all__ = [
    "RunMonitor", "RunResult", "advance", "prepare_simulator", "run_closed_loop", "run_scenario"
]

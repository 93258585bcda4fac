"""Sweeps: many scenarios from one (a grid, random draws), run locally or on Dask, into one table."""

from drake_mm.sweep.executors import SchedulerLost
from drake_mm.sweep.overrides import base_scenario
from drake_mm.sweep.runner import SweepInterrupted, run_sweep
from drake_mm.sweep.runs import RunSpec, scenario_for
from drake_mm.sweep.spec import Distribution, SweepError, SweepSpec, load_sweep
from drake_mm.sweep.table import load_table, read_rows

__all__ = ["Distribution", "RunSpec", "SchedulerLost", "SweepError", "SweepInterrupted", "SweepSpec", "base_scenario", "load_sweep",
           "load_table", "read_rows", "run_sweep", "scenario_for"]

"""What users see, never changing the numbers: Meshcat on localhost, the robot drawn live and
in replay.html, and the plots of a run.
"""

from drake_mm.viz.meshcat import MeshcatStartError, start_meshcat
from drake_mm.viz.viewer import RobotView
from drake_mm.viz.plots import write_plots
from drake_mm.viz.plot_data import RunData, load_run

__all__ = [
    "MeshcatStartError", "RobotView", "RunData", "load_run", "start_meshcat", "write_plots"
]

"""The model in closed form (`drake-mm model`): the PlantModel code on Drake's symbolic plant,
read into canonical trigonometric series, and printed as text, LaTeX or JSON.
"""

from drake_mm.symbolic.closed_form import ClosedFormModel
from drake_mm.symbolic.trig_series import TrigSeries
from drake_mm.symbolic.printing import as_json, format_latex, format_report

__all__ = [
    "ClosedFormModel", "TrigSeries", "as_json", "format_latex", "format_report"
]

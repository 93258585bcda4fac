"""Input guards and outputs: the one bad-input error, YAML read safely and typed, where the bundled
data is, what a description may read, atomic writes and the output lock, Ctrl-C / SIGTERM.

Knows no Drake plant, parser or system.
"""

from drake_mm.io.errors import InputError, one_line, one_line_error, raising_as
from drake_mm.io.yaml_input import read_input_file, read_untyped
from drake_mm.io.typed_yaml import load_typed, require_finite
from drake_mm.io.resources import diagrams_dir, models_dir
from drake_mm.io.atomic_io import OutputDir, OutputError, write_bytes, write_text

__all__ = [
    "InputError", "OutputDir", "OutputError", "diagrams_dir", "load_typed", "models_dir", "one_line",
    "one_line_error", "raising_as", "read_input_file", "read_untyped", "require_finite", "write_bytes",
    "write_text"
]

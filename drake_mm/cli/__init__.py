"""`drake-mm` and its commands.
"""

from drake_mm.cli.app import main

__all__ = [
    "main"
]

"""Benchmarks and the independent peers they and the tests compare drake_mm with.

Beside the product, not in it: they need the `bench` extra (Pinocchio, SciPy), and no
module of `drake_mm/` imports them; `drake-mm bench` reaches them only when it runs.
Installed as `drake_mm.benchmarks` (pyproject.toml maps this folder, as it maps models/
and diagrams/): the wheel ships it, and an editable install of a checkout (setup.sh)
finds it here.
"""

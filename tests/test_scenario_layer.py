"""The scenario layer on its own: loading and validating every bundled scenario needs no layer above it.

Measured in a fresh interpreter (sys.modules is the process's, so a test process that has
imported the station already would see it). drake_mm/__init__.py, the package's face, imports
every layer for `from drake_mm import run_scenario`; the probe enters the package without
running that face, so what it sees is what the scenario layer itself imports.

What it does import, honestly: the model layer, whose loader parses a description's URDF and
SDFormat files with Drake (a robot_file robot's size is in its URDF), and through the model
layer's face its kernels (numba) and Drake's MultibodyPlant; SimulatorConfig brings
pydrake.systems.framework. What it must not: a LeafSystem module of ours, the station, the
simulator, and a Robot built while loading (the reach warning takes the station's).
"""

import json
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import imported_modules
from test_architecture import LAYERS

ROOT = Path(__file__).resolve().parents[1]

PROBE = """
import json, sys, types
package = types.ModuleType("drake_mm")   # the package, without running its face
package.__path__ = [sys.argv[1] + "/drake_mm"]
sys.modules["drake_mm"] = package
from drake_mm.model import robot
built = []
init = robot.Robot.__init__
robot.Robot.__init__ = lambda self, *a, **k: (built.append(1), init(self, *a, **k))[1]
from drake_mm.scenario import bundled_scenario_names, load_scenario
names = bundled_scenario_names()
for name in names:
    load_scenario(name)
    load_scenario(name, "{duration: 1.0}")
print(json.dumps({"names": names, "robots_built": len(built), "modules": sorted(sys.modules)}))
"""


def test_loading_every_bundled_scenario_imports_no_layer_above_scenario_and_builds_no_robot():
    run = subprocess.run([sys.executable, "-c", PROBE, str(ROOT)], capture_output=True, text=True, timeout=300,
                         cwd=ROOT)
    assert run.returncode == 0, run.stderr[-3000:]
    seen = json.loads(run.stdout.splitlines()[-1])
    assert "paper_5dof" in seen["names"] and len(seen["names"]) >= 5
    above = LAYERS[LAYERS.index("scenario") + 1:]
    upper = sorted(m for m in seen["modules"] if m.split(".")[0] == "drake_mm" and len(m.split(".")) > 1
                   and m.split(".")[1] in above)
    assert upper == [], f"the scenario layer imports layers above it: {upper}"
    assert seen["robots_built"] == 0
    assert "drake_mm.scenario.validation" in seen["modules"]   # the probe did load and validate


# What a scenario module may name itself: Drake's config structs and the integrators' names, the
# description layer, and of the model layer only the cached loader and the mismatch it applies.
ALLOWED_DRAKE = ("pydrake.systems.analysis", "pydrake.common")
ALLOWED_MODEL = ("drake_mm.model.description_cache", "drake_mm.model.mismatch")


@pytest.mark.parametrize("path", sorted((ROOT / "drake_mm" / "scenario").glob("*.py")), ids=lambda p: p.stem)
def test_a_scenario_module_names_no_plant_system_or_kernel(path):
    named = set(imported_modules(path))
    drake = sorted(m for m in named if m.startswith("pydrake") and not m.startswith(ALLOWED_DRAKE))
    ours = sorted(m for m in named if m.startswith("drake_mm.") and m.split(".")[1] not in ("io", "description",
                                                                                            "scenario")
                  and not m.startswith(ALLOWED_MODEL))
    assert not drake and not ours and "numba" not in named, f"{path.name} imports {drake + ours}"

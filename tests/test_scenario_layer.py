"""The scenario layer on its own: loading and validating every bundled scenario needs no layer above it.

Measured in a fresh interpreter (sys.modules is the process's, so a test process that has
imported the station already would see it), through `import drake_mm` as a user would: the
package's face and the model layer's face import their names on first use (drake_mm/io/faces.py).

What it does import, honestly: the model layer's loader, which parses a description's URDF and
SDFormat files with Drake and checks its inertias on a MultibodyPlant (a robot_file robot's size
is in its URDF); SimulatorConfig brings pydrake.systems.framework. What it must not: the numba
kernels, a LeafSystem module of ours, the station, the simulator, and a Robot built while loading
(the reach warning takes the station's).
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
import json, sys
sys.path.insert(0, sys.argv[1])
from drake_mm.scenario import bundled_scenario_names, load_scenario
names = bundled_scenario_names()
for name in names:
    load_scenario(name)
    load_scenario(name, "{duration: 1.0}")
print(json.dumps({"names": names, "modules": sorted(sys.modules)}))
"""


def test_loading_every_bundled_scenario_imports_no_layer_above_scenario_no_kernel_and_builds_no_robot():
    run = subprocess.run([sys.executable, "-c", PROBE, str(ROOT)], capture_output=True, text=True, timeout=300,
                         cwd=ROOT)
    assert run.returncode == 0, run.stderr[-3000:]
    seen = json.loads(run.stdout.splitlines()[-1])
    assert "paper_5dof" in seen["names"] and len(seen["names"]) >= 5
    above = LAYERS[LAYERS.index("scenario") + 1:]
    upper = sorted(m for m in seen["modules"] if m.split(".")[0] == "drake_mm" and len(m.split(".")) > 1
                   and m.split(".")[1] in above)
    assert upper == [], f"the scenario layer imports layers above it: {upper}"
    # No Robot built: its module was never even imported; nor the kernels.
    assert not {"drake_mm.model.robot", "drake_mm.kernels", "numba"} & set(seen["modules"])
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

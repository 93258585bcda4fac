"""The description layer reads and checks files and builds no plant: its modules import only
foundation modules and each other, and no Drake system, parser or plant.

What needs Drake's parser (an arm file's joints and meshes, a whole-robot file's wheels, the
moved inertias) lives in the plant layer (robot_loader, arm_model_check, robot_file), which
`drake_mm.description` re-exports for its users.
"""

import ast
from pathlib import Path

import pytest

import drake_mm

PACKAGE = Path(drake_mm.__file__).parent
FOUNDATION = {"errors", "yaml_input", "resources", "file_access", "model_file_text"}
DESCRIPTION = {"schema_check", "description_types", "description_values", "description_paths",
               "description_arm", "description_checks"}
# Drake modules that build or parse plants and diagrams.
DRAKE_SYSTEMS = ("pydrake.multibody.plant", "pydrake.multibody.parsing", "pydrake.systems", "pydrake.geometry",
                 "pydrake.all")


def _imports(module: str) -> set[str]:
    """Every module `module` imports, at the top or inside functions."""
    names = set()
    for node in ast.walk(ast.parse((PACKAGE / f"{module}.py").read_text())):
        if isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
            names.update(f"{node.module}.{a.name}" for a in node.names if node.module == "drake_mm")
        elif isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
    return names


@pytest.mark.parametrize("module", sorted(FOUNDATION | DESCRIPTION))
def test_description_layer_imports_only_downwards_and_no_drake_systems(module):
    allowed = FOUNDATION if module in FOUNDATION else FOUNDATION | DESCRIPTION
    imports = _imports(module)
    ours = {name.split(".")[1] for name in imports if name.startswith("drake_mm.")}
    assert ours <= allowed, f"{module} imports {sorted(ours - allowed)} from a layer above"
    systems = sorted(name for name in imports if name.startswith(DRAKE_SYSTEMS))
    assert not systems, f"{module} imports {systems}"


def test_the_public_names_stay_in_drake_mm_description():
    from drake_mm import description
    for name in ("load_description", "RobotDescription", "DescriptionError", "resolve_robot_path",
                 "bundled_robot_names", "bundled_robot_path", "validate", "MODELS_DIR", "ArmFileNote",
                 "configure_parser", "to_si", "parse_angle_expression"):
        assert hasattr(description, name), name

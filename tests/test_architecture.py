"""The package's layers: every module imports only from its own layer or lower ones, with no cycles.

Read from the source (imports at module level and inside functions alike), so a lazy import
cannot hide an upward dependency. The table is the README's layout table; a new module must be
placed in it.
"""

import ast
import importlib
import pathlib

import pytest
from conftest import imported_modules

PACKAGE = pathlib.Path(__file__).resolve().parent.parent / "drake_mm"
MAX_MODULE_LINES = 360   # "no module over ~350 lines": one idea a module

# Lowest first. A module may import its own layer and the ones before it.
LAYERS = {
    "foundation": ["errors", "resources", "file_access", "yaml_input", "model_file_text", "atomic_io", "interrupts",
                   "dh", "trig_series", "trig_factoring", "actuator_limits", "kernels_cache", "kernels_linalg",
                   "kernels_orientation", "kernels_base_kinds", "kernels_task", "kernels_dynamics", "kernels_control",
                   "kernels"],
    "description": ["schema_check", "description_types", "description_paths", "description_values",
                    "description_checks", "description_arm"],
    "plant": ["arm_file", "arm_model_check", "plant_builder", "robot_file", "robot_loader", "description",
              "description_cache", "constraints", "wheel_rolling"],
    "model": ["plant_model", "model", "closed_form", "closed_form_print"],
    "systems": ["leaf_system", "plant_cache", "model_evaluator", "controllers", "controller_defaults", "task_priority",
                "priority_tasks", "projection", "reduced_plant", "references", "mismatch", "contact_plant", "run_log",
                "run_overlays", "viewer"],
    "station": ["scenario_config", "scenario_validation", "scenario_reach", "scenario", "station"],
    "simulate": ["meshcat_setup", "simulate", "run_outcome", "run_summary"],
    "outputs": ["plot_data", "plot_figures", "plots", "results", "run", "sweep_plots"],
    "cli": ["cli_simulate", "cli_plot", "teleop", "sweep_spec", "sweep_overrides", "sweep_runs", "sweep_table",
            "sweep_executors", "sweep", "cli"],
}
FACADE = "__init__"   # the package's public names: above every layer


def _modules() -> dict[str, pathlib.Path]:
    return {p.stem: p for p in sorted(PACKAGE.glob("*.py"))}


def _layer_of(module: str) -> int:
    names = list(LAYERS)
    for k, layer in enumerate(names):
        if module in LAYERS[layer]:
            return k
    raise KeyError(module)


def _imports(path: pathlib.Path) -> set[str]:
    """drake_mm modules that `path` imports, anywhere in the file."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.ImportFrom):
            module = node.module or ""
            if node.level == 0 and not (module == "drake_mm" or module.startswith("drake_mm.")):
                continue
            parts = module.split(".")[1:] if node.level == 0 else module.split(".") if module else []
            if parts and parts[0]:
                found.add(parts[0])
            else:
                found.update(a.name for a in node.names)   # from drake_mm import scenario
        elif isinstance(node, ast.Import):
            found.update(a.name.split(".")[1] for a in node.names if a.name.startswith("drake_mm."))
    return found - {path.stem}


def _graph() -> dict[str, set[str]]:
    modules = _modules()
    return {m: _imports(p) & set(modules) for m, p in modules.items() if m != FACADE}


def test_every_module_has_a_layer():
    unplaced = [m for m in _modules() if m != FACADE and not _safe_layer(m)]
    assert not unplaced, f"place these modules in a layer of LAYERS (and the README's layout table): {unplaced}"


def _safe_layer(m):
    try:
        _layer_of(m)
        return True
    except KeyError:
        return False


def test_imports_go_down_the_layers():
    names = list(LAYERS)
    upward = [f"{m} ({names[_layer_of(m)]}) imports {d} ({names[_layer_of(d)]})"
              for m, deps in _graph().items() if _safe_layer(m)
              for d in sorted(deps) if _safe_layer(d) and _layer_of(d) > _layer_of(m)]
    assert not upward, "upward imports:\n" + "\n".join(upward)


def test_no_import_cycles():
    graph = _graph()
    state, cycles = {}, []

    def visit(m, stack):
        state[m] = "open"
        for d in sorted(graph[m]):
            if state.get(d) == "open":
                cycles.append(" -> ".join(stack[stack.index(d):] + [d]))
            elif d not in state:
                visit(d, stack + [d])
        state[m] = "done"

    for m in sorted(graph):
        if m not in state:
            visit(m, [m])
    assert not cycles, "import cycles:\n" + "\n".join(cycles)


def test_modules_stay_small():
    big = {m: n for m, p in _modules().items() if (n := len(p.read_text().splitlines())) > MAX_MODULE_LINES}
    assert not big, f"split these modules by idea (lines): {big}"


# Drake modules that build or parse plants and diagrams: the layers that read files know none of them.
DRAKE_SYSTEMS = ("pydrake.multibody.plant", "pydrake.multibody.parsing", "pydrake.systems", "pydrake.geometry",
                 "pydrake.all")


@pytest.mark.parametrize("module", LAYERS["foundation"] + LAYERS["description"])
def test_the_file_reading_layers_build_no_plant(module):
    systems = sorted(m for m in imported_modules(PACKAGE / f"{module}.py") if m.startswith(DRAKE_SYSTEMS))
    assert not systems, f"{module} imports {systems}: Drake's parser and plants belong to the plant layer"


# Modules split by idea whose old public names users import from one place.
FACADES = {
    "description": ("load_description", "RobotDescription", "DescriptionError", "resolve_robot_path",
                    "bundled_robot_names", "bundled_robot_path", "validate", "MODELS_DIR", "ArmFileNote",
                    "configure_parser", "to_si", "parse_angle_expression"),
    "scenario": ("load_scenario", "Scenario", "ScenarioError", "validate_scenario", "with_overrides",
                 "merge_scenario_text", "target_kind", "bundled_scenario_names", "resolve_scenario_path"),
    "sweep": ("load_sweep", "run_sweep", "SweepSpec", "load_table"),
    "kernels": ("run", "warm_up", "compiled_this_process", "svd_rows", "resolved_acceleration"),
    "model": ("Robot", "load_robot", "PlantModel", "ModelAtState", "ModelTerms", "ModelValues", "wrap_angle"),
    "model_evaluator": ("ModelAtStateEvaluator", "ModelAtStateInput", "ModelEvaluator", "ModelValuesInput"),
    "controllers": ("ReducedInverseDynamicsController", "InverseDynamicsController", "ResolvedAccelerationController"),
}


@pytest.mark.parametrize("module", sorted(FACADES))
def test_split_modules_keep_their_public_names(module):
    facade = importlib.import_module(f"drake_mm.{module}")
    missing = [name for name in FACADES[module] if not hasattr(facade, name)]
    assert not missing, f"drake_mm.{module} lost {missing}"


@pytest.mark.parametrize("source, expected", [
    ("from drake_mm.scenario import load_scenario\n", {"scenario"}),
    ("def f():\n    from drake_mm import station\n", {"station"}),
    ("from . import model\nfrom .kernels import run\n", {"model", "kernels"}),
    ("import drake_mm.viewer as v\nimport numpy\n", {"viewer"}),
])
def test_the_import_reader_sees_every_form(tmp_path, source, expected):
    path = tmp_path / "probe.py"
    path.write_text(source)
    assert _imports(path) == expected


def test_the_readme_layout_table_is_this_table():
    readme = (PACKAGE.parent / "README.md").read_text()
    layout = readme[readme.index("## Layout"):]
    shown = {}
    for line in layout.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 3 and cells[0] in LAYERS:
            shown.setdefault(cells[0], set()).update(c.strip("` ") for c in cells[1].split(","))
    assert shown == {layer: set(modules) for layer, modules in LAYERS.items()}

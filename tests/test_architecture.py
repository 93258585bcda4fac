"""The package's layers are its subpackages: a module imports only its own layer or lower ones, with no cycles.

Read from the source (imports at module level and inside functions alike), so a lazy import
cannot hide an upward dependency. The order is the README's layout table; a new subpackage
must be placed in it, and no module sits beside them at the top of the package.
"""

import ast
import pathlib

import pytest
from conftest import imported_modules

PACKAGE = pathlib.Path(__file__).resolve().parent.parent / "drake_mm"

# Lowest first. A module may import its own layer and the ones before it.
LAYERS = ["io", "kernels", "description", "model", "scenario", "symbolic", "systems", "viz", "station", "sim",
          "sweep", "cli"]
BESIDE = ("drake_mm.benchmarks", "drake_mm.models", "drake_mm.diagrams")   # installed beside the library, not in it


def _modules() -> dict[str, pathlib.Path]:
    """Dotted name → file of every module of the package (a subpackage's face is `drake_mm.<layer>`)."""
    found = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
        found[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return found


def _resolve(name: str, modules) -> str | None:
    """The package module that an imported dotted name refers to (a name inside a module: that module)."""
    while name and name not in modules:
        name = name.rpartition(".")[0]
    return name or None


def _imports(path: pathlib.Path, modules, package: str | None = None) -> set[str]:
    """drake_mm modules that `path` imports, anywhere in the file (`package`: the one it is in)."""
    package = package or ".".join(path.relative_to(PACKAGE.parent).with_suffix("").parts[:-1])
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.ImportFrom) and node.level:
            base = package.rsplit(".", node.level - 1)[0] if node.level > 1 else package
            module = f"{base}.{node.module}" if node.module else base
            found.update(_resolve(f"{module}.{a.name}", modules) for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] == "drake_mm" \
                and not node.module.startswith(BESIDE):
            found.update(_resolve(f"{node.module}.{a.name}", modules) for a in node.names)
        elif isinstance(node, ast.Import):
            found.update(_resolve(a.name, modules) for a in node.names
                         if a.name.split(".")[0] == "drake_mm" and not a.name.startswith(BESIDE))
    return found - {None}


def _layer(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else None   # drake_mm itself: the facade


def _graph() -> dict[str, set[str]]:
    modules = _modules()
    return {m: _imports(p, modules) - {m} for m, p in modules.items()}


def test_the_layers_are_the_subpackages():
    folders = sorted(p.parent.name for p in PACKAGE.glob("*/__init__.py"))
    assert folders == sorted(LAYERS), "place each subpackage in LAYERS (and the README's layout table)"
    loose = sorted(p.name for p in PACKAGE.glob("*.py") if p.name != "__init__.py")
    assert not loose, f"modules beside the layers (move each into its layer's folder): {loose}"


def test_imports_go_down_the_layers():
    upward = [f"{m} ({_layer(m)}) imports {d} ({_layer(d) or 'the facade'})"
              for m, deps in _graph().items() if _layer(m)
              for d in sorted(deps) if _layer(d) is None or LAYERS.index(_layer(d)) > LAYERS.index(_layer(m))]
    assert not upward, "upward imports:\n" + "\n".join(upward)


def test_no_module_imports_its_own_layers_face():
    """A layer's __init__ imports its modules; one of them importing the face back is a cycle in waiting."""
    own = [f"{m} imports {d}" for m, deps in _graph().items() if _layer(m)
           for d in deps if d == f"drake_mm.{_layer(m)}" and m != d]
    assert not own, "import the module, not the layer's face:\n" + "\n".join(own)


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


# Drake modules that build or parse plants and diagrams: the layers that read files know none of them.
DRAKE_SYSTEMS = ("pydrake.multibody.plant", "pydrake.multibody.parsing", "pydrake.systems", "pydrake.geometry",
                 "pydrake.all")


@pytest.mark.parametrize("module", [m for m in _modules() if _layer(m) in ("io", "description")])
def test_the_file_reading_layers_build_no_plant(module):
    systems = sorted(m for m in imported_modules(_modules()[module]) if m.startswith(DRAKE_SYSTEMS))
    assert not systems, f"{module} imports {systems}: Drake's parser and plants belong to drake_mm.model"


@pytest.mark.parametrize("source, expected", [
    ("from drake_mm.scenario.loading import load_scenario\n", {"drake_mm.scenario.loading"}),
    ("def f():\n    from drake_mm import station\n", {"drake_mm.station"}),
    ("from . import robot\nfrom .plant_model import PlantModel\n", {"drake_mm.model.robot", "drake_mm.model.plant_model"}),
    ("from .. import kernels\n", {"drake_mm.kernels"}),
    ("import drake_mm.viz.viewer as v\nimport numpy\n", {"drake_mm.viz.viewer"}),
    ("from drake_mm.model import Robot\nfrom drake_mm import load_robot\n", {"drake_mm.model", "drake_mm"}),
])
def test_the_import_reader_sees_every_form(tmp_path, source, expected):
    probe = tmp_path / "probe.py"   # read as a module of drake_mm.model
    probe.write_text(source)
    assert _imports(probe, _modules(), package="drake_mm.model") == expected


def test_the_readme_layout_table_is_the_tree():
    readme = (PACKAGE.parent / "README.md").read_text()
    layout = readme[readme.index("## Layout"):]
    shown, order = {}, []
    for line in layout.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 3 and cells[0].strip("`/") in LAYERS:
            layer = cells[0].strip("`/")
            order.append(layer)
            shown[layer] = {c.strip("` ") for c in cells[1].split(",")}
    tree = {layer: {p.stem for p in (PACKAGE / layer).glob("*.py") if p.stem != "__init__"} for layer in LAYERS}
    assert order == LAYERS
    assert shown == tree

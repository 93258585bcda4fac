"""A layer's face whose names are imported on first use (PEP 562 module `__getattr__`).

`import drake_mm.scenario` runs `drake_mm/__init__.py` and, for a model module, the model layer's
face: if those imported every module they name, reading a scenario file would import the
simulator, the LeafSystems and the numba kernels. A lazy face keeps `from drake_mm import
run_scenario` working while importing only what is used.
"""

import importlib


def lazy_names(module_name: str, names: dict[str, str]):
    """(__getattr__, __dir__) for the face `module_name`: `names` maps each public name to the module
    that defines it; the first access imports that module and keeps the value in the face."""
    face = importlib.import_module(module_name)

    def __getattr__(name):
        home = names.get(name)
        if home is None:
            raise AttributeError(f"module {module_name!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(home), name)
        setattr(face, name, value)
        return value

    def __dir__():
        return sorted(set(vars(face)) | set(names))

    return __getattr__, __dir__

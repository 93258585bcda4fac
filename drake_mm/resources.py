"""Where the bundled data lives: `models/` and `diagrams/`, in a checkout or installed.

In the source tree they sit at the top level, beside `drake_mm/` (the design
card's layout). A wheel ships them as the subpackages `drake_mm.models` and
`drake_mm.diagrams` (pyproject.toml maps the folders), found here through
`importlib.resources`. A checkout is preferred when the imported `drake_mm` is
one: an editable install of another checkout would otherwise hand this code
that checkout's data.
"""

import functools
import importlib.resources
from pathlib import Path

_CHECKOUT = Path(__file__).resolve().parent.parent


def _is_checkout() -> bool:
    # Our own package.xml beside the package: not some other project's top-level "models".
    xml = _CHECKOUT / "models" / "package.xml"
    return (_CHECKOUT / "pyproject.toml").is_file() and xml.is_file() and "<name>drake_mm</name>" in xml.read_text()


@functools.cache
def data_dir(folder: str) -> Path:
    """The directory of 'models' or 'diagrams' as a real path (Drake's parser needs files).

    Raises:
        FileNotFoundError: neither a checkout nor an installed `drake_mm.<folder>`
            (a broken install: reinstall the wheel).
    """
    if folder not in ("models", "diagrams"):
        raise ValueError(f"folder: expected 'models' or 'diagrams', got {folder!r}")
    if _is_checkout():
        return _CHECKOUT / folder
    try:
        root = importlib.resources.files(f"drake_mm.{folder}")
    except ModuleNotFoundError:
        raise FileNotFoundError(f"drake_mm.{folder} is not installed beside drake_mm ({Path(__file__).parent}); "
                                "reinstall drake_mm (pip install drake_mm-*.whl)") from None
    # A wheel installs into a directory, so the Traversable is a pathlib.Path; a zipped
    # install would not be one, and its files could not be handed to Drake by name.
    if not isinstance(root, Path):
        raise FileNotFoundError(f"drake_mm.{folder} is not on the file system ({root}); install drake_mm "
                                "unzipped (pip install)")
    return root


def models_dir() -> Path:
    """`models/`: robot descriptions, arm files and package.xml (package `drake_mm`)."""
    return data_dir("models")


def diagrams_dir() -> Path:
    """`diagrams/`: bundled scenarios, sweep files and runnable scripts."""
    return data_dir("diagrams")


def package_xml() -> Path:
    """models/package.xml, which makes 'package://drake_mm/<file>' name files under models/."""
    return models_dir() / "package.xml"

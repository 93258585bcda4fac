"""Where the bundled data lives: `models/` and `diagrams/`, in a checkout or installed.

In the source tree they sit at the top level, beside `drake_mm/`. A wheel ships them as the subpackages `drake_mm.models` and
`drake_mm.diagrams` (pyproject.toml maps the folders), found here through
`importlib.resources`. A checkout is preferred when the imported `drake_mm` is
one: an editable install of another checkout would otherwise hand this code
that checkout's data.
"""

from __future__ import annotations

import functools
import importlib.resources
import typing
from pathlib import Path

from drake_mm.io.errors import InputError

_CHECKOUT = Path(__file__).resolve().parents[2]   # drake_mm/io/ → the checkout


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


def names_a_path(text: str) -> bool:
    """Whether a command line's robot or scenario names a file (else a bundled name): a .yaml or
    .yml suffix, a '/', or an existing file. A directory of that name is not one: `drake-mm
    simulate tiago --out tiago` makes ./tiago before the robot is loaded, and a bare name must
    not change meaning with what happens to be in the working directory."""
    return Path(text).suffix in (".yaml", ".yml") or "/" in text or Path(text).is_file()


def resolve_bundled_or_path(name_or_path: str | Path, directory: Path, bundled_names: typing.Callable[[], list[str]],
                            kind: str, error: type[InputError] = InputError) -> Path:
    """A bundled file's name ('paper_5dof': `directory`/paper_5dof.yaml) or a path to one.

    Text that `names_a_path` is a path; anything else (a bare name, even with a directory of that
    name in the working directory) is a bundled name. A path that exists but is a directory, FIFO,
    ... is returned: read_input_file names what is wrong with it.

    Args:
        bundled_names: the names to offer in the error (listed only when one is raised).
        kind: what the file is, e.g. 'robot description' or 'scenario'.
        error: the InputError subclass to raise, naming the text as the source.
    """
    text = str(name_or_path)
    path = Path(text)
    if names_a_path(text):
        if not path.exists():
            raise error(text, "", f"file does not exist; expected a {kind} .yaml or a bundled name "
                        f"{bundled_names()}")
        return path
    bundled = directory / f"{text}.yaml"
    if not bundled.is_file():
        raise error(text, "", f"is neither a file nor a bundled {kind}; expected one of {bundled_names()} or a path")
    return bundled

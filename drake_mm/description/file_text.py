"""What drake_mm reads from a URDF or SDFormat file as text, before (and beside) Drake's parser.

A description's checks need a file's joint names and types, its `<mimic>` joints and
the ROS packages its `package://` URLs name, without building a plant; Drake's
parser then reads the URDF text `prepared_urdf_text` makes (no `<collision>`,
absolute mesh file names, .stl visuals pointed at the .obj Meshcat draws, physically
valid inertias), so that every engine reading the file reads the same robot
(drake_mm/model/arm_file.py says why each change is made).
"""

from __future__ import annotations

import collections
import copy
import os
import sys
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Callable

import numpy as np

from drake_mm.io.errors import InputError
from drake_mm.io.file_access import read_capped


class ArmFileError(ValueError):
    """An arm file drake_mm cannot mount; the message says what and what is expected."""


# A load reads its robot file in several places (the description's checks, the file's own checks,
# the mimics, the prepared text, package names): each parsed it again (a 20 MB file: 5 parses and 2
# reads). Kept here once per file version, (real path, inode, mtime, size) -> value; a few files.
_KEPT = 4
_BYTES: collections.OrderedDict = collections.OrderedDict()
_ROOTS: collections.OrderedDict = collections.OrderedDict()


def file_version(path: Path) -> tuple:
    """What tells one version of a file from another: its real path, inode, mtime and size."""
    info = os.stat(path)
    return os.path.realpath(path), info.st_ino, info.st_mtime_ns, info.st_size


def _kept(cache: collections.OrderedDict, key, make):
    if key in cache:
        cache.move_to_end(key)
        return cache[key]
    value = cache[key] = make()
    while len(cache) > _KEPT:
        cache.popitem(last=False)
    return value


def file_bytes(path: Path) -> bytes:
    """The bytes of a URDF or SDFormat file, read once per version of the file and within its size cap
    (drake_mm/io/file_access.py FILE_CAPS).

    Raises:
        ArmFileError: missing, not a regular file, larger than the cap, unreadable.
    """
    try:
        return _kept(_BYTES, file_version(path), lambda: read_capped(path, "robot_file"))
    except InputError as e:
        raise ArmFileError(e.problem) from None
    except OSError as e:
        raise ArmFileError(f"cannot be read ({e.strerror or e}); expected a readable URDF or SDFormat file") from None


def source_text(path: Path) -> str:
    """The file's text (undecodable bytes replaced), from `file_bytes`."""
    return file_bytes(path).decode("utf-8", errors="replace")


def xml_root(path: Path, what: str = "URDF or SDFormat") -> ET.Element:
    """The parsed file, parsed once per version of the file: shared, so never modify it (copy it first).

    Raises:
        ArmFileError: see `file_bytes`, or not well-formed XML.
    """
    def parse():
        try:
            return ET.fromstring(file_bytes(path))
        except ET.ParseError as e:
            raise ArmFileError(f"could not be parsed as XML ({e}); expected a valid {what} file") from None
    try:
        version = file_version(path)
    except OSError as e:
        raise ArmFileError(f"cannot be read ({e.strerror or e}); expected a readable {what} file") from None
    return _kept(_ROOTS, version, parse)


def read_mimics(path: Path) -> dict:
    """{follower: (leader, multiplier, offset)} of a URDF's `<mimic>` joints (URDF defaults 1, 0)."""
    if Path(path).suffix.lower() != ".urdf":
        return {}
    root = xml_root(path, "URDF")
    mimics = {}
    for joint in root.iter("joint"):
        mimic = joint.find("mimic")
        if mimic is not None and joint.get("name"):
            try:
                mimics[joint.get("name")] = (mimic.get("joint", ""), float(mimic.get("multiplier", 1.0)),
                                             float(mimic.get("offset", 0.0)))
            except ValueError:
                raise ArmFileError(f"joint {joint.get('name')!r}: <mimic> multiplier/offset are not numbers") from None
    return mimics

def read_joint_types(path: Path) -> dict:
    """{name: type} of the `<joint>` elements of a URDF or SDFormat file (type as written)."""
    root = xml_root(path, "URDF or SDFormat")
    return {j.get("name"): j.get("type", "") for j in root.iter("joint") if j.get("name") and j.get("type")}

def locked_positions(mimics: dict, given: dict | None = None) -> dict:
    """Positions of the mimic joints: offset + multiplier · (the leader's given, mimicked or zero position)."""
    given = given or {}
    locked = {}

    def position(name, depth=0):
        if name in given:
            return given[name]
        if name not in mimics:
            return 0.0
        if depth > len(mimics):
            raise ArmFileError(f"joint {name!r}: <mimic> joints mimic each other in a loop")
        leader, multiplier, offset = mimics[name]
        return offset + multiplier * position(leader, depth + 1)
    for name in mimics:
        locked[name] = position(name)
    return locked

def _package_xml_name(path: Path) -> str | None:
    try:
        return (xml_root(path, "package.xml").findtext("name") or "").strip() or None
    except (ArmFileError, OSError):
        return None

def find_package(name: str, start: Path) -> tuple[Path, str] | None:
    """The directory of ROS package `name` and how it was found, or None: a package.xml named
    `name` in `start` or an ancestor, then ROS_PACKAGE_PATH (each entry and its subdirectories
    that hold a package.xml), then an ancestor directory called `name`, then a pip-installed ROS
    package (`<sys.path entry>/cmeel.prefix/share/<name>`, example-robot-data's layout).

    The one lookup for a description's model file (`paths.resolve_model_file`) and for the
    package:// URLs inside that file (`arm_file.register_packages`); which files a description
    may then read is drake_mm/io/file_access.py's rule, not this one's."""
    start = Path(start).resolve()
    for directory in [start, *start.parents]:
        xml = directory / "package.xml"
        if xml.is_file() and _package_xml_name(xml) == name:
            return directory, f"its package.xml in {str(directory)!r}"
    for entry in filter(None, os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep)):
        for directory, subdirs, files in os.walk(entry):
            if "package.xml" in files:
                subdirs[:] = []   # a package does not nest packages (ROS's crawl stops there too)
                if _package_xml_name(Path(directory) / "package.xml") == name:
                    return Path(directory), f"ROS_PACKAGE_PATH ({str(directory)!r})"
    ancestor = next((a for a in [start, *start.parents] if a.name == name), None)
    if ancestor is not None:
        return ancestor, f"the file's ancestor directory {str(ancestor)!r}"
    for entry in sys.path:
        directory = Path(entry or ".") / "cmeel.prefix" / "share" / name
        if directory.is_dir():
            return directory.resolve(), f"the pip-installed ROS package {str(directory.resolve())!r}"
    return None

def _physically_valid(I: np.ndarray) -> bool:
    """Drake's RotationalInertia::CouldBePhysicallyValid, written out: principal moments non-negative
    and satisfying the triangle inequality (up to a relative round-off)."""
    moments = np.linalg.eigvalsh(I)
    tol = 1e-14 * max(1.0, float(np.max(np.abs(moments))))
    return bool(np.all(moments >= -tol) and moments[0] + moments[1] >= moments[2] - tol)


def _repair_inertia(inertia) -> str | None:
    """Makes a physically invalid URDF <inertia> valid in place, returning what was done (None if valid).

    Drake replaces such an inertia by one of its own choosing (with a warning), other engines keep it;
    dropping the products of inertia (or, if the moments alone are invalid too, all of it: a point
    mass) is a rule both can be given, so drake_mm applies it to the text they both read."""
    keys = ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")
    try:
        ixx, iyy, izz, ixy, ixz, iyz = (float(inertia.get(k, 0.0)) for k in keys)
    except ValueError:
        return None   # Drake's parser reports it
    if _physically_valid(np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])):
        return None
    for k in ("ixy", "ixz", "iyz"):
        inertia.set(k, "0")
    if _physically_valid(np.diag([ixx, iyy, izz])):
        return "products of inertia dropped"
    for k in ("ixx", "iyy", "izz"):
        inertia.set(k, "0")
    return "made a point mass"


def prepared_urdf_text(path: Path, visual_mesh: Callable[[str, str], str] | None = None
                       ) -> tuple[str, int, list[str]]:
    """The URDF's text as drake_mm reads it: without <collision> elements, relative mesh file names
    made absolute, physically invalid inertias repaired (`_repair_inertia`); how many collision
    elements it had and a note per repaired link.

    Args:
        visual_mesh: (file name, link name) -> the file name to draw instead, for each <visual> mesh
            (its name made absolute first): drake_mm/model/arm_file.py points .stl visuals at their
            converted .obj (drake_mm/description/meshes.py), which Meshcat draws.
    """
    root = copy.deepcopy(xml_root(path, "URDF"))   # edited below: the shared tree stays as read
    dropped, repaired = 0, []
    for link in root.iter("link"):
        for collision in link.findall("collision"):
            link.remove(collision)
            dropped += 1
        inertia = link.find("inertial/inertia")
        done = _repair_inertia(inertia) if inertia is not None else None
        if done:
            repaired.append(f"link {link.get('name')!r}: its <inertia> is not physically valid (a principal moment "
                            f"is negative or breaks the triangle inequality): {done}")
    for mesh in root.iter("mesh"):
        name = mesh.get("filename", "")
        if name and "://" not in name and not Path(name).is_absolute():
            # a file:// URI: Drake refuses bare absolute paths in a URDF parsed from a string
            mesh.set("filename", (Path(path).resolve().parent / name).resolve().as_uri())
    if visual_mesh is not None:
        for link in root.iter("link"):
            for mesh in link.findall("visual/geometry/mesh"):
                if mesh.get("filename"):
                    mesh.set("filename", visual_mesh(mesh.get("filename"), link.get("name", "")))
    return ET.tostring(root, encoding="unicode"), dropped, repaired

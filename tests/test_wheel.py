"""The package works installed from a wheel, not only from the checkout.

Builds the wheel from a copy of this tree, installs it with `--no-deps` into a fresh
venv whose only other path is the test venv's site-packages (for drake, numpy,
matplotlib: the declared dependencies) and runs from a directory outside the tree.
The test venv's editable drake_mm cannot leak in: its finder is hooked up by a .pth
file, and .pth files are only read in the new venv's own site-packages.
The installed kernels start from a copy of this tree's numba cache (the same kernel sources, so the
same entries); .ci/run does the full version (the wheel with its dependencies from the registry, its
kernels compiled on the first run).
"""

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
IGNORE = shutil.ignore_patterns(".venv", ".git", "out", "build", "dist", "*.egg-info", "__pycache__",
                                ".pytest_cache", ".hypothesis")


def _clean_env():
    # PYTHONPATH (the checkout, as the suite runs) would let the checkout stand in for the wheel.
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    env["MPLBACKEND"] = "Agg"
    return env


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """(wheel path, venv python, a working directory outside the tree)."""
    tmp = tmp_path_factory.mktemp("wheel")
    src = tmp / "src"
    shutil.copytree(ROOT, src, ignore=IGNORE)
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--quiet", "-w", str(tmp / "dist"), str(src)],
                   check=True, capture_output=True, text=True, env=_clean_env())
    (wheel,) = (tmp / "dist").glob("drake_mm-*.whl")
    venv = tmp / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    python = venv / "bin" / "python"
    subprocess.run([sys.executable, "-m", "pip", "--python", str(python), "install", "--no-deps", "--quiet",
                    str(wheel)], check=True, capture_output=True, text=True, env=_clean_env())
    purelib = subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                             check=True, capture_output=True, text=True).stdout.strip()
    (Path(purelib) / "drake_mm_test_deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    work = tmp / "elsewhere"
    work.mkdir()
    _copy_kernel_cache(python, work)
    return wheel, python, work


def _copy_kernel_cache(python, work):
    """Seeds the installed kernels' numba cache with this tree's entries: compiling them all again costs
    ~30 s of CPU (most of this file's), and numba loads an entry only if its stamp, the digest of every
    kernel source (drake_mm/kernels/cache.py), is that of the installed sources, as it is for a wheel
    built from this tree. An entry that does not match is compiled, as on a user's first run."""
    from drake_mm import kernels
    where = "from drake_mm import kernels; print(kernels.model_kinematics.stats.cache_path)"
    out = _run(python, work, "-c", where)
    assert out.returncode == 0, out.stderr
    installed = Path(out.stdout.strip())
    tree = Path(kernels.model_kinematics.stats.cache_path)
    assert installed.is_absolute() and installed != tree, installed   # the installed package's own cache
    installed.mkdir(parents=True, exist_ok=True)
    for entry in tree.glob("*.nb[ic]"):
        shutil.copy2(entry, installed)


def _run(python, work, *args, timeout=300):
    return subprocess.run([str(python), *args], cwd=work, env=_clean_env(), capture_output=True, text=True,
                          timeout=timeout)


def test_wheel_holds_the_models_and_scenarios(installed):
    wheel, _, _ = installed
    names = set(zipfile.ZipFile(wheel).namelist())
    for path in ROOT.glob("models/*"):
        if path.is_file():
            assert f"drake_mm/models/{path.name}" in names, path.name
    for path in ROOT.glob("diagrams/*.yaml"):
        assert f"drake_mm/diagrams/{path.name}" in names, path.name


def test_installed_package_loads_robots_and_scenarios(installed):
    _, python, work = installed
    code = """
import json, drake_mm
from drake_mm.io import resources
from drake_mm.description.paths import bundled_robot_names
from drake_mm.scenario.loading import bundled_scenario_names
robot = drake_mm.load_robot("paper_5dof")
arm = drake_mm.load_robot("paper_5dof_urdf_arm")   # package://drake_mm/... through models/package.xml
scenario = drake_mm.load_scenario("paper_5dof")
print(json.dumps({"file": drake_mm.__file__, "models": str(resources.models_dir()),
                  "robots": bundled_robot_names(), "scenarios": bundled_scenario_names(),
                  "arm_file": arm.description.arm_model.path, "n": robot.num_positions,
                  "scenario_robot": scenario.robot}))
"""
    out = _run(python, work, "-c", code)
    assert out.returncode == 0, out.stderr
    info = json.loads(out.stdout)
    venv = python.parent.parent
    assert Path(info["file"]).is_relative_to(venv)   # the wheel's copy, not the checkout
    assert Path(info["models"]).is_relative_to(venv) and Path(info["arm_file"]).is_relative_to(venv)
    assert "paper_5dof" in info["robots"] and "puma560_omni" in info["robots"]
    assert "paper_5dof" in info["scenarios"]
    assert info["n"] == 5 and info["scenario_robot"] == "paper_5dof"


def test_installed_cli_runs_the_readme_command(installed):
    """`drake-mm simulate paper_5dof` (the README's main command) from a directory outside the tree."""
    _, python, work = installed
    exe = python.parent / "drake-mm"
    out = subprocess.run([str(exe), "simulate", "paper_5dof", "--no-meshcat",
                          "--scenario_text", "{duration: 0.5}"], cwd=work, capture_output=True, text=True,
                         timeout=300, env=_clean_env())
    assert out.returncode == 0, out.stderr
    summary = json.loads((work / "out" / "paper_5dof" / "summary.json").read_text())
    assert summary["status"] == "ok" and summary["robot"] == "paper_5dof"
    assert (work / "out" / "paper_5dof" / "replay.html").stat().st_size > 1000

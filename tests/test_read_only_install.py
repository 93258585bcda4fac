"""drake_mm installed where nothing can be written: a read-only package and a read-only home.

As root, permission bits do not bind (root writes a chmod a-w file), so the package is made
read-only the way a real read-only install is: a read-only bind mount, in a private mount
namespace (`unshare -rm`). Without root the same namespace is used when user namespaces are
available, else chmod -R a-w, which binds for other users.
"""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import drake_mm


def _namespaces_work() -> bool:
    probe = "mount --bind /tmp /tmp && mount -o remount,bind,ro /tmp && ! touch /tmp/.drake_mm_ro_probe"
    try:
        return subprocess.run(["unshare", "-rm", "sh", "-c", probe], capture_output=True, timeout=30).returncode == 0
    except (OSError, subprocess.TimeoutExpired):
        return False


def run_read_only(command, read_only: list[Path], env: dict, cwd: Path) -> subprocess.CompletedProcess:
    """`command` run with each of `read_only` read-only to it (see the module doc)."""
    if _namespaces_work():
        mounts = " && ".join(f'mount --bind "$ro{i}" "$ro{i}" && mount -o remount,bind,ro "$ro{i}"'
                             for i in range(len(read_only)))
        env = dict(env, **{f"ro{i}": str(p) for i, p in enumerate(read_only)})
        return subprocess.run(["unshare", "-rm", "sh", "-c", f'{mounts} && exec "$@"', "sh", *command], env=env,
                              cwd=cwd, capture_output=True, text=True, timeout=600)
    if os.geteuid() == 0:
        pytest.skip("running as root without mount namespaces (unshare -rm): permissions do not bind and no "
                    "read-only mount can be made, so a read-only install cannot be reproduced here")
    for root in read_only:
        for path in [root, *root.rglob("*")]:
            path.chmod(path.stat().st_mode & ~0o222)
    try:
        return subprocess.run(command, env=env, cwd=cwd, capture_output=True, text=True, timeout=600)
    finally:
        for root in read_only:
            for path in [root, *root.rglob("*")]:
                path.chmod(path.stat().st_mode | 0o200)


@pytest.fixture
def install(tmp_path):
    """A copy of the package without any cache, a home directory, and the environment of a user of it."""
    site = tmp_path / "site"
    shutil.copytree(Path(drake_mm.__file__).parent, site / "drake_mm", ignore=shutil.ignore_patterns("__pycache__"))
    home = tmp_path / "home"
    home.mkdir()
    env = {k: v for k, v in os.environ.items() if not k.startswith(("NUMBA_", "XDG_"))}
    env.update(PYTHONPATH=str(site), HOME=str(home), MPLCONFIGDIR=str(tmp_path), MPLBACKEND="Agg",
               PYTHONDONTWRITEBYTECODE="1")
    return site, home, env


def test_help_works_from_a_read_only_install_without_any_writable_cache(install, tmp_path):
    """numba's cache=True refuses to define a kernel when no cache directory is writable ('no locator
    available'), so every command died on import; the kernels are compiled in memory instead, said
    in one warning line."""
    site, home, env = install
    out = run_read_only([sys.executable, "-m", "drake_mm.cli", "--help"], [site, home], env, tmp_path)
    assert out.returncode == 0, out.stderr[-2000:]
    assert "usage: drake-mm" in out.stdout
    lines = out.stderr.splitlines()
    assert len(lines) == 1 and "KernelCacheWarning" in lines[0] and "NUMBA_CACHE_DIR" in lines[0], out.stderr


def test_a_kernel_runs_from_a_read_only_install_without_any_writable_cache(install, tmp_path):
    site, home, env = install
    code = "from drake_mm import kernels; print(kernels.wrap_angle(7.0))"
    out = run_read_only([sys.executable, "-c", code], [site, home], env, tmp_path)
    assert out.returncode == 0, out.stderr[-2000:]
    assert abs(float(out.stdout) - (7.0 - 2 * 3.141592653589793)) < 1e-12
    assert len(out.stderr.splitlines()) == 1, out.stderr


def test_a_read_only_prebuilt_cache_is_loaded_not_rebuilt(install, tmp_path):
    """setup.sh compiles into the package's __pycache__; once the package is read-only, that cache is
    loaded (nothing compiled, nothing written to the writable user cache), not rebuilt in ~/.cache."""
    site, home, env = install
    code = ("import numpy as np; from drake_mm import kernels; from drake_mm.kernels import dynamics as d; "
            "d.reduced_model(np.eye(2), np.ones(2), np.eye(2), np.ones(2)); print(kernels.compiled_this_process())")
    built = subprocess.run([sys.executable, "-c", code], env=env, cwd=tmp_path, capture_output=True, text=True)
    assert built.returncode == 0 and "reduced_model" in built.stdout, built.stderr[-2000:]
    assert any((site / "drake_mm/kernels/__pycache__").glob("dynamics.reduced_model-*.nbi"))
    out = run_read_only([sys.executable, "-c", code], [site], env, tmp_path)   # the home stays writable
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip() == "{}", out.stdout
    # (numba makes the directories of the kernels it could cache there: no file is written)
    assert not [p for p in (home / ".cache").rglob("*") if p.is_file()]
    assert out.stderr == ""


def test_a_read_only_cache_of_other_sources_is_not_loaded(install, tmp_path):
    """A read-only cache built before a kernel source changed is never loaded: the kernel compiles (into
    the writable user cache), as it would after any edit."""
    site, home, env = install
    code = ("import numpy as np; from drake_mm import kernels; from drake_mm.kernels import dynamics as d; "
            "d.reduced_model(np.eye(2), np.ones(2), np.eye(2), np.ones(2)); print(kernels.compiled_this_process())")
    built = subprocess.run([sys.executable, "-c", code], env=env, cwd=tmp_path, capture_output=True, text=True)
    assert built.returncode == 0, built.stderr[-2000:]
    with open(site / "drake_mm/kernels/linalg.py", "a") as f:
        f.write("# an edit\n")
    out = run_read_only([sys.executable, "-c", code], [site], env, tmp_path)
    assert out.returncode == 0, out.stderr[-2000:]
    assert "reduced_model" in out.stdout
    assert any((home / ".cache" / "numba").rglob("dynamics.reduced_model-*.nbi"))

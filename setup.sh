#!/usr/bin/env bash
# Creates .venv with a Python >= 3.12 and installs drake_mm with its test extra.
# Usage: bash setup.sh            (idempotent; re-run after pulling)
set -euo pipefail
cd "$(dirname "$0")"

good() { "$1" -c 'import sys; sys.exit(sys.version_info < (3, 12))' >/dev/null 2>&1; }

find_python() {
  # PATH first; a pyenv shim for a missing version fails the probe and is skipped.
  for cand in python3.14 python3.13 python3.12 python3 python; do
    if command -v "$cand" >/dev/null 2>&1 && good "$cand"; then command -v "$cand"; return; fi
  done
  # Then pyenv's installed versions, called directly (not through its shims).
  local root
  root=$(pyenv root 2>/dev/null || echo "${PYENV_ROOT:-$HOME/.pyenv}")
  for exe in $(ls -d "$root"/versions/3.1[2-9]*/bin/python3 2>/dev/null | sort -rV); do
    if good "$exe"; then echo "$exe"; return; fi
  done
  return 1
}

if [ ! -x .venv/bin/python ] || ! good .venv/bin/python; then
  PY=$(find_python) || { echo "setup.sh: no Python >= 3.12 found on PATH or in pyenv; install one (e.g. 'pyenv install 3.12')" >&2; exit 1; }
  echo "setup.sh: using $PY ($("$PY" --version))"
  rm -rf .venv
  "$PY" -m venv .venv
fi
.venv/bin/python -m pip install --quiet --upgrade pip
# bench: drake-mm bench and its Pinocchio peers (benchmarks/, mapped by the editable install as
# drake_mm.benchmarks); dask: sweeps; stock_arms: example-robot-data's UR5; all tested
.venv/bin/python -m pip install --quiet -e '.[test,bench,dask,stock_arms]'
# Compile drake_mm's numba kernels once into numba's on-disk cache, so no run pays the compile.
.venv/bin/python -c 'from drake_mm import kernels; kernels.warm_up()'
echo "setup.sh: ready (.venv/bin/drake-mm, .venv/bin/python -m pytest)"

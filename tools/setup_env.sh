# shellcheck shell=bash
# Set up parsph's environment; sourced by run_mpi.sh and run_tests.sh.
#
#   source tools/setup_env.sh [--with-tests]
#
# 1. The numerical stack (PETSc with hypre, mpi4py, parallel h5py, OpenMPI) comes from
#    Debian packages: PETSc from PyPI builds from source and has no hypre offline.
#    Missing packages are installed when we are root; otherwise one message says what to do.
# 2. A virtual environment .venv made with --system-site-packages keeps that stack and
#    holds parsph itself (editable). It is (re)built only when pyproject.toml changes, so
#    a second run installs nothing.
# 3. The environment quirks of the stack are exported (PETSC_DIR, OpenMPI as root).
# Set PARSPH_PYTHON to an interpreter that already has the stack (e.g. a conda-forge env)
# to skip steps 1 and 2.

_parsph_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
_parsph_with_tests=0
[ "${1:-}" = "--with-tests" ] && _parsph_with_tests=1

_parsph_runtime_debs="python3-petsc4py python3-mpi4py python3-h5py-mpi python3-meshio python3-scipy python3-matplotlib python3-venv python3-setuptools openmpi-bin"
_parsph_test_debs="python3-pytest python3-pytest-xdist paraview python3-paraview xvfb xauth"

_parsph_missing_debs() {
    local p missing=""
    for p in "$@"; do
        if [ "$(dpkg-query -W -f='${Status}' "$p" 2>/dev/null)" != "install ok installed" ]; then
            missing="$missing $p"
        fi
    done
    echo "${missing# }"
}

_parsph_explain() {
    cat >&2 <<MSG
parsph: the numerical stack is missing: $1
  On Debian 12 / Ubuntu 22.04+ (as root):
    apt-get update && apt-get install -y --no-install-recommends $1
  With conda-forge instead (any Linux or macOS):
    conda create -n parsph -c conda-forge python=3.11 petsc4py mpi4py "h5py=*=mpi_openmpi*" meshio scipy matplotlib pytest openmpi "numba>=0.60,<0.70"
    conda activate parsph && pip install --no-deps -e "$_parsph_root"
    export PARSPH_PYTHON=\$(which python)     # then run ./run_mpi.sh or ./run_tests.sh again
MSG
}

if [ -n "${PARSPH_PYTHON:-}" ]; then
    PARSPH_PY="$PARSPH_PYTHON"
else
    if ! command -v dpkg-query >/dev/null 2>&1; then
        _parsph_explain "$_parsph_runtime_debs"
        return 3 2>/dev/null || exit 3
    fi
    _want="$_parsph_runtime_debs"
    [ "$_parsph_with_tests" = 1 ] && _want="$_want $_parsph_test_debs"
    # shellcheck disable=SC2086
    _missing="$(_parsph_missing_debs $_want)"
    if [ -n "$_missing" ]; then
        if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
            echo "parsph: installing Debian packages: $_missing" >&2
            export DEBIAN_FRONTEND=noninteractive
            # shellcheck disable=SC2086
            { apt-get update -q >/dev/null && apt-get install -y -q --no-install-recommends $_missing >/dev/null; } || {
                echo "parsph: apt-get failed installing: $_missing" >&2; return 3 2>/dev/null || exit 3; }
        else
            _parsph_explain "$_missing"
            return 3 2>/dev/null || exit 3
        fi
    fi
    _venv="$_parsph_root/.venv"
    _stamp="$_venv/.parsph-stamp"
    _want_stamp="$(cat "$_parsph_root/pyproject.toml" "$_parsph_root/tools/requirements-pypi.txt" | sha256sum | cut -c1-16)"
    if [ ! -x "$_venv/bin/python" ] || [ "$(cat "$_stamp" 2>/dev/null)" != "$_want_stamp" ]; then
        echo "parsph: creating $_venv (system site packages + editable parsph)" >&2
        /usr/bin/python3 -m venv --system-site-packages "$_venv" || { return 3 2>/dev/null || exit 3; }
        # --no-deps: the stack is Debian's, and petsc4py has no dist-info pip could see.
        "$_venv/bin/python" -m pip install -q --no-deps --no-build-isolation -e "$_parsph_root" \
            || { echo "parsph: pip install of parsph failed" >&2; return 3 2>/dev/null || exit 3; }
        # what Debian does not package: numba for the compiled pair loops (parsph runs
        # without it, on its numpy loops, several times slower: docs/performance.md)
        "$_venv/bin/python" -m pip install -q -r "$_parsph_root/tools/requirements-pypi.txt" 2>&1 | grep -v "^WARNING: Location" >&2 \
            || true
        "$_venv/bin/python" -c "import numba" 2>/dev/null \
            || echo "parsph: numba did not install; the pair loops run on numpy (slower)" >&2
        echo "$_want_stamp" > "$_stamp"
    fi
    PARSPH_PY="$_venv/bin/python"
    # Debian's /usr/lib/petsc link exists only with petsc-dev; petsc4py needs PETSC_DIR.
    if [ -z "${PETSC_DIR:-}" ]; then
        for _d in /usr/lib/petscdir/petsc3.*/x86_64-linux-gnu-real /usr/lib/petscdir/petsc3.*/*-real; do
            [ -d "$_d" ] && { export PETSC_DIR="$_d"; break; }
        done
    fi
    # Debian's petsc4py.pth reads PETSC_DIR when the interpreter starts, before any parsph
    # code runs: the venv carries it in a .pth of its own, read first (the venv's
    # site-packages precede the system's), so that `.venv/bin/python -m parsph ...` works in
    # a shell that never sourced this file. setdefault: an exported PETSC_DIR still wins.
    if [ -n "${PETSC_DIR:-}" ]; then
        _site="$("$PARSPH_PY" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])' 2>/dev/null)"
        [ -n "$_site" ] && [ -d "$_site" ] && printf "import os; os.environ.setdefault('PETSC_DIR', '%s'); os.environ.setdefault('OMPI_MCA_btl_vader_single_copy_mechanism', 'none')\n" \
            "$PETSC_DIR" > "$_site/00-parsph-petsc.pth"
    fi
fi
export PARSPH_PY
if [ "$(id -u)" = 0 ]; then
    export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
fi
# Containers often forbid the cross-memory-attach single-copy path; without this OpenMPI
# prints a warning per rank and falls back anyway.
export OMPI_MCA_btl_vader_single_copy_mechanism="${OMPI_MCA_btl_vader_single_copy_mechanism:-none}"
unset _want _missing _venv _stamp _want_stamp _d _site

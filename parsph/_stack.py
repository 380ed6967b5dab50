"""Check that the numerical stack imports, and say exactly what to install if not."""
import importlib
import os
import sys

from parsph.errors import StackError

# module -> (Debian package, conda-forge package)
REQUIRED = {
    "numpy": ("python3-numpy", "numpy"),
    "scipy": ("python3-scipy", "scipy"),
    "mpi4py": ("python3-mpi4py openmpi-bin", "mpi4py openmpi"),
    "petsc4py": ("python3-petsc4py", "petsc4py"),
    "h5py": ("python3-h5py-mpi", '"h5py=*=mpi_openmpi*"'),
    "meshio": ("python3-meshio", "meshio"),
}


def _guess_petsc_dir():
    """Debian's /usr/lib/petsc link is missing without petsc-dev: point petsc4py at the arch dir."""
    if os.environ.get("PETSC_DIR"):
        return
    base = "/usr/lib/petscdir"
    if os.path.isdir(base):
        for v in sorted(os.listdir(base), reverse=True):
            d = os.path.join(base, v, "x86_64-linux-gnu-real")
            if os.path.isdir(d):
                os.environ["PETSC_DIR"] = d
                return


# pure-Python modules only needed by some runs (a mesh file): found, not imported (meshio's
# import, all of its format plugins, costs more than a short run's start-up otherwise)
FOUND_ONLY = ("meshio",)


def check_stack():
    """Import every required module (find the pure-Python ones); raise StackError listing all
    that fail."""
    import importlib.util
    _guess_petsc_dir()
    missing = []
    for mod, pkgs in REQUIRED.items():
        try:
            if mod in FOUND_ONLY:
                if importlib.util.find_spec(mod) is None:
                    raise ImportError(f"No module named '{mod}'")
            else:
                importlib.import_module(mod)
        except Exception as exc:  # an ImportError, or a broken shared library
            missing.append((mod, pkgs, exc))
    if not missing:
        return
    deb = " ".join(p[0] for _, p, _ in missing)
    conda = " ".join(p[1] for _, p, _ in missing)
    lines = [f"parsph: the numerical stack is incomplete for {sys.executable}:"]
    lines += [f"  import {m} failed: {e}" for m, _, e in missing]
    lines += [
        "Install it with one of:",
        f"  Debian 12 (root):  apt-get install -y --no-install-recommends {deb}",
        f"  conda-forge:       conda install -c conda-forge {conda}",
        "or run ./run_mpi.sh / ./run_tests.sh, which set it up themselves.",
    ]
    raise StackError("\n".join(lines))


def release_freed_memory():
    """Let the C library give freed memory back to the system again (glibc's defaults:
    large blocks mmapped, the heap top trimmed beyond 128 kB).

    Initialising PETSc here (Debian's PETSc 3.18 with OpenMPI 4.1) switches both off, so
    every array a step frees stays resident and a run's resident set is the high-water
    mark of all its phases added up, not the peak of one (measured: a freed 80 MB array
    stays resident after petsc4py.init, and is returned after this). Called once after
    petsc4py.init by the entry points; a no-op where the C library is not glibc."""
    import ctypes
    try:
        libc = ctypes.CDLL("libc.so.6")
    except OSError:
        return False
    M_TRIM_THRESHOLD, M_MMAP_MAX = -1, -4
    return bool(libc.mallopt(M_MMAP_MAX, 65536)) and bool(libc.mallopt(M_TRIM_THRESHOLD, 128 * 1024))

"""Shared helpers: run parsph (or a script) under mpirun with a timeout."""
import os
import pathlib
import shutil
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
PY = sys.executable


def mpi_env():
    env = dict(os.environ)
    env.setdefault("OMPI_ALLOW_RUN_AS_ROOT", "1")
    env.setdefault("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
    env.setdefault("OMPI_MCA_btl_vader_single_copy_mechanism", "none")
    env["OMPI_MCA_rmaps_base_oversubscribe"] = "1"
    env["PYTHONUNBUFFERED"] = "1"
    # no diagnostics.png: drawing it takes longer than most test runs' steps (test_output.py
    # draws one)
    env.setdefault("PARSPH_FIGURES", "0")
    return env


def run(cmd, timeout=120, cwd=None, env=None):
    """Run cmd; returns CompletedProcess with text stdout/stderr."""
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, cwd=cwd or ROOT,
                          env=env or mpi_env(), stdin=subprocess.DEVNULL)


# the closure solved to its absolute floor, no relative stop (docs/theory.md, "The closure's
# tolerance"): for comparisons across rank counts, restarts on other rank counts and solver
# modes to near round-off (at the defaults they agree to the stop's tolerance)
TIGHT_CLOSURE = ["-pressure_volume_rtol", "0"]


def mpirun(n, args, timeout=120, cwd=None):
    """mpirun -n n python ARGS (oversubscribed)."""
    return run(["mpirun", "-n", str(n), "--oversubscribe", PY] + list(args), timeout=timeout, cwd=cwd)


def parsph(n, args, timeout=120, cwd=None):
    """Run `python -m parsph ARGS` on n ranks (n=0: without mpirun)."""
    if n == 0:
        return run([PY, "-m", "parsph"] + list(args), timeout=timeout, cwd=cwd)
    return mpirun(n, ["-m", "parsph"] + list(args), timeout=timeout, cwd=cwd)


def last_state(out, keys=("position", "velocity", "pressure")):
    """{key: array} of the last output step of a run written to `out`, rows in id order."""
    import glob
    import h5py
    import numpy as np
    last = sorted(f for f in glob.glob(str(pathlib.Path(out) / "data" / "*.h5")) if "topology" not in f)[-1]
    with h5py.File(last) as f:
        order = np.argsort(f["id"][...])
        return {k: f[k][...][order] for k in keys}


@pytest.fixture
def pvpython():
    exe = shutil.which("pvpython")
    if exe is None:
        if os.environ.get("CI"):
            pytest.fail("pvpython is missing: ./run_tests.sh installs paraview and python3-paraview")
        pytest.skip("pvpython not installed (./run_tests.sh installs it)")
    return exe

"""The output-field registry (parsph.output_fields): what a case asks for in [output] fields is
written by the HDF5 writer, indexed by the XDMF file and read by the plot command; the
derived fields agree with their definitions and across rank counts."""
import glob
import subprocess
import sys

import h5py
import numpy as np
import pytest

from conftest import ROOT, TIGHT_CLOSURE, parsph
from parsph.case.schema import OUTPUT_FIELDS
from parsph.output_fields import FIELDS, OPTIONAL
from parsph.io.hdf5 import DATASETS
from parsph.io.xdmf import ATTRIBUTES
from parsph.particles import Particles


def test_the_registry_is_the_one_list():
    """The schema's optional names are the registry's; every array field is a Particles array;
    the XDMF attributes and the default datasets come from the registry."""
    assert OPTIONAL == OUTPUT_FIELDS and OPTIONAL
    assert all(f.array in Particles.ARRAYS for f in FIELDS.values() if f.array is not None)
    assert all((f.array is None) != (f.compute is None) for f in FIELDS.values())
    assert set(ATTRIBUTES) == set(FIELDS) - {"position"}
    assert DATASETS == ("id", "kind", "mass", "position", "velocity", "acceleration", "pressure", "density", "volume")


def _last(out, name):
    return h5py.File(sorted(glob.glob(str(out / "data" / f"{name}_*.h5")))[-1], "r")


@pytest.mark.mpi
def test_requested_fields_are_written_indexed_and_plotted(tmp_path):
    """Taylor-Green 16^2 with speed, vorticity, pbar and target asked for, 10 steps on 1 and 2
    ranks: each is in every output step and in the XDMF index; the vorticity is the corrected
    SPH estimate the plot command computes from the same step (to round-off) and near the
    initial field's 4 pi sin(2 pi x) sin(2 pi y); 1 and 2 ranks agree to the
    closure's tolerance; a run without [output] fields writes the default datasets only."""
    text = (ROOT / "cases" / "taylor_green.toml").read_text().replace("spacing = 0.03125", "spacing = 0.0625")
    text = text.replace("progress_every = 100", 'progress_every = 100\nfields = ["speed", "vorticity", "pbar", "target"]')
    case = tmp_path / "tgf.toml"
    case.write_text(text)
    for n in (1, 2):
        r = parsph(n, [str(case), "--steps", "10", "--out", str(tmp_path / f"o{n}"), *TIGHT_CLOSURE], timeout=300)
        assert r.returncode == 0, r.stdout + r.stderr
    from parsph.core.kernels import get_kernel
    from parsph.plot import vorticity
    with _last(tmp_path / "o1", "tgf") as a, _last(tmp_path / "o2", "tgf") as b:
        assert {"speed", "vorticity", "pbar", "target"} <= set(a) and set(a) == set(b)
        x, v = a["position"][:, :2], a["velocity"][:, :2]
        om = vorticity(x, v, a["mass"][:] / a["density"][:], 3.5 * 0.0625, get_kernel("wendland_c2"),
                       [-0.5, -0.5], [0.5, 0.5], [True, True])
        assert np.abs(a["vorticity"][:] - om).max() < 1e-12 * np.abs(om).max()
        assert np.allclose(a["speed"][:], np.linalg.norm(v, axis=1), rtol=0, atol=1e-14)
        for k in ("vorticity", "pbar", "speed"):
            assert np.abs(a[k][:] - b[k][:]).max() < 1e-8 * np.abs(a[k][:]).max(), k
        # the initial field's vorticity, 4 pi sin(2 pi x) sin(2 pi y) (parsph.fields), after 10 steps
        shape = np.sin(2 * np.pi * x[:, 0]) * np.sin(2 * np.pi * x[:, 1])
        fit = (om * shape).sum() / (shape * shape).sum()
        # (16 particles per period and a support of 3 dx: the estimate is about a tenth low)
        assert fit == pytest.approx(4 * np.pi, rel=0.15)
        assert np.abs(om - fit * shape).max() < 0.05 * np.abs(om).max()
    xdmf = (tmp_path / "o2" / "tgf.xdmf").read_text()
    for k in ("speed", "vorticity", "pbar", "target"):
        assert f'Attribute Name="{k}"' in xdmf
    r = subprocess.run([sys.executable, "-m", "parsph.plot", str(tmp_path / "o2"), "--field", "pbar", "--steps", "last"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    assert glob.glob(str(tmp_path / "o2" / "plots" / "pbar_*.png"))
    plain = tmp_path / "plain.toml"
    plain.write_text(text.replace('fields = ["speed", "vorticity", "pbar", "target"]', ""))
    r = parsph(1, [str(plain), "--steps", "2", "--out", str(tmp_path / "p")], timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    with _last(tmp_path / "p", "plain") as f:
        assert set(f) == set(DATASETS)
    r = subprocess.run([sys.executable, "-m", "parsph.plot", str(tmp_path / "p"), "--field", "pbar"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 2 and "did not write it" in r.stderr and "Traceback" not in r.stderr, r.stderr

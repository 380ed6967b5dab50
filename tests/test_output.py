"""Output: HDF5 + XDMF read back with h5py, meshio and ParaView; equal on 1, 2 and 3 ranks."""
import json

import h5py
import numpy as np
import pytest

from conftest import ROOT, parsph, run
from parsph.case import load_case
from parsph.fields import taylor_green_velocity

STEPS, EVERY = 20, 10
FREE = str(ROOT / "tests" / "cases" / "free_flight.toml")
CASE = load_case(FREE)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """taylor_green for 20 steps on 1, 2 and 3 ranks."""
    out = {}
    for n in (1, 2, 3):
        d = tmp_path_factory.mktemp(f"tg{n}")
        r = parsph(n, [FREE, "--steps", str(STEPS), "--output-every", str(EVERY), "--out", str(d)])
        assert r.returncode == 0, r.stdout + r.stderr
        assert f"ParaView file: {d}/free_flight.xdmf" in r.stdout
        out[n] = d
    return out


def lattice():
    n = 32
    g = (np.arange(n) + 0.5) / n - 0.5
    X, Y = np.meshgrid(g, g, indexing="ij")
    return np.stack([X.ravel(), Y.ravel()], axis=1)


def test_h5_contents_and_free_flight(runs):
    d = runs[2]
    x0 = lattice()
    v0 = taylor_green_velocity(x0)
    for step in (0, 10, 20):
        with h5py.File(d / "data" / f"free_flight_{step:08d}.h5", "r") as f:
            assert set(f) == {"id", "kind", "mass", "position", "velocity", "acceleration",
                              "pressure", "density", "volume"}
            assert np.array_equal(f["id"][()], np.arange(1024))
            assert f["position"].shape == (1024, 3) and np.all(f["position"][:, 2] == 0)
            t = f.attrs["time"]
            assert t == pytest.approx(step * CASE.time.dt)
            # until the model lands particles fly freely: x = x0 + v t, wrapped periodically
            want = x0 + v0 * t
            want = (want + 0.5) % 1.0 - 0.5
            got = f["position"][:, :2]
            dx = (got - want + 0.5) % 1.0 - 0.5
            assert np.abs(dx).max() < 1e-12
            assert np.allclose(f["velocity"][:, :2], v0)
            assert np.allclose(f["mass"][()], CASE.mass) and np.all(f["kind"][()] == 0)


def test_equal_on_1_2_3_ranks(runs):
    for step in (0, 20):
        name = f"data/free_flight_{step:08d}.h5"
        with h5py.File(runs[1] / name, "r") as a:
            for n in (2, 3):
                with h5py.File(runs[n] / name, "r") as b:
                    for k in a:
                        assert np.array_equal(a[k][()], b[k][()]), (n, k)


def test_run_json(runs):
    info = json.loads((runs[3] / "run.json").read_text())
    assert info["ranks"] == 3 and info["parsph_version"] and info["git_commit"]
    c = info["case"]
    assert c["kernel"] == "wendland_c2" and c["support_radius"] == pytest.approx(3 / 32)
    assert c["c"] == 10.0 and c["rho0"] == 1.0 and c["dt"] == 0.001
    assert c["lower"] == [-0.5, -0.5] and c["upper"] == [0.5, 0.5] and c["periodic"] == [True, True]
    assert "petsc_options" in info


def test_xdmf_names_only_existing_steps(runs):
    import re
    text = (runs[2] / "free_flight.xdmf").read_text()
    files = set(re.findall(r">(data/[^:<]+):/", text))
    assert files and all((runs[2] / f).is_file() for f in files)
    assert not list((runs[2] / "data").glob("*.tmp"))


def test_meshio_reads_time_series(runs):
    import meshio
    with meshio.xdmf.TimeSeriesReader(str(runs[2] / "free_flight.xdmf")) as r:
        points, cells = r.read_points_cells()
        assert points.shape == (1024, 3) and cells[0].type == "vertex"
        times = []
        for k in range(r.num_steps):
            t, pd, _ = r.read_data(k)
            times.append(t)
            assert pd["velocity"].shape == (1024, 3) and pd["pressure"].shape == (1024,)
    assert times == pytest.approx([0.0, 0.01, 0.02])


PV_SCRIPT = """
import sys
from paraview.simple import OpenDataFile
from paraview import servermanager as sm
r = OpenDataFile(sys.argv[1])
for t in r.TimestepValues:
    r.UpdatePipeline(t)
    d = sm.Fetch(r)
    pdata = d.GetPointData()
    names = sorted(pdata.GetArrayName(i) for i in range(pdata.GetNumberOfArrays()))
    vel = pdata.GetArray("velocity")
    print("STEP", repr(t), d.GetNumberOfPoints(), ",".join(names), vel.GetNumberOfComponents(),
          repr(d.GetPoint(0)[0]))
"""


@pytest.mark.paraview
def test_paraview_opens_time_series(runs, pvpython, tmp_path):
    script = tmp_path / "pv.py"
    script.write_text(PV_SCRIPT)
    r = run([pvpython, str(script), str(runs[2] / "free_flight.xdmf")], timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    steps = [l.split() for l in r.stdout.splitlines() if l.startswith("STEP")]
    assert [float(s[1]) for s in steps] == pytest.approx([0.0, 0.01, 0.02])
    for s in steps:
        assert int(s[2]) == 1024
        assert s[3] == "acceleration,density,id,kind,mass,pressure,velocity,volume"
        assert s[4] == "3"
    with h5py.File(runs[2] / "data" / "free_flight_00000020.h5", "r") as f:
        assert float(steps[-1][5]) == pytest.approx(f["position"][0, 0])


def test_the_diagnostics_figure_is_drawn_unless_switched_off(tmp_path):
    """A run draws diagnostics.png beside diagnostics.csv and says so; PARSPH_FIGURES=0 (the
    test suite's and the study harness's setting) leaves it out and says that too."""
    from conftest import PY, mpi_env
    for value, drawn in (("1", True), ("0", False)):
        out = tmp_path / f"f{value}"
        r = run([PY, "-m", "parsph", FREE, "--steps", "3", "--out", str(out)], env=dict(mpi_env(), PARSPH_FIGURES=value))
        assert r.returncode == 0, r.stdout + r.stderr
        assert (out / "diagnostics.png").exists() == drawn and (out / "diagnostics.csv").exists()
        assert ("and diagnostics.png" in r.stdout) == drawn

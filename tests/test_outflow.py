"""Outflow (parsph.outflow; docs/theory.md, "Outflow"): fluid that leaves through an open side
is removed and counted and the run goes on; leaving through a side that walls cover, or any
side with `[domain] outflow = "stop"`, or more than `[checks] max_outflow` of the fluid, stops
the run (exit 4). The scene: tests/cases/splash.toml, a pool at rest and a block of 16
particles thrown up through the open top of its tank."""
import csv
import glob
import json
import re

import h5py
import numpy as np
import pytest
from mpi4py import MPI

from conftest import ROOT, parsph
from parsph.core.kinds import KIND_FLUID, KIND_WALL
from parsph.outflow import Outflow

SPLASH = ROOT / "tests" / "cases" / "splash.toml"
BLOCK, MASS = 16, 1000.0 * 0.04 ** 2          # the thrown block's particles, each one's mass (kg)


def test_open_and_covered_parts_of_the_sides():
    """A floor and a left wall as high as the box, a right wall half as high: the top (over
    the left wall's end too) and the right side above that wall are open; a particle beyond a
    covered side is through the wall only within a support radius of it (the checks run
    every step), further out it came over a wall's end."""
    dx, h = 0.1, 0.35
    fx = np.arange(0.05, 2.0, dx)
    floor = np.stack([fx, np.full_like(fx, 0.05)], axis=1)
    fy = np.arange(0.15, 2.0, dx)
    left = np.stack([np.full_like(fy, 0.05), fy], axis=1)
    ry = np.arange(0.15, 1.0, dx)
    right = np.stack([np.full_like(ry, 1.95), ry], axis=1)
    of = Outflow(MPI.COMM_SELF, (0.0, 0.0), (2.0, 2.0), (False, False), dx, h,
                 np.concatenate([floor, left, right]), 1.0, 1.0)
    x = np.array([[1.0, 2.0 + 2.5 * h],      # far above the open top: removed
                  [1.0, 2.0 + 0.5 * h],      # above it, within 2 H: kept, excused
                  [2.0 + 2.5 * h, 1.5],      # out of the right side above its wall: removed
                  [2.0 + 0.5 * h, 0.5],      # out through the right wall (found within H of it): a blow-up
                  [1.0, -0.5 * h],           # through the floor: a blow-up
                  [-0.5 * h, 2.0 - 0.5 * h],  # through the left wall by the top: a blow-up
                  [1.0, 1.0],                # inside
                  [0.1, 2.0 + 2.5 * h],      # up along the left wall's face, past its end: removed
                  [0.04, 2.0 + 2.5 * h],     # up over the left wall's end (it does not close the top): removed
                  [1.0, 2.0 - 0.5 * h],      # inside, by the top
                  [-2.5 * h, 2.0 - 0.5 * h],  # over the left wall's end and down outside it: removed
                  [2.0 + 1.5 * h, 0.5]])     # ... and beside the right wall, not yet 2 H out: excused
    fluid = np.full(len(x), KIND_FLUID)
    assert of.leaving(x, fluid).tolist() == [True, False, True, False, False, False, False, True, True, False, True,
                                             False]
    assert of.escaped(x, fluid).tolist() == [False, False, False, True, True, True, False, False, False, False, False,
                                             False]
    walls = np.full(len(x), KIND_WALL)
    assert not of.leaving(x, walls).any() and of.escaped(x, walls)[[0, 1, 2, 3, 4, 5, 7, 8, 10, 11]].all()
    open_parts = {(a, s): round(f, 2) for a, s, f in of.open_sides()}
    assert open_parts == {(0, 0): 0.0, (0, 1): 0.7, (1, 0): 0.0, (1, 1): 1.0}, open_parts


@pytest.fixture(scope="module")
def splash(tmp_path_factory):
    """The scene on 2 ranks to step 220, the block partly out (a checkpoint at 200), and its
    restart from that checkpoint into another directory."""
    tmp = tmp_path_factory.mktemp("splash")
    a, c = tmp / "a", tmp / "c"
    args = ["--steps", "220", "--output-every", "20"]
    ra = parsph(2, [str(SPLASH), "--out", str(a), "--checkpoint-every", "195", "--checkpoint-keep", "5"] + args,
                timeout=300)
    ck = sorted(glob.glob(str(a / "checkpoints" / "*.h5")))
    rc = parsph(2, [str(SPLASH), "--out", str(c), "--restart", ck[0]] + args, timeout=300) if ck else None
    return a, c, ra, rc, ck


def _rows(out):
    return list(csv.DictReader(open(out / "diagnostics.csv")))


def _last(out):
    files = sorted(f for f in glob.glob(str(out / "data" / "*.h5")) if "topology" not in f)
    with h5py.File(files[-1]) as f:
        return {k: f[k][:] for k in f}, files[-1]


@pytest.mark.mpi
def test_a_splash_through_the_open_top_is_removed_and_the_run_goes_on(splash):
    a, _, ra, _, _ = splash
    assert ra.returncode == 0, ra.stdout + ra.stderr
    rows = _rows(a)
    removed = int(rows[-1]["outflow"])
    assert 0 < removed <= BLOCK and "left through open sides" in ra.stdout
    assert float(rows[-1]["outflow_mass"]) == pytest.approx(removed * MASS, rel=1e-12)
    summary = json.loads((a / "summary.json").read_text())
    assert summary["outflow_particles"] == removed and summary["outflow_mass_kg"] == pytest.approx(removed * MASS)
    # the budget closes to round-off until the first removal; the removed particles took energy
    first = next(i for i, r in enumerate(rows) if r["outflow"] != "0")
    assert max(abs(float(r["budget_relative"])) for r in rows[:first]) < 1e-6
    assert float(rows[-1]["work_outflow"]) < 0
    # the last output holds the scene's ids less the removed ones, once each, and the XDMF
    # index gives that step its own connectivity of that many points
    last, path = _last(a)
    n_scene = int(json.loads((a / "run.json").read_text())["n_particles"])
    assert len(last["id"]) == n_scene - removed == len(np.unique(last["id"]))
    assert len(last["connectivity"]) == len(last["id"])
    name = path.rsplit("/", 1)[1]
    text = (a / "splash.xdmf").read_text()
    assert re.search(rf'Dimensions="{len(last["id"])} 1"[^>]*>data/{name}:/connectivity', text), text[-2000:]


@pytest.mark.mpi
def test_a_restart_after_removals_continues_bitwise(splash):
    a, c, ra, rc, ck = splash
    assert ra.returncode == 0 and ck, ra.stdout + ra.stderr
    assert int(h5py.File(ck[0])["id"].shape[0]) < int(json.loads((a / "run.json").read_text())["n_particles"]), \
        "the checkpoint should fall after the first removal"
    assert rc.returncode == 0, rc.stdout + rc.stderr
    la, _ = _last(a)
    lc, _ = _last(c)
    for k in ("id", "position", "velocity", "pressure"):
        assert la[k].tobytes() == lc[k].tobytes(), k
    assert _rows(a)[-1]["work_outflow"] == _rows(c)[-1]["work_outflow"]


@pytest.mark.parametrize("stop", ["limit", "stop"])
def test_what_stops_a_run(tmp_path, stop):
    """The default limit (the block is more than 5 % of the fluid): exit 4 at the first
    removal; outflow = "stop": exit 4 when the block first crosses the top."""
    text = SPLASH.read_text()
    if stop == "limit":
        text, expect = text.replace("max_outflow = 0.5", ""), "above [checks] max_outflow = 0.05"
    else:
        text, expect = text.replace("[domain]\n", '[domain]\noutflow = "stop"\n', 1), "left the domain"
    (tmp_path / "s.toml").write_text(text)
    r = parsph(0, [str(tmp_path / "s.toml"), "--out", str(tmp_path / "o")], timeout=300)
    assert r.returncode == 4, r.stdout + r.stderr
    assert expect in r.stdout + r.stderr


@pytest.mark.paraview
def test_paraview_opens_the_steps_of_fewer_particles(splash, pvpython, tmp_path):
    """Every step of the index opens, each with the particles its file holds."""
    from conftest import run
    from test_output import PV_SCRIPT
    a = splash[0]
    script = tmp_path / "pv.py"
    script.write_text(PV_SCRIPT)
    r = run([pvpython, str(script), str(a / "splash.xdmf")], timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    counts = [int(s.split()[2]) for s in r.stdout.splitlines() if s.startswith("STEP")]
    files = sorted(f for f in glob.glob(str(a / "data" / "*.h5")) if "topology" not in f)
    assert counts == [len(h5py.File(f)["id"]) for f in files] and counts[-1] < counts[0]

"""Checkpoints and restart: writing checkpoints leaves the trajectory bitwise unchanged and a
restart continues it bitwise on the same number of ranks, agreement to the solver tolerance
on another, an XDMF index without gaps or duplicates, and refusal of a checkpoint from
another case."""
import re
import glob
import os

import h5py
import numpy as np
import pytest

from conftest import ROOT, TIGHT_CLOSURE, parsph

DATASETS = ("id", "kind", "mass", "position", "velocity", "acceleration", "pressure", "density", "volume")


def _last(out):
    files = sorted(f for f in glob.glob(str(out / "data" / "*.h5")) if "topology" not in f)
    with h5py.File(files[-1]) as f:
        return {k: f[k][:] for k in f} | {"step": int(f.attrs["step"]), "t": float(f.attrs["time"])}, files


def _xdmf_files(out, name):
    import re
    text = (out / f"{name}.xdmf").read_text()
    return re.findall(r"(data/[\w]+_\d+\.h5):/position", text)


@pytest.mark.mpi
# 1 and 2 ranks for the plain and the walled case; the transport velocity and C1 add carried
# state, not layouts: 2 ranks
@pytest.mark.parametrize("case,ranks", [("taylor_green", 1), ("taylor_green", 2), ("dam_break_2d", 1),
                                        ("dam_break_2d", 2), ("no_tension", 2), ("transport", 2), ("c1", 2)])
def test_checkpoints_and_restart_leave_the_trajectory_bitwise_unchanged(tmp_path, ranks, case):
    """Run A: 30 steps, no checkpoint. Run B: the same with checkpoints falling due every 7
    steps: its final state is A's byte for byte (writing a checkpoint changes nothing).
    Run C: B restarted from its first checkpoint: A's byte for byte again, and its XDMF
    index names steps 0, 10, 20, 30 once each. Each checkpoint was written at the first
    resumable step (the closure's next solve sets AMG up afresh) at or after the one due."""
    extra = ["--output-every", "10"]
    if case in ("dam_break_2d", "no_tension"):     # walls, free surface, dry walls, repulsion: every carried
        text = (ROOT / "cases" / "dam_break_2d.toml").read_text()      # state; and a probe (every output kind)
        text = text.replace("spacing = 0.025", "spacing = 0.05").replace("-0.075", "-0.15").replace("2.575", "2.65")
        if case == "no_tension":   # the fluid's active set, its warm start read from the carried pressures
            text = text.replace("[free_surface]\n", "[free_surface]\nfluid_tension = false\n", 1)
        text += '\n[[probe]]\nname = "foot"\nposition = [0.25, 0.1]\n'
        (tmp_path / "db.toml").write_text(text)
        case = str(tmp_path / "db.toml")
    if case == "transport":        # the transport velocity's carried a_b, viscous with its stress term
        text = (ROOT / "cases" / "taylor_green_re100.toml").read_text()
        text = re.sub(r"\[shifting\][^\[]*", "", text)            # the whole section: shifting is off
        (tmp_path / "tvf.toml").write_text(text + "\n[transport]\nbackground = 1.0\n")
        case = str(tmp_path / "tvf.toml")
    if case == "c1":               # the C1 shape functions' warm starts of lam and lam0
        text = (ROOT / "cases" / "taylor_green.toml").read_text().replace("spacing = 0.03125", "spacing = 0.0625")
        (tmp_path / "c1.toml").write_text(text + '\n[model]\nclosure = "C1"\nc1_density = "partition"\n')
        case = str(tmp_path / "c1.toml")
    a, b = tmp_path / "a", tmp_path / "b"
    r = parsph(ranks, [case, "--steps", "30", "--out", str(a)] + extra, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    r = parsph(ranks, [case, "--steps", "30", "--checkpoint-every", "7", "--checkpoint-keep", "10", "--out", str(b)]
               + extra, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    written = sorted(int(f.rsplit("_", 1)[1][:-3]) for f in glob.glob(str(b / "checkpoints" / "*.h5")))
    # due at 7, 14, 21, 28; resumable at multiples of pc_setup_every (10): AMG is set up
    # afresh at steps 1, 11, 21, ...
    assert written == [10, 20, 30], written
    da, _ = _last(a)
    db, _ = _last(b)
    for k in DATASETS:
        assert da[k].tobytes() == db[k].tobytes(), k
    first = b / "checkpoints" / f"{os.path.basename(case).removesuffix('.toml')}_00000010.h5"
    r = parsph(ranks, [case, "--steps", "30", "--restart", str(first), "--out", str(b)] + extra, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "restarted from" in r.stdout and "at step 10" in r.stdout and "not bitwise" not in r.stdout
    dc, _ = _last(b)
    assert da["step"] == dc["step"] == 30
    for k in DATASETS:
        assert da[k].tobytes() == dc[k].tobytes(), k
    name = os.path.basename(case).removesuffix(".toml")
    named = _xdmf_files(b, name)
    assert [int(n.rsplit("_", 1)[1][:-3]) for n in named] == [0, 10, 20, 30]
    assert all((b / n).is_file() for n in named)
    # the per-step files continue too: the diagnostics (but their wall time) and the probes
    def table(path, drop=()):
        lines = [ln.split(",") for ln in path.read_text().splitlines()]
        keep = [i for i, c in enumerate(lines[0]) if c not in drop]
        return [[ln[i] for i in keep] for ln in lines]
    assert table(b / "diagnostics.csv", ("wall",)) == table(a / "diagnostics.csv", ("wall",))
    if (a / "probes.csv").exists():
        assert table(b / "probes.csv") == table(a / "probes.csv") and len(table(a / "probes.csv")) == 32


@pytest.mark.mpi
def test_a_restart_from_the_end_of_a_shorter_run_says_it_is_not_bitwise(tmp_path):
    """A run of 15 steps writes its due checkpoint at its last step, where the closure would
    next have kept its AMG set-up: the continuation says it agrees to the solver tolerance."""
    b = tmp_path / "b"
    r = parsph(1, ["taylor_green", "--steps", "15", "--checkpoint-every", "15", "--out", str(b)], timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    assert len(glob.glob(str(b / "checkpoints" / "*_00000015.h5"))) == 1
    r = parsph(1, ["taylor_green", "--steps", "20", "--restart", "--out", str(b)], timeout=300)
    assert r.returncode == 0 and "not bitwise" in r.stdout, r.stdout + r.stderr


@pytest.mark.mpi
def test_restart_on_other_rank_count_agrees(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    r = parsph(1, ["taylor_green", "--steps", "30", "--out", str(a), "--output-every", "30", *TIGHT_CLOSURE], timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    r = parsph(1, ["taylor_green", "--steps", "15", "--checkpoint-every", "15", "--out", str(b), *TIGHT_CLOSURE], timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    r = parsph(2, ["taylor_green", "--steps", "30", "--restart", "--out", str(b), "--output-every", "30", *TIGHT_CLOSURE], timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    da, _ = _last(a)
    db, _ = _last(b)
    assert np.array_equal(da["id"], db["id"])
    assert np.abs(da["position"] - db["position"]).max() < 1e-10
    assert np.abs(da["pressure"] - db["pressure"]).max() < 1e-6 * np.abs(da["pressure"]).max()


def test_restart_refuses_another_case(tmp_path):
    b = tmp_path / "b"
    r = parsph(0, ["taylor_green", "--steps", "2", "--checkpoint-every", "2", "--out", str(b)], timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    ck = glob.glob(str(b / "checkpoints" / "*.h5"))[0]
    r = parsph(0, ["gresho", "--restart", ck, "--out", str(tmp_path / "g")], timeout=300)
    assert r.returncode == 2, r.stdout + r.stderr
    assert "belongs to another case" in r.stderr + r.stdout
    assert "Traceback" not in r.stderr
    r = parsph(0, ["gresho", "--restart", "--out", str(tmp_path / "none")], timeout=300)
    assert r.returncode == 2 and "no checkpoint of case" in r.stderr + r.stdout


def test_restart_into_another_directory_continues_there(tmp_path):
    """--restart CHECKPOINT --out NEW (NEW does not hold the original run): the run continues
    in NEW with a fresh index from the checkpoint on, its diagnostics carried over from the
    checkpoint's own run (the energy check needs the first row), exit 0."""
    a, b = tmp_path / "a", tmp_path / "b"
    r = parsph(0, ["taylor_green", "--steps", "20", "--checkpoint-every", "10", "--output-every", "5", "--out", str(a)])
    assert r.returncode == 0, r.stderr
    ck = a / "checkpoints" / "taylor_green_00000010.h5"
    r = parsph(0, ["taylor_green", "--steps", "20", "--output-every", "5", "--restart", str(ck), "--out", str(b)])
    assert r.returncode == 0, r.stderr
    assert "holds 0 of the" in r.stdout
    assert _xdmf_files(b, "taylor_green") == ["data/taylor_green_00000015.h5", "data/taylor_green_00000020.h5"]
    import csv
    rows = list(csv.DictReader(open(b / "diagnostics.csv")))
    assert [int(x["step"]) for x in rows] == list(range(21))

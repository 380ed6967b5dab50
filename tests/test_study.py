"""The study command (issue 8): a grid of knobs, one CSV row per run, failures recorded
with their diagnosis and outcome, errors against the exact solution, figures."""
import csv
import pathlib
import subprocess
import sys

import pytest

from conftest import ROOT, mpi_env


def test_study_records_runs_and_failures(tmp_path):
    out = tmp_path / "study.csv"
    png = tmp_path / "pareto.png"
    r = subprocess.run([sys.executable, "-m", "parsph.studies.study", "taylor_green", "--sweep", "resolution=12,16",
                        "--sweep", "cfl=0.5,3.0", "--steps", "5", "--csv", str(out), "--pareto", str(png)],
                       capture_output=True, text=True, timeout=300, cwd=ROOT, env=mpi_env())
    assert r.returncode == 0, r.stdout + r.stderr
    rows = list(csv.DictReader(open(out)))
    assert len(rows) == 4
    ok = [row for row in rows if row["status"] == "0"]
    bad = [row for row in rows if row["status"] != "0"]
    assert len(ok) == 2 and len(bad) == 2
    assert all("time.cfl" in row["failure"] and "<= 2" in row["failure"] for row in bad)
    for row in ok:
        assert int(row["N"]) == int(row["resolution"]) ** 2 and int(row["steps"]) == 5
        # the drift: what the closure damping takes from the disordered start's fast band
        assert 0 < float(row["velocity_L2"]) < 0.15 and float(row["energy_drift"]) < 2e-2
        assert float(row["particle_steps_per_s"]) > 0 and float(row["peak_mb"]) > 0
    # the figure holds the two runs that ran, at their wall time and error, and no failed one
    from parsph.reporting import read_csv
    from parsph.studies.study import pareto_figure
    parsed = read_csv(out, floats=("wall_s", "peak_mb", "velocity_L2"))
    drawn = pareto_figure(parsed, str(tmp_path / "again.png"), "again")
    want = sorted((float(row["wall_s"]), float(row["velocity_L2"])) for row in ok)
    assert sorted(drawn["wall_s"]["points"]) == pytest.approx(want)
    assert drawn["wall_s"]["front"] and set(drawn["wall_s"]["front"]) <= set(drawn["wall_s"]["points"])
    assert png.stat().st_size > 10_000


def test_unknown_knob_is_refused(tmp_path):
    r = subprocess.run([sys.executable, "-m", "parsph.studies.study", "taylor_green", "--sweep", "speed=1,2", "--steps", "1"],
                       capture_output=True, text=True, timeout=120, cwd=ROOT, env=mpi_env())
    assert r.returncode != 0 and "unknown knob 'speed'" in r.stderr


def test_pareto_front():
    """Non-dominated runs: smaller is better on both axes; runs without a number are left out."""
    from parsph.studies.study import pareto
    rows = [{"t": 1.0, "e": 2.0}, {"t": 2.0, "e": 1.0}, {"t": 3.0, "e": 3.0}, {"t": 1.5, "e": float("nan")},
            {"t": 2.0, "e": 2.5}, {"status": 2, "failure": "parsph: error: ..."}]
    assert pareto(rows, "t", "e") == [0, 1]


def test_one_at_a_time_map_and_replot(tmp_path):
    """--set fixes a knob for every run, --one-at-a-time varies each swept knob alone, every row
    gets an outcome (stable, or the stop criterion), --map draws them and --replot redraws
    from the CSV without running."""
    out, png, png2 = tmp_path / "s.csv", tmp_path / "map.png", tmp_path / "map2.png"
    r = subprocess.run([sys.executable, "-m", "parsph.studies.study", "taylor_green", "--set", "resolution=12",
                        "--set", "regularisation=none", "--one-at-a-time", "--sweep", "dt=0.001,0.05", "--sweep", "c=10", "--steps", "5",
                        "--csv", str(out), "--map", "resolution,dt", str(png)],
                       capture_output=True, text=True, timeout=300, cwd=ROOT, env=mpi_env())
    assert r.returncode == 0, r.stdout + r.stderr
    rows = list(csv.DictReader(open(out)))
    assert [(row["resolution"], row["dt"], row["c"]) for row in rows] == [("12", "0.001", ""), ("12", "0.05", ""),
                                                                       ("12", "", "10")]
    assert [row["outcome"] for row in rows] == ["stable", "stop: energy growth", "stable"]
    assert png.stat().st_size > 10_000
    # the map puts each run on the (resolution, dt) plane under its outcome
    from parsph.reporting import read_csv
    from parsph.studies.study import stability_map
    drawn = stability_map(read_csv(out, floats=("dt",)), str(tmp_path / "again.png"), "resolution", "dt", "again")
    assert drawn == {"stable": [(12, 0.001)], "stop: energy growth": [(12, 0.05)]}
    r = subprocess.run([sys.executable, "-m", "parsph.studies.study", "taylor_green", "--replot", str(out),
                        "--map", "resolution,resolution", str(png2)],
                       capture_output=True, text=True, timeout=120, cwd=ROOT, env=mpi_env())
    assert r.returncode == 0, r.stdout + r.stderr
    assert png2.stat().st_size > 10_000


def test_outcome_labels():
    from parsph.studies.study import outcome
    assert outcome({"status": 0}) == "stable"
    assert outcome({"status": 4, "failure": "parsph: error: at step 0: 1 particle(s) have no neighbour"}) == \
        "stop: isolated particle"
    assert outcome({"status": 4, "failure": "parsph: error: pressure closure failed at step 3"}) == "stop: closure failed"
    assert outcome({"status": 2, "failure": "parsph: error: bad key"}) == "FAILED"


@pytest.mark.mpi
def test_study_under_mpirun(tmp_path):
    """--ranks 2: every run goes under mpirun; the errors are those of one rank to the
    solver tolerance (the same physics decomposed)."""
    res = {}
    for ranks in (1, 2):
        out = tmp_path / f"r{ranks}.csv"
        r = subprocess.run([sys.executable, "-m", "parsph.studies.study", "taylor_green", "--sweep", "resolution=16",
                            "--steps", "10", "--ranks", str(ranks), "--csv", str(out)],
                           capture_output=True, text=True, timeout=300, cwd=ROOT, env=mpi_env())
        assert r.returncode == 0, r.stdout + r.stderr
        (row,) = list(csv.DictReader(open(out)))
        assert row["outcome"] == "stable"
        res[ranks] = float(row["velocity_L2"])
    assert abs(res[1] - res[2]) < 1e-8


def test_c1_density_is_set_only_on_the_c1_runs_of_a_grid():
    """--sweep closure=C0,C1 --set c1_density=partition: the C0 case files carry no C1 key
    (the loader refuses it there)."""
    from parsph.studies.study import apply_knobs
    doc = {"model": {}}
    c0, _ = apply_knobs(doc, {"closure": "C0", "c1_density": "partition"})
    c1, _ = apply_knobs(doc, {"closure": "C1", "c1_density": "partition"})
    assert "c1_density" not in c0["model"] and c1["model"]["c1_density"] == "partition"


def test_pareto_figure_of_failed_runs_only(tmp_path):
    """Every run failed: the figure says so (no log-scale traceback), and a run with a zero
    error is drawn on linear axes."""
    from parsph.studies.study import pareto_figure
    png = tmp_path / "failed.png"
    drawn = pareto_figure([{"status": 2, "failure": "parsph: error: time.cfl = 3 out of range", "cfl": 3.0},
                           {"status": 4, "failure": "parsph: error: energy grew", "cfl": 2.5}], str(png), "all failed")
    assert png.stat().st_size > 5_000 and drawn["wall_s"] == {"points": [], "front": []}
    drawn = pareto_figure([{"status": 0, "wall_s": 1.0, "peak_mb": 10.0, "velocity_L2": 0.0}],
                          str(tmp_path / "zero.png"), "zero")
    assert drawn["wall_s"]["points"] == [(1.0, 0.0)] == drawn["wall_s"]["front"]


def test_an_interrupted_study_keeps_the_rows_that_ran(tmp_path):
    """The CSV is written after every run: a study killed during its second run keeps the
    first's row, and no temporary case directory is left behind."""
    import time
    out, scratch = tmp_path / "s.csv", tmp_path / "tmp"
    scratch.mkdir()
    p = subprocess.Popen([sys.executable, "-m", "parsph.studies.study", "taylor_green", "--sweep", "resolution=8,96",
                          "--steps", "200", "--csv", str(out)], cwd=ROOT, env=dict(mpi_env(), TMPDIR=str(scratch)),
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        for _ in range(600):
            if out.exists():
                break
            time.sleep(0.1)
        time.sleep(1.0)
    finally:
        p.terminate()
        p.wait(timeout=60)
    rows = list(csv.DictReader(open(out)))
    assert [r["resolution"] for r in rows] == ["8"]
    assert not list(scratch.glob("parsph-study-*"))          # its temporary case directories are gone


def test_output_interval_in_simulated_time_follows_the_step():
    """output_dx_c: [output] every = it / cfl, the scene's own step (the bounded rule's where the
    case sets none), so what the outputs sample compares across steps."""
    import tomllib
    from parsph.studies.knobs import apply_knobs
    doc = tomllib.loads((ROOT / "cases" / "dam_break_2d.toml").read_text())
    every = {c: apply_knobs(doc, {"cfl": c, "output_dx_c": 12.5})[0]["output"]["every"] for c in (0.25, 0.5, 1.0)}
    assert every == {0.25: 50, 0.5: 25, 1.0: 12}
    assert apply_knobs(doc, {"output_dx_c": 12.5})[0]["output"]["every"] == 12       # support / 3 = 1.0
    # free-slip walls keep CFL 0.25 (the loader's rule, not a copy of it)
    assert apply_knobs(doc, {"slip": "free", "output_dx_c": 12.5})[0]["output"]["every"] == 50


def test_the_knobs_applied_after_the_others_are_known_to_the_command():
    """output_dx_c and shift_length, applied once the spacing and the step are set, are knobs
    --sweep and --set accept (the help lists them)."""
    from parsph.studies.study import _known
    assert _known("output_dx_c") and _known("shift_length") and not _known("no_such_knob")

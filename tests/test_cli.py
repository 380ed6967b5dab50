"""The command line: options, PETSc pass-through, and bad input under MPI (exit 2, one message, nothing written)."""
import re
import pytest

from parsph.cli import split_argv
from conftest import parsph, ROOT

BASE = re.sub(r"(?m)^c = .*$", "c = 10.0", (ROOT / "cases" / "taylor_green.toml").read_text())   # c = 10 U: the edits below


def test_split_argv_petsc_options():
    ours, petsc = split_argv(["taylor_green", "--steps", "3", "-pressure_ksp_type", "cg",
                              "-log_view", "-pressure_snes_rtol", "-1e-8", "-v", "--out", "x"])
    assert ours == ["taylor_green", "--steps", "3", "-v", "--out", "x"]
    assert petsc == ["-pressure_ksp_type", "cg", "-log_view", "-pressure_snes_rtol", "-1e-8"]


def test_split_argv_flag_before_case():
    # a PETSc flag right before the case name does not swallow it
    ours, petsc = split_argv(["-log_view", "taylor_green"])
    assert ours == ["taylor_green"] and petsc == ["-log_view"]


def test_help_and_list():
    r = parsph(0, ["--help"])
    assert r.returncode == 0 and "--steps" in r.stdout and "PETSc options" in r.stdout
    r = parsph(2, ["--list"])
    assert r.returncode == 0
    lines = [l for l in r.stdout.splitlines() if l.strip()]
    assert any(l.startswith("taylor_green ") for l in lines)
    assert len(lines) == len(list((ROOT / "cases").glob("*.toml")))   # printed once, not per rank


def _assert_clean_failure(r, out_dir, *fragments):
    assert r.returncode == 2, r.stdout + r.stderr
    assert "Traceback" not in r.stderr
    assert r.stderr.count("parsph: error:") == 1, r.stderr
    for f in fragments:
        assert f in r.stderr, r.stderr
    assert not out_dir.exists()


@pytest.mark.mpi
@pytest.mark.parametrize("n", [0, 2])
def test_bad_case_value_exits_2_on_every_rank(tmp_path, n):
    bad = tmp_path / "bad.toml"
    bad.write_text(BASE.replace("c = 10.0", "c = 0.0"))
    out = tmp_path / "out"
    r = parsph(n, [str(bad), "--out", str(out)], timeout=60)
    _assert_clean_failure(r, out, str(bad), "[physics.c]", "> 0")


@pytest.mark.mpi
def test_unknown_key_under_mpi(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(BASE + "\n[kernel]\nsupport_radius = 0.1\n")
    out = tmp_path / "out"
    _assert_clean_failure(parsph(3, [str(bad), "--out", str(out)], timeout=60), out,
                          "[kernel.support_radius]", "unknown key")


@pytest.mark.mpi
def test_missing_key_under_mpi(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(BASE.replace("spacing = 0.03125", ""))
    out = tmp_path / "out"
    _assert_clean_failure(parsph(2, [str(bad), "--out", str(out)], timeout=60), out,
                          "[particles.spacing]", "missing (required)")


@pytest.mark.mpi
def test_unknown_case_name_under_mpi(tmp_path):
    out = tmp_path / "out"
    _assert_clean_failure(parsph(2, ["no_such_case", "--out", str(out)]), out, "unknown case 'no_such_case'")


@pytest.mark.parametrize("args,fragment", [
    (["taylor_green", "--frobnicate"], "unrecognized arguments: --frobnicate"),
    (["taylor_green", "--steps", "3", "--t-end", "1"], "not allowed with"),
    (["taylor_green", "--steps", "-1"], "--steps -1"),
    (["taylor_green", "--steps", "many"], "invalid int value"),
    (["taylor_green", "--output-every", "0"], "--output-every 0"),
    ([], "no CASE given"),
])
def test_bad_command_line(tmp_path, args, fragment):
    out = tmp_path / "out"
    r = parsph(0, args + ["--out", str(out)])
    _assert_clean_failure(r, out, fragment)


@pytest.mark.mpi
def test_unwritable_output_directory(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    r = parsph(2, ["taylor_green", "--steps", "1", "--out", str(blocker / "out")])
    assert r.returncode == 2 and "not writable" in r.stderr and "Traceback" not in r.stderr


@pytest.mark.mpi
def test_petsc_options_reach_the_database_and_unused_are_reported(tmp_path):
    out = tmp_path / "out"
    r = parsph(2, ["taylor_green", "--steps", "0", "--out", str(out), "-pressure_no_such_option", "7"])
    assert r.returncode == 0, r.stderr
    import json
    info = json.loads((out / "run.json").read_text())
    assert info["petsc_options"].get("pressure_no_such_option") == "7"
    assert "pressure_no_such_option" in r.stdout + r.stderr and "unused" in (r.stdout + r.stderr).lower()


@pytest.mark.mpi
def test_progress_verbose_and_steps_zero(tmp_path):
    out = tmp_path / "out"
    r = parsph(2, ["taylor_green", "--steps", "4", "--progress-every", "2", "--out", str(out), "-v"])
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    steps = [l for l in lines if l.startswith("step ")]
    assert len(steps) == 3, steps             # initial closure, steps 2 and 4; rank 0 only
    assert all("newton=" in l and "ksp=" in l and "dV/V=" in l for l in steps)
    assert any("rank 1:" in l for l in lines)                         # -v: every rank reports
    assert any(l.startswith("done: 4 steps") and "particle-steps/s" in l for l in lines)
    assert "ETA" in r.stdout
    out0 = tmp_path / "out0"
    r = parsph(2, ["taylor_green", "--steps", "0", "--out", str(out0)])
    assert r.returncode == 0, r.stderr
    assert [p.name for p in sorted((out0 / "data").glob("taylor_green_*.h5"))] == ["taylor_green_00000000.h5"]


@pytest.mark.mpi
def test_bad_closure_option_exits_2(tmp_path):
    r = parsph(2, ["taylor_green", "--steps", "1", "--out", str(tmp_path / "o"), "-pressure_jacobian", "dense"])
    assert r.returncode == 2 and "-pressure_jacobian dense: allowed: assembled, matrix_free" in r.stderr
    assert "Traceback" not in r.stderr


def test_log_view_breaks_the_step_into_phases(tmp_path):
    r = parsph(0, ["hydrostatic", "--steps", "3", "--out", str(tmp_path / "o"), "-log_view"], timeout=120)
    assert r.returncode == 0, r.stderr
    for ev in ("parsph:pairs", "parsph:density", "parsph:surface", "parsph:closure", "parsph:forces",
               "parsph:redistribute", "parsph:output", "parsph:halo", "parsph:jacobian", "parsph:integrate",
               "SNESSolve"):
        assert ev in r.stdout, ev


def test_venv_python_runs_without_petsc_dir(tmp_path):
    """The README's `.venv/bin/python -m parsph ...` in a shell that never sourced
    tools/setup_env.sh: the venv carries PETSC_DIR (a .pth of its own), so petsc4py imports."""
    import os
    import subprocess
    import sys
    env = {k: v for k, v in os.environ.items() if k not in ("PETSC_DIR", "OMPI_MCA_btl_vader_single_copy_mechanism")}
    r = subprocess.run([sys.executable, "-m", "parsph", "taylor_green", "--steps", "1", "--out", str(tmp_path / "o")],
                       capture_output=True, text=True, timeout=120, env=env, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "petsc4py" not in r.stderr

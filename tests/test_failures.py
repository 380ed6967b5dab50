"""Blow-up diagnosis, signals and crash safety, with real processes under mpirun."""
import glob
import os
import signal
import subprocess
import time

import h5py
import numpy as np
import pytest

from conftest import PY, ROOT, mpi_env, parsph


def _outputs(out):
    return sorted(f for f in glob.glob(str(out / "data" / "*.h5")) if "topology" not in f)


@pytest.mark.mpi
def test_blowup_stops_with_diagnosis_and_keeps_last_good_state(tmp_path):
    """Taylor-Green with dt 40 times the CFL limit: every rank stops with status 4 and one
    message naming the criterion and the step; the offending state is written (marked) and
    the last good state as a checkpoint that a restart accepts; no NaN in the output."""
    text = (ROOT / "cases" / "taylor_green.toml").read_text().replace("[time]", "[time]\ndt = 0.03")
    case = tmp_path / "tg_big_dt.toml"
    case.write_text(text)
    out = tmp_path / "o"
    r = parsph(2, [str(case), "--out", str(out), "--output-every", "1", "--t-end", "1.0"], timeout=300)
    assert r.returncode == 4, r.stdout + r.stderr
    err = r.stderr
    assert "blow-up" in err or "closure failed" in err or "clumped" in err, err
    assert err.count("parsph: error:") == 1 and "Traceback" not in err
    bad = glob.glob(str(out / "blowup" / "*_offending.h5"))
    good = glob.glob(str(out / "checkpoints" / "*.h5"))
    assert len(bad) == 1 and len(good) == 1
    with h5py.File(bad[0]) as f:
        assert f.attrs["offending"]
    for f in _outputs(out):
        with h5py.File(f) as h:
            assert all(np.isfinite(h[k][:]).all() for k in ("position", "velocity", "pressure"))
    r = parsph(0, [str(case), "--out", str(out), "--restart", bad[0], "--t-end", "1.0"], timeout=300)
    assert r.returncode == 2 and "offending state" in r.stderr


def test_particle_leaving_the_domain_is_named(tmp_path):
    """With `[domain] outflow = "stop"` (elsewhere the outflow removes them: tests/test_outflow.py)."""
    text = (ROOT / "tests" / "cases" / "free_flight.toml").read_text()
    text = text.replace("periodic = [true, true]", 'periodic = [true, false]\noutflow = "stop"').replace(
        'velocity = "taylor_green"', "velocity = [0.0, 1.0]")
    case = tmp_path / "leave.toml"
    case.write_text(text)
    r = parsph(0, [str(case), "--out", str(tmp_path / "o"), "--t-end", "0.1"], timeout=120)
    assert r.returncode == 4, r.stdout + r.stderr
    assert "left the domain" in r.stderr and "id " in r.stderr and "enlarge it" in r.stderr


def _start(ranks, args, out_log, sigkill_timeout=None):
    cmd = ["mpirun", "-n", str(ranks), "--oversubscribe", PY, "-m", "parsph"] + args
    env = mpi_env()
    if sigkill_timeout is not None:
        env["OMPI_MCA_odls_base_sigkill_timeout"] = str(sigkill_timeout)
    return subprocess.Popen(cmd, stdout=open(out_log, "w"), stderr=subprocess.STDOUT, cwd=ROOT, env=env,
                            start_new_session=True)


def _wait_for_steps(out, n, proc, timeout=120):
    t0 = time.time()
    while len(_outputs(out)) < n:
        assert proc.poll() is None, open(str(out) + ".log").read()
        assert time.time() - t0 < timeout, "the run did not write its output steps in time"
        time.sleep(0.2)


@pytest.mark.mpi
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_signal_checkpoints_and_exits(tmp_path, sig):
    """SIGTERM / SIGINT to mpirun mid-run: the step finishes, a checkpoint and the index are
    written, the job exits non-zero (each rank with 128 + signal); the restart completes the
    run. Without mpirun the status is 128 + signal itself. mpirun passes the signal on after
    odls_base_sigkill_timeout seconds and kills the ranks as long after that (OpenMPI's
    default, 1 s, can be shorter than the wait for a resumable step on a loaded machine):
    the test gives them longer, as run_mpi.sh does (docs/errors.md)."""
    out = tmp_path / "o"
    p = _start(2, ["taylor_green", "--out", str(out), "--output-every", "5", "--t-end", "20"], str(out) + ".log",
               sigkill_timeout=5)
    _wait_for_steps(out, 3, p)
    os.kill(p.pid, sig)
    rc = p.wait(timeout=120)
    log = open(str(out) + ".log").read()
    assert "stopped by SIGTERM" in log or "stopped by SIGINT" in log, log   # mpirun passes SIGINT on as SIGTERM
    # the ranks exit with 128 + signal; mpirun, signalled itself, reports 1 for the job
    assert rc != 0, log
    ck = glob.glob(str(out / "checkpoints" / "*.h5"))
    assert len(ck) == 1
    if sig == signal.SIGINT:
        return        # mpirun passed it on as SIGTERM: the continuation is SIGTERM's, below
    # the restart completes the run, and its continuation is the uninterrupted run's, byte for
    # byte (whenever the signal came)
    step = int(ck[0].rsplit("_", 1)[1][:-3])
    n = str(step + 12)
    r = parsph(2, ["taylor_green", "--out", str(out), "--output-every", "5", "--restart", ck[0], "--steps", n],
               timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    ref = tmp_path / "ref"
    r = parsph(2, ["taylor_green", "--out", str(ref), "--output-every", "5", "--steps", n], timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    last = [sorted(f for f in glob.glob(str(d / "data" / "*.h5")) if "topology" not in f)[-1] for d in (out, ref)]
    with h5py.File(last[0]) as f, h5py.File(last[1]) as g:
        assert f.attrs["step"] == g.attrs["step"]
        for k in ("position", "velocity", "acceleration", "pressure", "density", "volume"):
            assert f[k][:].tobytes() == g[k][:].tobytes(), k


@pytest.mark.mpi
def test_kill_9_leaves_readable_output_and_a_restartable_checkpoint(tmp_path):
    """kill -9 of the whole job: every step the XDMF index names exists and opens in h5py,
    and the run continues from its last checkpoint."""
    out = tmp_path / "o"
    p = _start(2, ["taylor_green", "--out", str(out), "--output-every", "2", "--checkpoint-every", "4",
                   "--t-end", "3"], str(out) + ".log")
    _wait_for_steps(out, 8, p)
    # every process of the job (mpirun and the ranks, which OpenMPI puts in their own
    # process groups) carries the output path on its command line
    subprocess.run(["pkill", "-9", "-f", str(out)])
    p.wait(timeout=60)
    time.sleep(0.5)
    import re
    named = re.findall(r"(data/\w+_\d+\.h5):/position", (out / "taylor_green.xdmf").read_text())
    assert len(named) >= 8
    for rel in named:
        with h5py.File(out / rel) as f:
            assert f["position"].shape[0] == 1024 and np.isfinite(f["pressure"][:]).all()
    import shutil
    pv = shutil.which("pvpython")
    if pv:            # ParaView opens what the killed run left, every named step
        from conftest import run
        from test_output import PV_SCRIPT
        script = tmp_path / "pv.py"
        script.write_text(PV_SCRIPT)
        rp = run([pv, str(script), str(out / "taylor_green.xdmf")], timeout=120)
        assert rp.returncode == 0, rp.stdout + rp.stderr
        assert len([ln for ln in rp.stdout.splitlines() if ln.startswith("STEP")]) == len(named)
    r = parsph(2, ["taylor_green", "--out", str(out), "--output-every", "2", "--restart", "--t-end", "0.05"],
               timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    named2 = re.findall(r"(data/\w+_\d+\.h5):/position", (out / "taylor_green.xdmf").read_text())
    steps = [int(n.rsplit("_", 1)[1][:-3]) for n in named2]
    assert steps == sorted(set(steps)) and steps[0] == 0
    assert all(b - a == 2 for a, b in zip(steps[:-1], steps[1:-1]))     # no gap, no duplicate


def test_signal_without_mpirun_exits_128_plus_signal(tmp_path):
    out = tmp_path / "o"
    cmd = [PY, "-m", "parsph", "taylor_green", "--out", str(out), "--output-every", "5", "--t-end", "3"]
    p = subprocess.Popen(cmd, stdout=open(str(out) + ".log", "w"), stderr=subprocess.STDOUT, cwd=ROOT, env=mpi_env())
    _wait_for_steps(out, 3, p)
    p.send_signal(signal.SIGTERM)
    assert p.wait(timeout=120) == 128 + signal.SIGTERM


def test_a_write_that_fails_is_one_output_error_and_leaves_no_tmp(tmp_path, monkeypatch):
    """A disk that fills between the free-space check and the write (h5py raises): every rank
    gets one OutputError (exit status 5) naming the directory and the step, the half-written
    .tmp is removed, and the steps written before stay indexed."""
    from mpi4py import MPI
    from parsph.errors import OutputError
    from parsph.io import hdf5
    from parsph.testing import Setup, lattice_case
    case = lattice_case(tmp_path, n=8)
    s = Setup(case, MPI.COMM_SELF)
    (tmp_path / "o").mkdir()
    w = hdf5.ParticleWriter(tmp_path / "o", "lat", MPI.COMM_SELF, s.dist, s.p.n_owned, parallel=False)
    w.write(s.p, 0, 0.0)
    real = hdf5.h5py.File

    def full(path, mode="r", **kw):
        f = real(path, mode, **kw)
        if mode == "w":
            f.close()            # the file exists, half-written, when the disk fills
            raise OSError(28, "Can't write data (file write failed: errno = 28, error message = 'No space left on device')")
        return f
    monkeypatch.setattr(hdf5.h5py, "File", full)
    with pytest.raises(OutputError) as exc:
        w.write(s.p, 1, 0.1)
    assert exc.value.status == 5 and "output step 1" in str(exc.value) and "no space left" in str(exc.value)
    assert str(tmp_path / "o") in str(exc.value)
    assert not glob.glob(str(tmp_path / "o" / "data" / "*.tmp"))
    assert "lat_00000000.h5" in (tmp_path / "o" / "lat.xdmf").read_text()


@pytest.mark.mpi
def test_a_disk_that_fills_during_a_run_stops_every_rank_with_one_message(tmp_path):
    """A 4 MiB tmpfs filled after the first output steps (the issue's full disk): every rank
    stops with status 5 and one message naming the directory and the write, no .tmp file is
    left, every step the index names opens, and the run continues from its checkpoint once
    there is space. Needs permission to mount a tmpfs (root); skipped otherwise."""
    import re
    mnt = tmp_path / "disk"
    mnt.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=4m", "tmpfs", str(mnt)], capture_output=True).returncode:
        pytest.skip("cannot mount a tmpfs here")
    try:
        out = mnt / "o"
        p = _start(2, ["taylor_green", "--out", str(out), "--steps", "600", "--output-every", "50",
                       "--checkpoint-every", "50", "--checkpoint-keep", "1"], str(tmp_path / "run.log"))
        t0 = time.time()
        while not (out / "checkpoints" / "taylor_green_00000050.h5").exists():
            assert p.poll() is None and time.time() - t0 < 120, open(tmp_path / "run.log").read()
            time.sleep(0.1)
        with open(mnt / "filler", "wb") as f:       # leave ~0.5 MB: the next steps do not fit
            f.write(b"\0" * int(3.2 * 2 ** 20))
        p.wait(timeout=300)
        log = open(tmp_path / "run.log").read()
        # mpirun relays stdout and stderr separately: the error may land inside a progress line
        errors = re.findall(r"parsph: error:[^\n]*", log)
        assert len(errors) == 1 and str(out) in errors[0] and "no space left for" in errors[0], log
        assert "Traceback" not in log and "Exit code:    5" in log, log
        assert not [f for f in glob.glob(str(out / "**" / "*"), recursive=True) if f.endswith(".tmp")]
        named = re.findall(r"(data/\w+_\d+\.h5):/position", (out / "taylor_green.xdmf").read_text())
        assert len(named) >= 2
        for rel in named:
            with h5py.File(out / rel) as f:
                assert f["position"].shape[0] == 1024
        os.remove(mnt / "filler")
        r = parsph(2, ["taylor_green", "--out", str(out), "--steps", "200", "--output-every", "50", "--restart"],
                   timeout=300)
        assert r.returncode == 0, r.stdout + r.stderr
    finally:
        subprocess.run(["umount", "-l", str(mnt)], capture_output=True)


def test_an_unconverged_initial_closure_is_a_blow_up_at_step_0(tmp_path):
    """Step 0 passes the state checks of every step: a closure stopped far from its volumes
    (-pressure_ksp_atol 1e10 makes the linear solve 'converge' at once) stops the run there,
    --steps 0 included, with exit 4, the step named, no 'last good state' and no checkpoint."""
    for steps in ("0", "5"):
        out = tmp_path / f"o{steps}"
        r = parsph(0, ["taylor_green", "--steps", steps, "--out", str(out), "-pressure_ksp_atol", "1e10"])
        assert r.returncode == 4, r.stdout + r.stderr
        assert r.stderr.count("parsph: error:") == 1 and "at step 0" in r.stderr and "max_volume_error" in r.stderr
        assert "there is no earlier good state" in r.stderr and "last good state" not in r.stderr
        assert not (out / "checkpoints").exists() or not list((out / "checkpoints").glob("*.h5"))


def test_one_run_never_overwrites_another(tmp_path):
    """A run's directory is its case's: rerunning the case replaces its output (its checkpoints
    kept), another case is refused there (exit 2, nothing touched) unless --overwrite, which
    removes that run first; a second run started while one writes is refused (the lock)."""
    import time
    out = tmp_path / "o"
    r = parsph(0, ["taylor_green", "--steps", "20", "--output-every", "10", "--checkpoint-every", "10", "--out", str(out)])
    assert r.returncode == 0, r.stderr
    r = parsph(0, ["taylor_green", "--steps", "5", "--out", str(out)])
    assert r.returncode == 0, r.stderr
    steps = sorted(p.name for p in (out / "data").glob("taylor_green_*.h5"))
    assert steps == ["taylor_green_00000000.h5", "taylor_green_00000005.h5"]      # none of the first run's left
    assert list((out / "checkpoints").glob("*.h5"))                                  # kept for a restart
    before = sorted(p.name for p in out.rglob("*"))
    r = parsph(0, ["gresho", "--steps", "2", "--out", str(out)])
    assert r.returncode == 2 and "holds a run of case 'taylor_green'" in r.stderr and "--overwrite" in r.stderr
    assert sorted(p.name for p in out.rglob("*")) == before
    r = parsph(0, ["gresho", "--steps", "2", "--out", str(out), "--overwrite"])
    assert r.returncode == 0, r.stderr
    assert not list(out.glob("taylor_green*")) and not (out / "checkpoints").exists() and (out / "gresho.xdmf").exists()
    # the lock: a run in progress, a second one into the same directory
    slow = subprocess.Popen([PY, "-m", "parsph", "gresho", "--steps", "100000", "--out", str(out)], env=mpi_env(),
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=ROOT)
    try:
        lock = out / ".parsph.lock"
        for _ in range(600):
            if lock.exists() and f"pid {slow.pid} " in lock.read_text():
                break
            time.sleep(0.05)
        r = parsph(0, ["gresho", "--steps", "2", "--out", str(out)])
        assert r.returncode == 2 and "in use by another parsph run" in r.stderr, r.stderr
    finally:
        slow.kill()
        slow.wait()
    r = parsph(0, ["gresho", "--steps", "2", "--out", str(out)])          # a killed run's lock is gone with it
    assert r.returncode == 0, r.stderr


def test_a_restart_at_the_runs_end_runs_nothing_and_says_so(tmp_path):
    out = tmp_path / "o"
    r = parsph(0, ["taylor_green", "--steps", "4", "--checkpoint-every", "4", "--out", str(out)])
    assert r.returncode == 0, r.stderr
    before = {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file()}
    r = parsph(0, ["taylor_green", "--steps", "4", "--out", str(out), "--restart"])
    assert r.returncode == 0 and "nothing to run" in r.stdout and "ParaView file" not in r.stdout, r.stdout
    assert {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file()} == before


def test_a_probe_no_fluid_can_reach_is_warned_at_the_start(tmp_path):
    """A probe deeper in a wall block than the support radius reads p = 0 all the run."""
    text = (ROOT / "cases" / "hydrostatic.toml").read_text().replace("lower = [-0.15, ", "lower = [-0.6, ")
    case = tmp_path / "blind.toml"          # the left wall 0.6 m thick, four support radii
    case.write_text(text + '\n[[probe]]\nname = "deep"\nposition = [-0.4, 0.5]\n'
                           '\n[[probe]]\nname = "face"\nposition = [0.0, 0.5]\n')
    r = parsph(0, [str(case), "--steps", "1", "--out", str(tmp_path / "o")])
    assert r.returncode == 0, r.stdout + r.stderr
    assert "warning: probe deep" in r.stderr and "probe face" not in r.stderr, r.stderr

"""The bad-input suite: every malformed input (tests/bad_inputs.py) gives one clear message
(naming the file and key where there is one, and what is allowed), exit status 2, no
traceback and no output, through the real command line; the message is the one
docs/errors.md shows, whole (its table is rendered from docs/errors/bad_inputs.csv, which
`python tests/bad_inputs.py --write` writes from these runs). The inputs detected after the
ranks start run on 2 ranks too, where every rank must agree."""
import concurrent.futures

import pytest

from conftest import ROOT, parsph
from bad_inputs import RANK_DEPENDENT, documented, is_parallel, make_inputs, message, normalize


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    work = tmp_path_factory.mktemp("bad")
    r = parsph(0, ["taylor_green", "--steps", "1", "--checkpoint-every", "1", "--out", str(work / "tg")])
    assert r.returncode == 0, r.stdout + r.stderr
    ckpt = next((work / "tg" / "checkpoints").glob("*.h5"))
    return work, make_inputs(work / "files", ckpt)


def test_at_least_25_inputs(inputs):
    assert len(inputs[1]) >= 25


@pytest.mark.mpi
@pytest.mark.parametrize("ranks", [0, 2])      # 0: one process without mpirun
def test_each_bad_input_fails_cleanly(inputs, ranks):
    work, rows = inputs
    docs = documented()

    def one(k):
        name, argv, fragments = rows[k]
        out = work / f"out_{ranks}_{k}"
        full = argv if "--out" in argv else argv + ["--out", str(out)]
        r = parsph(ranks, full, timeout=60)
        msg = r.stderr
        ok = (r.returncode == 2 and msg.count("parsph: error:") == 1 and "Traceback" not in msg + r.stdout
              and all(f in msg for f in fragments) and not out.exists())
        if ok and argv[0].endswith(".toml") and name != "case file that does not exist":
            ok = argv[0] in msg          # a case-file error names its file
        shown = normalize(message(msg), work).replace("|", "\\|")
        if ok and (ranks == 0 or name not in RANK_DEPENDENT) and (name not in docs or docs[name]["message"] != shown):
            return (name, "differs from docs/errors.md (python tests/bad_inputs.py --write):", shown,
                    docs.get(name, {}).get("message"))
        return None if ok else (name, r.returncode, msg[-500:], out.exists())

    # one process: the inputs refused before the ranks start (a rank-independent message, so
    # one process shows it as two would); two ranks: those refused after, where every rank must
    # agree (and a one-process run's message is the two ranks' but for RANK_DEPENDENT's)
    chosen = [k for k, (name, argv, _) in enumerate(rows)
              if (ranks == 0) != is_parallel(name, argv) or (ranks == 0 and name in RANK_DEPENDENT)]
    # Each process waits on mpirun and imports more than it computes: 6 at once on 2 cores
    # take 64 s where 2 took 99 s.
    with concurrent.futures.ThreadPoolExecutor(max_workers=6) as pool:
        problems = [p for p in pool.map(one, chosen) if p]
    assert not problems, problems


def test_every_bad_input_is_in_the_documented_table(inputs):
    names = [name for name, _, _ in inputs[1]]
    docs = documented()
    assert sorted(names) == sorted(docs), (set(names) ^ set(docs))
    assert all(r["status"] == "2" for r in docs.values())
    import re
    text = (ROOT / "docs" / "errors.md").read_text()
    missing = [name for name in names if not re.search(r"\|\s*" + re.escape(name) + r"\s*\|", text)]
    assert not missing, missing


@pytest.mark.mpi
def test_a_pc_type_of_one_rank_is_refused_on_two_before_anything_runs(tmp_path):
    """PETSc's own ILU runs on one process only: on 2 ranks the pre-check refuses it with
    what to use instead (it ran on one: the same option is fine there)."""
    out = tmp_path / "o"
    r = parsph(2, ["taylor_green", "--steps", "1", "--out", str(out), "-pressure_pc_type", "ilu"], timeout=60)
    assert r.returncode == 2 and r.stderr.count("parsph: error:") == 1 and "Traceback" not in r.stderr
    assert "-pressure_pc_type ilu" in r.stderr and "bjacobi" in r.stderr and not out.exists()


COMMANDS = {   # the other commands' bad input: (module, argv, fragment of the one message)
    "plot: a truncated step file": ("parsph.plot", ["{trunc}", "--steps", "last"], "cannot be read"),
    "plot: an unwritable --png-dir": ("parsph.plot", ["{run}", "--png-dir", "/proc/parsph"], "--png-dir"),
    "plot: an unwritable --animate": ("parsph.plot", ["{run}", "--animate", "/proc/parsph.gif"], "--animate"),
    "plot: --axes not numbers": ("parsph.plot", ["{run}", "--axes", "0,x"], "--axes 0,x"),
    "plot: --axes beyond the run's dimension": ("parsph.plot", ["{run}", "--axes", "0,2"], "the run is 2D"),
    "plot: a non-positive --size": ("parsph.plot", ["{run}", "--size", "0"], "--size 0"),
    "plot: a run.json without what it needs": ("parsph.plot", ["{nokey}"], "has no support_radius"),
    "study: a --sweep without values": ("parsph.studies.study", ["taylor_green", "--sweep", "cfl="], "is empty"),
    "study: a --sweep that is no KNOB=values": ("parsph.studies.study", ["taylor_green", "--sweep", "cfl"], "KNOB="),
    "study: a non-positive resolution": ("parsph.studies.study", ["taylor_green", "--sweep", "resolution=0"],
                                         "at least 2"),
    "study: an unwritable --csv": ("parsph.studies.study", ["taylor_green", "--sweep", "cfl=1", "--csv",
                                                            "/proc/parsph.csv"], "--csv"),
    "study: --replot of a missing file": ("parsph.studies.study", ["taylor_green", "--replot", "/nonexistent.csv"],
                                          "no such file"),
    "study: more runs than it runs unasked": ("parsph.studies.study", ["taylor_green", "--sweep",
                                              "resolution=" + ",".join(str(n) for n in range(16, 133))], "--yes"),
    "validate: --t-end without CASE=": ("parsph.studies.validate", ["--t-end", "1.0"], "give CASE=T"),
    "validate: an unknown case": ("parsph.studies.validate", ["--cases", "nosuch"], "unknown case"),
    "validate: a case without an exact solution": ("parsph.studies.validate", ["--cases", "dam_break_2d"],
                                                   "no exact solution"),
    "validate: resolution 0": ("parsph.studies.validate", ["--resolutions", "0"], "--resolutions 0"),
    "validate: a negative time": ("parsph.studies.validate", ["--t-end", "taylor_green=-1"], "finite number > 0"),
}


@pytest.fixture(scope="module")
def a_run(tmp_path_factory):
    """A short run to plot, a copy with its last step truncated, one whose run.json lacks a key."""
    import json
    import shutil
    work = tmp_path_factory.mktemp("plotbad")
    run = work / "run"
    r = parsph(0, ["taylor_green", "--steps", "10", "--output-every", "5", "--out", str(run)])
    assert r.returncode == 0, r.stderr
    trunc, nokey = work / "trunc", work / "nokey"
    shutil.copytree(run, trunc)
    last = sorted((trunc / "data").glob("taylor_green_*.h5"))[-1]
    last.write_bytes(last.read_bytes()[:3000])
    shutil.copytree(run, nokey)
    info = json.loads((nokey / "run.json").read_text())
    del info["case"]["support_radius"]
    (nokey / "run.json").write_text(json.dumps(info))
    return {"run": str(run), "trunc": str(trunc), "nokey": str(nokey)}


@pytest.mark.parametrize("what", sorted(COMMANDS))
def test_the_other_commands_refuse_bad_input_with_one_message(a_run, what, tmp_path):
    from conftest import PY, run
    module, argv, fragment = COMMANDS[what]
    before = sorted(p.name for p in tmp_path.iterdir())
    r = run([PY, "-m", module] + [a.format(**a_run) for a in argv], cwd=tmp_path, timeout=120)
    assert r.returncode == 2, (r.returncode, r.stdout[-500:], r.stderr[-1500:])
    err = r.stderr.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in r.stderr and fragment in err[0], r.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == before          # nothing written

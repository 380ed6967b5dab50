"""The bad-input suite: every malformed input (tests/bad_inputs.py) gives one clear message
(naming the file and key where there is one, and what is allowed), exit status 2, no
traceback and no output, through the real command line; the message is the one
docs/errors.md shows, whole (its table is rendered from docs/errors/bad_inputs.csv, which
`python tests/bad_inputs.py --write` writes from these runs). The inputs detected after the
ranks start run on 2 ranks too, where every rank must agree."""
import concurrent.futures

import pytest

from conftest import ROOT, parsph
from bad_inputs import documented, is_parallel, make_inputs, message, normalize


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
        if ok and (name not in docs or docs[name]["message"] != shown):
            return (name, "differs from docs/errors.md (python tests/bad_inputs.py --write):", shown,
                    docs.get(name, {}).get("message"))
        return None if ok else (name, r.returncode, msg[-500:], out.exists())

    chosen = [k for k, (name, argv, _) in enumerate(rows) if ranks == 0 or is_parallel(name, argv)]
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
    text = (ROOT / "docs" / "errors.md").read_text()
    assert all(f"| {name} |" in text for name in names)

"""The command blocks of the guides run as a reader would type them, in order, from an empty
directory: README's "Start here", docs/writing-a-case.md, docs/postprocessing.md.

A comment line before a block changes it for the test only: `<!-- test: replace "A" "B" -->`
(a shorter run: `--steps N` for a long case), `<!-- test: skip -->` (the test suite itself),
`<!-- test: needs pvpython -->`. `.venv/bin/python` is this interpreter and `./run_mpi.sh`,
`tools/` the repository's, so the blocks run against this checkout whatever the directory."""
import os
import re
import shlex
import shutil
import subprocess
import sys
import time

import pytest

from conftest import ROOT, mpi_env

BLOCK = re.compile(r"((?:[ \t]*<!-- test: [^\n]* -->\n)*)[ \t]*```bash\n(.*?)```", re.S)
GUIDES = {"README.md": "## Start here", "docs/writing-a-case.md": None, "docs/postprocessing.md": None}


def blocks(path, section=None):
    """[(directives, script)] of the bash blocks of a page (of one section, if given)."""
    text = (ROOT / path).read_text()
    if section:
        text = text[text.index(section):]
        nxt = text.find("\n## ", 1)
        text = text if nxt < 0 else text[:nxt]
    return [(re.findall(r"<!-- test: ([^\n]*) -->", m.group(1)), m.group(2)) for m in BLOCK.finditer(text)]


def prepare(directives, script):
    """The script as the test runs it, or None to skip it."""
    for d in directives:
        if d == "skip":
            return None
        if d == "needs pvpython" and shutil.which("pvpython") is None:
            if os.environ.get("CI"):
                pytest.fail("pvpython is missing: ./run_tests.sh installs it")
            return None
        if d.startswith("replace "):
            old, new = shlex.split(d[len("replace "):])
            assert old in script, f"directive {d!r}: {old!r} is not in the block"
            script = script.replace(old, new)
    script = script.replace(".venv/bin/python", shlex.quote(sys.executable))
    script = script.replace("./run_mpi.sh", shlex.quote(str(ROOT / "run_mpi.sh")))
    return re.sub(r"(?<![\w/.])tools/", shlex.quote(str(ROOT / "tools")) + "/", script)


@pytest.mark.mpi
@pytest.mark.parametrize("guide", sorted(GUIDES))
def test_the_guide_commands_run_as_written(guide, tmp_path):
    found = blocks(guide, GUIDES[guide])
    assert found, f"{guide}: no bash blocks"
    env = dict(mpi_env(), PARSPH_PYTHON=sys.executable, MPLBACKEND="Agg")
    for directives, script in found:
        script = prepare(directives, script)
        if script is None:
            continue
        r = subprocess.run(["bash", "-euo", "pipefail", "-c", script], cwd=tmp_path, env=env, capture_output=True,
                           text=True, timeout=600, stdin=subprocess.DEVNULL)
        for _ in range(3 if "xvfb-run" in script else 0):
            if r.returncode == 0:
                break
            # an offscreen X server started on a loaded machine can abort ParaView at start-up
            # (SIGABRT in CreateAWindow, before it reads a file): a render gets more tries, a real
            # failure fails every time
            time.sleep(2.0)
            r = subprocess.run(["bash", "-euo", "pipefail", "-c", script], cwd=tmp_path, env=env, capture_output=True,
                               text=True, timeout=600, stdin=subprocess.DEVNULL)
        assert r.returncode == 0, f"{guide}: this block failed ({r.returncode}):\n{script}\n{r.stdout[-2000:]}\n{r.stderr[-3000:]}"

"""The layering rules of docs/architecture.md, checked on the source: the engine imports no
study or benchmark, core/ neither communicates nor imports upwards, particle kinds are named,
and the model is used through its protocol (parsph.models.base.Model), not probed."""
import ast
import pathlib
import re

from conftest import ROOT

SRC = ROOT / "parsph"
OUTSIDE_ENGINE = ("studies", "benchmarks")


def modules():
    for f in sorted(SRC.rglob("*.py")):
        yield f.relative_to(SRC), f.read_text()


def imported(text):
    names = set()
    for node in ast.walk(ast.parse(text)):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
    return names


def test_the_engine_imports_no_study_or_benchmark():
    bad = [(str(rel), n) for rel, text in modules() if rel.parts[0] not in OUTSIDE_ENGINE
           for n in imported(text) if n.startswith(("parsph.studies", "parsph.benchmarks"))]
    assert not bad, bad


def test_studies_import_no_benchmark():
    """Research code has one direction: benchmarks build on studies (and both on the engine,
    parsph.reporting for their tables), never the other way round."""
    bad = [(str(rel), n) for rel, text in modules() if rel.parts[0] == "studies"
           for n in imported(text) if n.startswith("parsph.benchmarks")]
    assert not bad, bad


def test_core_imports_only_core_and_does_not_communicate():
    bad = []
    for rel, text in modules():
        if rel.parts[0] != "core":
            continue
        for n in imported(text):
            if (n.startswith("parsph.") and not n.startswith("parsph.core")) or n.startswith("mpi4py"):
                bad.append((str(rel), n))
    assert not bad, bad


def test_particle_kinds_are_named():
    pattern = re.compile(r"kind\w*(\[[^\]]*\])*\s*[!=]=\s*\d")
    bad = [(str(rel), i + 1, line.strip()) for rel, text in modules() for i, line in enumerate(text.splitlines())
           if pattern.search(line) and rel.name != "kinds.py"]
    assert not bad, bad


def test_the_model_is_not_probed():
    bad = [(str(rel), line.strip()) for rel, text in modules() for line in text.splitlines()
           if re.search(r"getattr\(\s*(self\.|sim\.)?model\b", line)]
    assert not bad, bad


def test_functions_and_modules_stay_readable():
    """No function over 80 lines and no module over 450 in parsph/ (issue 19's limits)."""
    long_fns, long_mods = [], []
    for rel, text in modules():
        n = len(text.splitlines())
        if n > 450:
            long_mods.append((str(rel), n))
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                length = node.end_lineno - node.lineno + 1
                if length > 80:
                    long_fns.append((str(rel), node.name, length))
    assert not long_fns and not long_mods, (long_fns, long_mods)


def test_freed_memory_goes_back_to_the_system():
    """After PETSc is initialised (which switches glibc's release of freed memory off) the
    entry points' release_freed_memory() lets a freed array leave the resident set: what a
    run reports as its peak is the peak of one phase, not all phases added up."""
    import re
    import subprocess
    import sys
    code = ("import re, numpy as np, petsc4py; petsc4py.init([]); from petsc4py import PETSc\n"
            "from parsph._stack import release_freed_memory\n"
            "rss = lambda: int(re.search(r'VmRSS:\\s+(\\d+)', open('/proc/self/status').read()).group(1))\n"
            "assert release_freed_memory()\n"
            "r0 = rss(); a = np.ones(20_000_000); r1 = rss(); del a; r2 = rss()\n"
            "print(r1 - r0, r2 - r0)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    grew, left = int(out[0]), int(out[1])
    assert grew > 100_000 and left < 10_000        # kB: 160 MB allocated, returned on del

"""The Simulation's callbacks: every stage called in its place, schedules obeyed, and the
run assembled by parsph.run.assemble (the one the CLI and the validation programs run)."""
import pathlib

import pytest
from mpi4py import MPI

from parsph.callbacks import Callback, IterationInterval
from parsph.case.loader import load_case

ROOT = pathlib.Path(__file__).resolve().parents[1]
FREE = ROOT / "tests" / "cases" / "free_flight.toml"


def _case(tmp_path, **changes):
    return load_case(FREE).replace(**{"output.directory": str(tmp_path / "out")}, **changes)


def test_stages_and_schedules(tmp_path):
    from parsph.run import assemble
    calls = []

    def record(stage):
        return lambda sim: calls.append((stage, sim.step))
    extra = [Callback(record(s), stage=s) for s in ("start", "before_step", "check", "after_output", "end")]
    extra += [Callback(record("every3"), IterationInterval(3)), record("plain")]
    run = assemble(_case(tmp_path), MPI.COMM_SELF, n_steps=7, output=False, callbacks=extra)
    run.execute()
    by = {}
    for stage, step in calls:
        by.setdefault(stage, []).append(step)
    assert by["start"] == [0] and by["end"] == [7]
    assert by["before_step"] == list(range(7))              # before steps 1..7, at the step just done
    assert by["check"] == by["after_output"] == by["plain"] == list(range(1, 8))
    assert by["every3"] == [3, 6, 7]                       # and at the last step
    # the order within one step: checks, then the after-step callbacks, then after the output
    step3 = [s for s, k in calls if k == 3 and s != "before_step"]
    assert step3 == ["check", "every3", "plain", "after_output"]


def test_output_free_run_writes_nothing(tmp_path):
    from parsph.run import assemble
    run = assemble(_case(tmp_path), MPI.COMM_SELF, n_steps=2, output=False)
    assert run.writer is None and run.signals is None
    run.execute()
    out = tmp_path / "out"
    assert not (out / "data").exists() and not (out / "run.json").exists()


def test_unknown_stage_refused():
    with pytest.raises(ValueError, match="unknown callback stage"):
        Callback(print, stage="sometimes")

"""The time-to-solution table's arithmetic (parsph.benchmarks.time_to_solution): each code's
front along its own refinement, the log-log interpolation, the ratio at equal error and the
bounds where the two codes' errors do not overlap."""
import pytest

from parsph.benchmarks.time_to_solution import bound_ratio, equal_error_ratio, front, ratios, time_at


def _rows(code, scheme, pts):
    return [{"scene": "s", "code": code, "scheme": scheme, "resolution": f"n{i}", "fineness": f, "N": "",
             "steps": "", "wall_s": t, "error": e, "error_name": "e"} for i, (f, e, t) in enumerate(pts)]


def test_a_front_keeps_only_runs_more_accurate_than_every_coarser_one():
    assert front([(2, 0.5, 10.0), (1, 1.0, 1.0), (3, 0.7, 100.0), (4, 0.25, 1000.0)]) == \
        [(1.0, 1.0), (0.5, 10.0), (0.25, 1000.0)]


def test_log_log_interpolation_is_exact_on_a_power_law_and_never_extrapolates():
    law = lambda e: 3.0 * e ** -2.0           # wall time of a second-order method's error
    pts = [(e, law(e)) for e in (0.4, 0.1, 0.025)]
    assert time_at(pts, 0.2) == pytest.approx(law(0.2), rel=1e-12)
    assert time_at(pts, 0.05) == pytest.approx(law(0.05), rel=1e-12)
    assert time_at(pts, 0.5) is None and time_at(pts, 0.01) is None


def test_the_equal_error_ratio_of_two_power_laws_is_their_ratio():
    mine = [(e, 2.0 * e ** -1.0) for e in (0.4, 0.2, 0.1)]
    theirs = {"A": [(e, 8.0 * e ** -1.0) for e in (0.3, 0.15)], "B": [(e, 100.0 * e ** -1.0) for e in (0.3, 0.15)]}
    ratio, error, scheme = equal_error_ratio(mine, theirs)
    assert ratio == pytest.approx(0.25, rel=1e-12) and scheme == "A" and 0.15 <= error <= 0.3
    assert equal_error_ratio(mine, {"A": [(0.05, 1.0)]}) is None


def test_without_a_common_error_the_ratio_is_bounded_from_the_right_side():
    # parsph more accurate at every run: at the peer's best error parsph is there by its first run
    mine = _rows("parsph", "C0", [(1, 0.1, 50.0), (2, 0.08, 400.0)])
    peers = _rows("PySPH", "W", [(1, 0.3, 5.0), (2, 0.2, 40.0)])
    assert bound_ratio(mine, peers) == (pytest.approx(50.0 / 40.0), 0.2, "W", "≤")
    # the peer more accurate: parsph's best run against the fastest peer run at least as accurate
    assert bound_ratio(peers, mine) == (pytest.approx(40.0 / 50.0), 0.2, "C0", "≥")
    q = ratios(mine + peers)["s"]
    assert q["equal"] is None and q["bound"][3] == "≤" and q["same"] == (pytest.approx(10.0), "n0", "W")

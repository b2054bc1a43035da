"""Trial summaries: the contract's fields and the success rate's interval."""

import pytest

from sim.trials import TrialResult, summarize, wilson


def test_wilson_intervals():
    assert wilson(0, 10) == pytest.approx((0.0, 0.2775), abs=1e-4)
    assert wilson(5, 10) == pytest.approx((0.2366, 0.7634), abs=1e-4)
    assert wilson(50, 50)[1] == 1.0 and wilson(0, 0) == (0.0, 1.0)


def test_a_summary_has_the_contract_fields_and_the_interval_per_task():
    rows = [TrialResult("to_hallway", s, s < 3, None if s < 3 else "timeout", 10.0 + s, 0)
            for s in range(5)]
    (task, summary), = summarize(rows).items()
    assert task == "to_hallway"
    assert summary["trials"] == 5 and summary["success_rate"] == 0.6
    assert summary["ci95"] == list(wilson(3, 5)) and summary["failures"] == {"timeout": 2}
    assert summary["mean_duration_s"] == 12.0 and summary["std_duration_s"] == pytest.approx(1.414, abs=1e-3)


def test_the_floor_and_seed_interval_widens_when_floors_disagree():
    from sim.trials import cluster_interval

    alike = {(f, 0): (10, 20) for f in "abcde"}
    apart = {("a", 0): (20, 20), ("b", 0): (0, 20), ("c", 0): (20, 20), ("d", 0): (0, 20),
             ("e", 0): (10, 20)}
    assert cluster_interval(alike) == (0.5, 0.5)  # nothing varies between floors
    lo, hi = cluster_interval(apart)
    wlo, whi = wilson(50, 100)
    assert lo < wlo and hi > whi and lo < 0.5 < hi  # the trials' interval is too narrow here
    assert cluster_interval({("a", 0): (3, 5)}) is None  # one floor, one run: nothing to resample
    two_runs = {("a", 0): (5, 5), ("a", 1): (0, 5)}
    assert cluster_interval(two_runs) == (0.0, 1.0)
    assert cluster_interval(apart) == cluster_interval(apart)  # seeded

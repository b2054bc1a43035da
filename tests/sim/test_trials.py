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

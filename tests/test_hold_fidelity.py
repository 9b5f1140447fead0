"""``benchmarks/hold_fidelity.py``: where a hold settles, and what its watch records."""

from __future__ import annotations

import pytest

from benchmark_scripts import load
from dyngrasp.motions import sample_task
from dyngrasp.pipeline.trial import TrialOptions, run_trial


@pytest.fixture(scope="module")
def hold_fidelity():
    return load("hold_fidelity")


def test_a_hold_settles_at_its_eighth_still_check_in_a_row(hold_fidelity):
    c = [(0.0, True, True, None)] * 3 + [(0.1, False, True, None)] + [(0.2, True, True, None)] * 8
    assert hold_fidelity.settling(c) == 11
    assert hold_fidelity.settling(c[:-1]) is None


def test_the_watch_records_the_hold_of_a_full_trial(hold_fidelity):
    watch = hold_fidelity.HoldWatch()
    task = sample_task("ur5", "linear", "bleach_cleanser", 0, 0)
    r = run_trial(task, TrialOptions(method="rm", hold_end="full"), observers=[watch])
    assert r.success
    times = [c[0] for c in watch.checks]
    # every monitor check through the 2 s hold, the last at its end
    assert times[0] >= 0 and times[-1] == pytest.approx(2.0, abs=0.04)
    i = hold_fidelity.settling(watch.checks)
    assert i is not None and watch.checks[i][2] is True

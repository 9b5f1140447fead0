"""``benchmarks/cycle_profile.py``: its tap sees every timed controller cycle of a trial,
and its summary pools them."""

from __future__ import annotations

import numpy as np
import pytest

from benchmark_scripts import load
from dyngrasp.motions import sample_task
from dyngrasp.pipeline import controller as ctl
from dyngrasp.pipeline.trial import TrialOptions, run_trial


@pytest.fixture(scope="module")
def cycle_profile():
    return load("cycle_profile")


def test_the_tap_keeps_every_timed_cycle_and_restores_the_controller(cycle_profile):
    original = ctl.DynamicGraspController.cycle
    task = sample_task("ur5", "linear", "mustard_bottle", 0, 0)
    with cycle_profile.CycleTap(None) as tap:
        tap.key, tap.trial = ("ur5", "rm"), "linear mustard_bottle 0"
        result = run_trial(task, TrialOptions(method="rm"))
    assert ctl.DynamicGraspController.cycle is original
    cycles = tap.cycles[("ur5", "rm")]
    assert len(cycles) == len(tap.parts[("ur5", "rm")]) > 0
    # the trial's own cycle statistics are over the same cycles
    assert max(cycles) == pytest.approx(result.cycle_ms_max)
    assert np.percentile(cycles, 50) == pytest.approx(result.cycle_ms_p50)
    assert np.percentile(cycles, 99) == pytest.approx(result.cycle_ms_p99)
    assert tap.trials[("ur5", "rm")] == ["linear mustard_bottle 0"] * len(cycles)
    cpu = tap.cpu[("ur5", "rm")]
    assert len(cpu) == len(cycles) and all(u >= 0 for u in cpu)
    s = cycle_profile.summary(
        cycles, tap.parts[("ur5", "rm")], tap.trials[("ur5", "rm")], tap.cpu[("ur5", "rm")]
    )
    assert s["cycles"] == len(cycles) and s["max_ms"] == round(max(cycles), 2)
    assert s["worst_cycles_ms"][0]["cycle_ms"] == s["max_ms"]
    assert s["worst_cycles_ms"][0]["trial"] == "linear mustard_bottle 0"
    assert s["cpu_p50_p99_max_ms"][2] == round(max(cpu), 2)
    assert set(s["parts_mean_p50_p99_ms"]) == set(ctl.CYCLE_PARTS)

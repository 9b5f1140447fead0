"""The simulated pose sensor: rate, noise, latency, dropout, and its use in a trial."""

import numpy as np
import pytest

from dyngrasp.errors import DyngraspError
from dyngrasp.geometry import Pose, angle_between_rotations
from dyngrasp.motions import sample_tasks
from dyngrasp.pipeline.trial import TrialOptions, run_trial
from dyngrasp.sim.judge import FAILURE_REASONS
from dyngrasp.sim.perception import PerceptionSpec, PoseSensor

TRUE = Pose((0.3, -0.2, 0.05), (0.0, 0.0, np.sin(0.4), np.cos(0.4)))


def _run(spec: PerceptionSpec, seconds: float = 10.0, dt: float = 1 / 240):
    sensor = PoseSensor(spec, np.random.default_rng(0))
    got = []
    for k in range(int(round(seconds / dt))):
        t = k * dt
        if sensor.due(t):
            sensor.capture(t, TRUE)
        got += [(t, stamp, pose) for stamp, pose in sensor.deliver(t)]
    return got


def test_exact_sensor_delivers_the_true_pose_at_once_at_its_rate():
    got = _run(PerceptionSpec())
    assert len(got) == 50  # 5 Hz over 10 s
    assert all(t == stamp and pose == TRUE for t, stamp, pose in got)
    np.testing.assert_allclose(np.diff([s for _, s, _ in got]), 0.2, atol=1 / 240)


def test_noise_has_the_requested_spread_and_latency_delays_arrival():
    spec = PerceptionSpec(rate_hz=30.0, noise_m=0.005, noise_rad=np.radians(5), latency_s=0.1)
    got = _run(spec, seconds=60.0)
    arrival = np.array([t - s for t, s, _ in got])
    assert np.all((arrival >= 0.1 - 1e-9) & (arrival < 0.1 + 1 / 240 + 1e-9))
    dp = np.array([np.subtract(p.position, TRUE.position) for _, _, p in got])
    assert dp.std(axis=0) == pytest.approx([0.005] * 3, rel=0.1)
    angles = angle_between_rotations(np.array([p.matrix() for _, _, p in got]), TRUE.matrix()[None])
    # the norm of a 3-D Gaussian rotation vector: mean sigma * sqrt(8 / pi)
    assert np.mean(angles) == pytest.approx(np.radians(5) * np.sqrt(8 / np.pi), rel=0.1)


def test_dropout_loses_that_fraction_of_frames():
    got = _run(PerceptionSpec(rate_hz=30.0, dropout=0.3), seconds=60.0)
    lost = np.mean([pose is None for _, _, pose in got])
    assert lost == pytest.approx(0.3, abs=0.04)


@pytest.mark.parametrize(
    "kw",
    [{"rate_hz": 0.0}, {"noise_m": -1.0}, {"latency_s": -0.1}, {"dropout": 1.0}],
)
def test_impossible_sensors_are_refused(kw):
    with pytest.raises(DyngraspError):
        PerceptionSpec(**kw)


def test_a_noisy_late_sensor_still_drives_a_reproducible_trial():
    task = sample_tasks("ur5", "linear", ["mustard_bottle"], 1, 0)[0]
    opts = TrialOptions(method="rm+", pose_noise_mm=5.0, pose_latency_ms=100.0, pose_dropout=0.2)
    a, b = run_trial(task, opts), run_trial(task, opts)
    # The late, thinned, noisy frames reached the controller: it solved IK and planned a
    # motion, and the trial ended in a verdict about the arm's attempt (without any pose
    # it would only ever be "unreachable").
    assert a.num_ik_calls > 0 and a.num_replans >= 1
    assert a.success == (a.failure_reason is None)
    attempted = set(FAILURE_REASONS) - {"unreachable", "timeout", "physics_error"}
    assert a.success or a.failure_reason in attempted

    def outcome(r):
        return (
            r.success,
            r.failure_reason,
            r.grasp_time_s,
            r.sim_time_s,
            r.num_grasp_switches,
            r.num_ik_calls,
            r.num_replans,
        )

    assert outcome(a) == outcome(b)
    exact = run_trial(task, TrialOptions(method="rm+"))
    assert exact.success, exact.failure_reason
    assert (exact.grasp_time_s, exact.sim_time_s) != (a.grasp_time_s, a.sim_time_s)

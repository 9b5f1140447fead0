"""Kalman predictor accuracy on closed-form conveyor tracks sampled at 5 Hz."""

from __future__ import annotations

import numpy as np
import pytest

from dyngrasp.geometry import Pose
from dyngrasp.prediction import KalmanPredictor, make_predictor
from dyngrasp.prediction.kalman import process_noise, transition
from dyngrasp.prediction.synthetic import standard_tracks
from dyngrasp.prediction.tuning import evaluate, tune

RATE_HZ = 5.0
DIRECTION = np.array([0.6, 0.8, 0.0])
START = np.array([0.5, -0.3, 0.05])


def line(t: np.ndarray, speed: float = 0.05) -> np.ndarray:
    return START + speed * np.outer(t, DIRECTION)


def circle(t: np.ndarray, r: float = 0.3, speed: float = 0.03) -> np.ndarray:
    a = 0.4 + speed * t / r
    return np.stack([r * np.cos(a), r * np.sin(a), np.full_like(a, 0.05)], axis=1)


def sinusoid(t: np.ndarray) -> np.ndarray:
    s = 0.01 * t
    lateral = 0.125 * np.sin(2 * np.pi * s / (1.0 / 3.0))
    radial = np.array([0.8, -0.6, 0.0])
    return START + np.outer(s, DIRECTION) + np.outer(lateral, radial)


def ramp(t: np.ndarray) -> np.ndarray:
    acc = (0.05**2 - 0.03**2) / 2.0
    return START + np.outer(0.03 * t + 0.5 * acc * t * t, DIRECTION)


def run(
    predictor,
    fn,
    duration_s: float,
    horizons=(1.0,),
    noise_m: float = 0.0,
    seed: int = 0,
    warmup_s: float = 3.0,
):
    """Feed ``fn`` at 5 Hz; return {h: errors (m)} of predictions made after warmup."""
    rng = np.random.default_rng(seed)
    errors = {h: [] for h in horizons}
    for t in np.arange(0.0, duration_s + 1e-9, 1.0 / RATE_HZ):
        z = fn(np.array([t]))[0] + rng.normal(0.0, noise_m, 3)
        predictor.update(t, Pose(tuple(z)))
        if t < warmup_s - 1e-9:
            continue
        for h in horizons:
            if t + h <= duration_s:
                truth = fn(np.array([t + h]))[0]
                errors[h].append(np.linalg.norm(predictor.predict(h).position - truth))
    return {h: np.array(e) for h, e in errors.items()}


@pytest.mark.parametrize("name", ["kf", "kf-cv", "kf-ca"])
def test_line_noise_free_one_second_error_below_5mm(name):
    err = run(make_predictor(name), line, 20.0)[1.0]
    assert err.size > 50
    assert err.max() < 0.005


@pytest.mark.parametrize("name", ["kf", "kf-cv", "kf-ca"])
def test_line_noisy_one_second_error_below_15mm(name):
    err = run(make_predictor(name), line, 20.0, noise_m=0.005, seed=3)[1.0]
    assert np.percentile(err, 95) < 0.015
    assert err.mean() < 0.010


def test_line_velocity_within_2mm_per_s_after_3s():
    kf = make_predictor("kf")
    truth = 0.05 * DIRECTION
    for t in np.arange(0.0, 3.0 + 1e-9, 0.2):
        kf.update(t, Pose(tuple(line(np.array([t]))[0])))
    assert np.linalg.norm(kf.velocity() - truth) < 0.002


def test_line_velocity_with_noise_is_close_on_average():
    kf = make_predictor("kf")
    rng = np.random.default_rng(1)
    truth = 0.05 * DIRECTION
    errs = []
    for t in np.arange(0.0, 20.0 + 1e-9, 0.2):
        kf.update(t, Pose(tuple(line(np.array([t]))[0] + rng.normal(0, 0.005, 3))))
        if t >= 3.0:
            errs.append(np.linalg.norm(kf.velocity() - truth))
    # 5 mm position noise at 5 Hz: measured mean about 2.5 mm/s over many seeds.
    assert np.mean(errs) < 0.004


def test_cv_filter_on_circle_grows_with_horizon_within_measured_bound():
    # Worst conveyor circle: radius 0.3 m at 3 cm/s. Measured mean / max errors of the
    # default kf-cv after 3 s: 0.5 s 3.8 / 4.0 mm, 1 s 6.6 / 6.9 mm, 2 s 14.4 / 15.0 mm.
    err = run(make_predictor("kf-cv"), lambda t: circle(t), 1.0 / 0.03, (0.5, 1.0, 2.0))
    means = [err[h].mean() for h in (0.5, 1.0, 2.0)]
    assert means[0] < means[1] < means[2]
    assert err[0.5].max() < 0.005
    assert err[1.0].max() < 0.008
    assert err[2.0].max() < 0.016


def test_ca_beats_cv_on_circle_and_ramp():
    for fn, duration in ((circle, 1.0 / 0.03), (ramp, 25.0)):
        cv = run(make_predictor("kf-cv"), fn, duration)[1.0].mean()
        ca = run(make_predictor("kf-ca"), fn, duration)[1.0].mean()
        assert ca < cv


def test_sinusoid_error_bounded():
    err = run(make_predictor("kf"), sinusoid, 100.0, (1.0, 2.0))
    assert err[1.0].mean() < 0.008
    assert err[2.0].mean() < 0.016


def test_irregular_time_stamps():
    rng = np.random.default_rng(0)
    ts = np.sort(np.arange(0.0, 20.0, 0.2) + rng.uniform(-0.08, 0.08, 100))
    kf = make_predictor("kf")
    for t in ts:
        kf.update(t, Pose(tuple(line(np.array([t]))[0])))
    truth = line(np.array([kf.last_time + 1.0]))[0]
    assert np.linalg.norm(kf.predict(1.0).position - truth) < 1e-6


def test_initialisation_from_first_two_observations():
    kf = KalmanPredictor("ca")
    kf.update(0.0, Pose((1.0, 2.0, 3.0)))
    assert not kf.ready
    np.testing.assert_allclose(kf.state[:3], [1.0, 2.0, 3.0])
    kf.update(0.5, Pose((1.1, 2.0, 2.9)))
    assert kf.ready
    np.testing.assert_allclose(kf.velocity(), [0.2, 0.0, -0.2])
    np.testing.assert_allclose(kf.predict(1.0).position, [1.3, 2.0, 2.7])


def test_state_and_covariance_shapes():
    for model, n in (("cv", 6), ("ca", 9)):
        kf = KalmanPredictor(model)
        for t in np.arange(0.0, 2.0, 0.2):
            kf.update(t, Pose(tuple(line(np.array([t]))[0])))
        assert kf.state.shape == (n,)
        cov = kf.covariance
        assert cov.shape == (n, n)
        np.testing.assert_allclose(cov, cov.T)
        assert np.all(np.linalg.eigvalsh(cov) > 0)


def test_process_noise_matrices():
    for n in (2, 3):
        q = process_noise(n, 0.2)
        np.testing.assert_allclose(q, q.T)
        assert np.all(np.linalg.eigvalsh(q) > 0)
    np.testing.assert_allclose(transition(3, 2.0) @ [1.0, 1.0, 1.0], [5.0, 3.0, 1.0])


def test_per_axis_parameters():
    kf = KalmanPredictor("cv", q=[1e-5, 1e-5, 1e-7], sigma=[0.005, 0.005, 0.002])
    err = run(kf, line, 20.0)[1.0]
    assert err.max() < 0.005


def test_bad_parameters_raise():
    from dyngrasp.errors import DyngraspError

    with pytest.raises(DyngraspError):
        KalmanPredictor("cj")
    with pytest.raises(DyngraspError):
        KalmanPredictor("cv", sigma=0.0)
    with pytest.raises(DyngraspError):
        KalmanPredictor("ca", q=-1.0)


def test_tune_and_evaluate_helpers_run():
    tracks = [t for t in standard_tracks(1, seed=0) if t.kind in ("line", "ramp")]
    res = tune("ca", qs=[1e-8, 3e-7], sigmas=(0.005,), tracks=tracks)
    assert (res.q, res.sigma) in {(k[0], k[1]) for k in res.scores}
    assert res.score_m == min(res.scores.values())
    assert "best" in res.table()
    stats = evaluate(lambda: make_predictor("kf"), tracks, noise_m=0.0)
    assert set(stats) == {"line", "ramp"}
    assert stats["line"][1.0]["mean"] < 1e-6

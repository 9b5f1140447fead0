"""Predictor interface: readiness, duplicates, orientation, simple predictors, factory."""

from __future__ import annotations

import numpy as np
import pytest

from dyngrasp.errors import DyngraspError
from dyngrasp.geometry import Pose, angle_between_rotations, quat_multiply, quat_to_matrix, yaw_quat
from dyngrasp.prediction import (
    PREDICTOR_NAMES,
    ConstantVelocityPredictor,
    KalmanPredictor,
    LastPosePredictor,
    OraclePredictor,
    Predictor,
    make_predictor,
)

TILT = np.array([np.sin(0.6), 0.0, 0.0, np.cos(0.6)])  # 1.2 rad about x: lying tilted


def line_pose(t: float) -> Pose:
    p = np.array([0.5, -0.3, 0.05]) + 0.04 * t * np.array([0.0, 1.0, 0.0])
    return Pose(tuple(p), (0.0, 0.0, 0.0, 1.0))


def spinning_pose(t: float, rate: float = 0.5, yaw0: float = 2.5) -> Pose:
    """Object on a circle of radius 0.5 m, tilted, turning about world z at ``rate``."""
    a = 0.2 + 0.05 * t
    q = quat_multiply(yaw_quat(yaw0 + rate * t), TILT)
    return Pose((0.5 * np.cos(a), 0.5 * np.sin(a), 0.1), tuple(q))


def rotation_error(q_a, q_b) -> float:
    return float(angle_between_rotations(quat_to_matrix(np.array(q_a)), quat_to_matrix(q_b)))


def feed(predictor: Predictor, fn, duration_s: float, rate_hz: float = 5.0) -> Predictor:
    for t in np.arange(0.0, duration_s + 1e-9, 1.0 / rate_hz):
        predictor.update(float(t), fn(float(t)))
    return predictor


@pytest.mark.parametrize("name", ["kf", "kf-cv", "kf-ca", "cv"])
def test_predict_before_ready_returns_last_pose(name):
    p = make_predictor(name)
    assert not p.ready
    with pytest.raises(DyngraspError):
        p.predict(1.0)
    pose = spinning_pose(0.0)
    p.update(0.0, pose)
    assert not p.ready
    out = p.predict_many([0.0, 1.0, 2.0])
    np.testing.assert_allclose(out, np.tile(pose.to_list(), (3, 1)))
    p.update(0.2, spinning_pose(0.2))
    assert p.ready


@pytest.mark.parametrize("name", ["kf", "kf-cv", "kf-ca", "cv", "none"])
def test_duplicate_and_out_of_order_time_stamps_are_skipped(name):
    a = feed(make_predictor(name), line_pose, 5.0)
    b = make_predictor(name)
    for t in np.arange(0.0, 5.0 + 1e-9, 0.2):
        assert b.update(float(t), line_pose(float(t)))
        assert not b.update(float(t), line_pose(float(t) + 0.3))
        assert not b.update(float(t) - 0.1, line_pose(0.0))
    np.testing.assert_allclose(a.predict_many([0.0, 1.0]), b.predict_many([0.0, 1.0]))
    np.testing.assert_allclose(a.velocity(), b.velocity())
    assert a.num_observations == b.num_observations == 26


def test_predict_many_matches_predict():
    p = feed(make_predictor("kf"), spinning_pose, 6.0)
    h = np.array([0.0, 0.5, 1.0, 2.0])
    many = p.predict_many(h)
    assert many.shape == (4, 7)
    for i, hi in enumerate(h):
        np.testing.assert_allclose(many[i], p.predict(float(hi)).to_list())
    np.testing.assert_allclose(np.linalg.norm(many[:, 3:], axis=1), 1.0)


def test_turning_about_z_is_the_quaternion_product_bit_for_bit():
    """The yaw extrapolation's product equals ``quat_multiply(yaw_quat(yaw), q)`` in every
    bit, signed zeros included."""
    from dyngrasp.prediction.base import turned_about_z

    rng = np.random.default_rng(5)
    for k in range(300):
        q = rng.normal(size=4)
        if k % 3 == 0:
            q[rng.integers(4, size=2)] = rng.choice([0.0, -0.0], size=2)
        q /= np.linalg.norm(q)
        yaw = rng.normal(0.0, 2.0, 9)
        yaw[:2] = (0.0, -0.0)
        got, want = turned_about_z(yaw, q), quat_multiply(yaw_quat(yaw), q[None])
        assert got.tobytes() == want.tobytes()


@pytest.mark.parametrize("name", ["kf", "kf-cv", "cv"])
def test_yaw_rate_of_a_tilted_spinning_object(name):
    # 0.5 rad/s for 20 s: the yaw wraps past +-pi more than once.
    p = feed(make_predictor(name), spinning_pose, 20.0)
    assert p.yaw_rate() == pytest.approx(0.5, abs=1e-6)
    for h in (0.0, 1.0, 2.0):
        truth = spinning_pose(p.last_time + h).quat
        assert rotation_error(p.predict(h).quat, truth) < 1e-6


def test_yaw_rate_robust_to_noise_and_a_flipped_reading():
    rng = np.random.default_rng(0)
    p = make_predictor("kf")
    for t in np.arange(0.0, 10.0 + 1e-9, 0.2):
        pose = spinning_pose(t, rate=0.1)
        yaw_noise = rng.normal(0.0, np.radians(1.0))
        if abs(t - 9.4) < 1e-9:
            yaw_noise = np.pi  # one reading of a symmetric object detected the wrong way
        q = quat_multiply(yaw_quat(yaw_noise), np.array(pose.quat))
        p.update(t, Pose(pose.position, tuple(q)))
    assert p.yaw_rate() == pytest.approx(0.1, abs=0.02)
    err = rotation_error(p.predict(1.0).quat, spinning_pose(p.last_time + 1.0, rate=0.1).quat)
    assert err < np.radians(3.0)


def test_non_rotating_object_keeps_orientation():
    p = feed(make_predictor("kf"), line_pose, 5.0)
    assert p.yaw_rate() == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(p.predict(2.0).quat, (0.0, 0.0, 0.0, 1.0), atol=1e-12)


def test_none_returns_last_observation_and_still_estimates_velocity():
    p = make_predictor("none")
    assert isinstance(p, LastPosePredictor)
    feed(p, spinning_pose, 5.0)
    assert p.ready
    last = spinning_pose(5.0).to_list()
    np.testing.assert_allclose(p.predict_many([0.0, 1.0, 2.0]), np.tile(last, (3, 1)))
    v = p.velocity()
    assert 0.02 < np.linalg.norm(v) < 0.03  # 0.05 rad/s on a 0.5 m circle
    assert p.yaw_rate() == 0.0


def test_finite_difference_predictor():
    p = make_predictor("cv")
    assert isinstance(p, ConstantVelocityPredictor)
    p.update(0.0, Pose((0.0, 0.0, 0.0)))
    p.update(0.2, Pose((0.01, 0.0, 0.0)))
    p.update(0.6, Pose((0.03, 0.02, 0.0)))
    np.testing.assert_allclose(p.velocity(), [0.05, 0.05, 0.0])
    np.testing.assert_allclose(p.predict(1.0).position, [0.08, 0.07, 0.0])


def test_oracle_returns_true_future_pose():
    p = make_predictor("oracle", fn=spinning_pose)
    assert isinstance(p, OraclePredictor)
    p.update(3.0, line_pose(3.0))  # the observation only sets the clock
    assert p.ready
    for h in (0.0, 1.0, 2.5):
        np.testing.assert_allclose(p.predict(h).to_list(), spinning_pose(3.0 + h).to_list())
    a = 0.2 + 0.05 * 3.0
    np.testing.assert_allclose(
        p.velocity(), 0.025 * np.array([-np.sin(a), np.cos(a), 0.0]), atol=1e-6
    )
    assert p.yaw_rate() == pytest.approx(0.5, abs=1e-6)


def test_oracle_needs_fn():
    with pytest.raises(DyngraspError, match="fn"):
        make_predictor("oracle")


def test_path_predictor_carries_the_last_observation_along_the_path():
    """Prediction = last observed pose + the path's displacement over the horizon, with
    the observed orientation; the observed offset from the path is kept."""

    def path(t: float) -> np.ndarray:
        return np.array([0.5 + 0.01 * t, 0.1 * np.sin(t), 0.02])

    p = make_predictor("path", path=path)
    q = (0.0, 0.0, np.sin(0.3), np.cos(0.3))
    offset = np.array([0.003, -0.002, 0.05])
    p.update(2.0, Pose(tuple(path(2.0) + offset), q))
    assert p.ready
    for h in (0.0, 1.0, 2.5):
        got = p.predict(h)
        np.testing.assert_allclose(got.position, path(2.0 + h) + offset, atol=1e-12)
        np.testing.assert_allclose(got.quat, q, atol=1e-9)
    np.testing.assert_allclose(p.velocity(), [0.01, 0.1 * np.cos(2.0), 0.0], atol=1e-6)


def test_path_predictor_needs_a_path():
    with pytest.raises(DyngraspError, match="path"):
        make_predictor("path")


def test_unknown_name_lists_choices():
    with pytest.raises(DyngraspError) as info:
        make_predictor("rnn")
    assert isinstance(info.value, ValueError)
    for name in PREDICTOR_NAMES:
        assert name in str(info.value)


def test_factory_models():
    assert make_predictor("kf-cv").model == "cv"
    assert make_predictor("kf-ca").model == "ca"
    assert make_predictor("KF").model == "ca"
    assert make_predictor("kf", model="cv").model == "cv"
    assert make_predictor("kf", q=1e-6).q.tolist() == [1e-6] * 3


def test_reset_forgets_everything():
    p = feed(KalmanPredictor(), spinning_pose, 5.0)
    p.reset()
    assert not p.ready and p.last_time is None and p.last_pose is None
    np.testing.assert_allclose(p.velocity(), 0.0)
    assert p.yaw_rate() == 0.0
    feed(p, line_pose, 3.0)
    np.testing.assert_allclose(p.velocity(), [0.0, 0.04, 0.0], atol=1e-9)


def test_bad_observations_raise():
    p = KalmanPredictor()
    with pytest.raises(DyngraspError):
        p.update(float("nan"), line_pose(0.0))
    with pytest.raises(DyngraspError):
        p.update(0.0, Pose((0.0, float("inf"), 0.0)))
    with pytest.raises(DyngraspError):
        p.update(0.0, Pose((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0)))
    assert p.update(0.0, [0.1, 0.2, 0.3, 0.0, 0.0, 0.0, 2.0])  # 7-vector, normalised
    np.testing.assert_allclose(p.last_pose.quat, (0.0, 0.0, 0.0, 1.0))
    p.update(0.2, line_pose(0.2))
    with pytest.raises(DyngraspError):
        p.predict_many([1.0, float("nan")])

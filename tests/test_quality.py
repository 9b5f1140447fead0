"""Motion-aware grasp quality: features, numpy inference, weights on disk."""

from __future__ import annotations

import numpy as np
import pytest

from dyngrasp.errors import DyngraspError
from dyngrasp.geometry import make_transform, rotation_x, rotation_z
from dyngrasp.grasps.grasp_set import GraspSet, backoff
from dyngrasp.quality.features import (
    FEATURE_NAMES,
    N_FEATURES,
    direction_in_object_frame,
    motion_features,
)
from dyngrasp.quality.model import PARAM_NAMES, MotionAwareModel


def _grasps(n: int = 5, seed: int = 0) -> GraspSet:
    rng = np.random.default_rng(seed)
    g = np.stack(
        [
            make_transform(
                rotation_z(rng.uniform(0, 6)) @ rotation_x(rng.uniform(0, 3)),
                rng.uniform(-0.05, 0.05, 3),
            )
            for _ in range(n)
        ]
    )
    return GraspSet("cube", "ur5", g, backoff(g, 0.075), np.ones(n), np.full(n, 0.05))


def _params(hidden: int = 16, seed: int = 1) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    return {
        "mean": rng.normal(0, 0.1, N_FEATURES).astype(np.float32),
        "std": rng.uniform(0.5, 2.0, N_FEATURES).astype(np.float32),
        "w1": rng.normal(0, 0.4, (N_FEATURES, hidden)).astype(np.float16),
        "b1": rng.normal(0, 0.1, hidden).astype(np.float16),
        "w2": rng.normal(0, 0.3, (hidden, hidden)).astype(np.float16),
        "b2": rng.normal(0, 0.1, hidden).astype(np.float16),
        "w3": rng.normal(0, 0.3, (hidden, 1)).astype(np.float16),
        "b3": rng.normal(0, 0.1, 1).astype(np.float16),
    }


def test_feature_order_and_shape():
    gs = _grasps(4)
    x = motion_features(gs.grasps, gs.pregrasps, 0.03, 0.5)
    assert x.shape == (4, N_FEATURES) == (4, 21)
    assert len(FEATURE_NAMES) == 21
    np.testing.assert_allclose(x[:, 0:3], gs.grasps[:, :3, 3])
    np.testing.assert_allclose(x[:, 3:6], gs.grasps[:, :3, 0])
    np.testing.assert_allclose(x[:, 6:9], gs.grasps[:, :3, 1])
    np.testing.assert_allclose(x[:, 9:12], gs.pregrasps[:, :3, 3])
    np.testing.assert_allclose(x[:, 12:15], gs.pregrasps[:, :3, 0])
    np.testing.assert_allclose(x[:, 15:18], gs.pregrasps[:, :3, 1])
    np.testing.assert_allclose(x[:, 18], 0.03)
    np.testing.assert_allclose(x[:, 19], np.sin(0.5))
    np.testing.assert_allclose(x[:, 20], np.cos(0.5))
    per_row = motion_features(gs.grasps, gs.pregrasps, np.full(4, 0.03), np.full(4, 0.5))
    np.testing.assert_array_equal(per_row, x)


def test_grasp_pregrasp_swap_changes_features():
    gs = _grasps(6)
    x = motion_features(gs.grasps, gs.pregrasps, 0.02, 1.0)
    swapped = motion_features(gs.pregrasps, gs.grasps, 0.02, 1.0)
    assert np.all(np.linalg.norm(x - swapped, axis=1) > 0.1)
    np.testing.assert_allclose(swapped[:, 0:3], x[:, 9:12])
    with pytest.raises(ValueError):
        motion_features(gs.grasps, gs.pregrasps[:3], 0.02, 1.0)


def test_direction_encoding_continuous_across_two_pi():
    gs = _grasps(3)
    eps = 1e-4
    below = motion_features(gs.grasps, gs.pregrasps, 0.02, 2 * np.pi - eps)
    above = motion_features(gs.grasps, gs.pregrasps, 0.02, eps)
    assert np.abs(below - above).max() < 3 * eps
    a = motion_features(gs.grasps, gs.pregrasps, 0.02, 0.7)
    b = motion_features(gs.grasps, gs.pregrasps, 0.02, 0.7 + 2 * np.pi)
    c = motion_features(gs.grasps, gs.pregrasps, 0.02, 0.7 - 4 * np.pi)
    np.testing.assert_allclose(a, b, atol=1e-12)
    np.testing.assert_allclose(a, c, atol=1e-12)


def test_direction_in_object_frame():
    yawed = make_transform(rotation_z(np.pi / 2), np.array([0.3, 0.1, 0.05]))
    # World +x is the object's -y: 270 degrees about its z.
    assert direction_in_object_frame([0.05, 0, 0], yawed) == pytest.approx(1.5 * np.pi)
    assert direction_in_object_frame([0, 0.05, 0], yawed) == pytest.approx(0.0)
    assert direction_in_object_frame([0.03, 0.03, 0.01], np.eye(4)) == pytest.approx(np.pi / 4)
    for angle in np.linspace(-7, 7, 29):
        d = direction_in_object_frame([np.cos(angle), np.sin(angle), 0.0], np.eye(4))
        assert 0.0 <= d < 2 * np.pi
        assert np.cos(d) == pytest.approx(np.cos(angle)) and np.sin(d) == pytest.approx(
            np.sin(angle)
        )


def test_numpy_forward_equals_torch():
    import torch

    from dyngrasp.quality.train import load_into_torch

    params = _params(hidden=64)
    model = MotionAwareModel(params)
    net = load_into_torch(params)
    gs = _grasps(50, seed=3)
    rng = np.random.default_rng(4)
    v = rng.uniform(0.005, 0.05, 50)
    d = rng.uniform(0, 2 * np.pi, 50)
    x = motion_features(gs.grasps, gs.pregrasps, v, d)
    x_std = (x - params["mean"].astype(np.float64)) / params["std"].astype(np.float64)
    with torch.no_grad():
        ref = torch.sigmoid(net(torch.from_numpy(x_std.astype(np.float32)))).numpy()
    np.testing.assert_allclose(model.forward(x), ref, atol=1e-5)
    np.testing.assert_allclose(model.predict(gs, v, d, exact=True), ref, atol=1e-5)


def test_predict_shapes_and_table():
    model = MotionAwareModel(_params(), {"speed_range_mps": [0.005, 0.05]})
    gs = _grasps(7)
    assert model.predict(gs, 0.02, 1.0).shape == (7,)
    assert model.predict(gs, np.full(7, 0.02), np.linspace(0, 6, 7)).shape == (7,)
    assert model.predict(gs.subset(np.arange(0)), 0.02, 1.0).shape == (0,)
    p = model.predict(gs, 0.02, 1.0)
    assert np.all((p > 0) & (p < 1))
    # Speeds are clamped to the trained range.
    np.testing.assert_allclose(model.predict(gs, 0.0, 1.0), model.predict(gs, 0.005, 1.0))
    assert not model.has_table(gs)
    model.prepare(gs)
    assert model.has_table(gs)
    speeds, directions = model.table_grid()
    # Exact at the grid nodes, close in between.
    np.testing.assert_allclose(
        model.predict(gs, speeds[3], directions[10]),
        model.predict(gs, speeds[3], directions[10], exact=True),
        atol=1e-5,
    )
    rng = np.random.default_rng(2)
    for _ in range(10):
        v, d = rng.uniform(0.005, 0.05), rng.uniform(-7, 7)
        np.testing.assert_allclose(
            model.predict(gs, v, d), model.predict(gs, v, d, exact=True), atol=0.02
        )
    v, d = rng.uniform(0.005, 0.05, 7), rng.uniform(0, 7, 7)
    np.testing.assert_allclose(
        model.predict(gs, v, d), model.predict(gs, v, d, exact=True), atol=0.02
    )


def test_missing_weights_name_the_build_command(tmp_path):
    command = "dyngrasp build all --robot ur5 --object cube"
    with pytest.raises(DyngraspError, match=command):
        MotionAwareModel.load("ur5", "cube", directory=tmp_path)
    bad = tmp_path / "mico" / "cube.npz"
    bad.parent.mkdir()
    bad.write_bytes(b"not an npz")
    with pytest.raises(DyngraspError, match="--robot mico --object cube"):
        MotionAwareModel.load("mico", "cube", directory=tmp_path)


def test_weights_round_trip_without_pickle(tmp_path):
    params = _params()
    path = tmp_path / "ur5" / "cube.npz"
    path.parent.mkdir()
    np.savez_compressed(path, **params)
    with np.load(path, allow_pickle=False) as z:
        assert set(z.files) == set(PARAM_NAMES)
    model = MotionAwareModel.load("ur5", "cube", directory=tmp_path)
    gs = _grasps(4)
    np.testing.assert_allclose(
        model.predict(gs, 0.03, 2.0), MotionAwareModel(params).predict(gs, 0.03, 2.0), atol=1e-6
    )


def test_shipped_models_load_and_predict():
    """The shipped models (data/quality, full builds of 10,000 attempts) are tabulated for
    the shipped databases, and learnt the protocol's physics: at 5 cm/s, a side grasp
    succeeds when the object moves toward its palm, not when it moves away."""
    from dyngrasp.grasps.database import database_path, load_grasp_database
    from dyngrasp.quality.model import weights_path

    for robot in ("ur5", "mico"):
        for name in ("mustard_bottle", "cube"):
            assert weights_path(robot, name).exists() and database_path(robot, name).exists()
            model = MotionAwareModel.load(robot, name)
            gs = load_grasp_database(robot, name)
            assert model.has_table(gs)
            assert not model.meta["quick"]
            assert model.meta["collection"]["n_attempts"] == 10_000
            np.testing.assert_allclose(
                model.predict(gs, 0.03, 1.0), model.predict(gs, 0.03, 1.0, exact=True), atol=0.02
            )
            approach = gs.grasps[:, :3, 2]
            side = np.flatnonzero(np.linalg.norm(approach[:, :2], axis=1) > 0.9)
            assert len(side) >= 10
            away = np.arctan2(approach[side, 1], approach[side, 0])
            sides = gs.subset(side)
            toward_p = model.predict(sides, 0.05, away + np.pi)
            away_p = model.predict(sides, 0.05, away)
            assert np.all(toward_p > away_p)
            assert toward_p.mean() - away_p.mean() > 0.4

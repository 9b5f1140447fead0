"""The tracking traces of the executed approach's motion-aware data: their frames, the
recorder, the attempts that replay them, and the ranking metrics."""

from __future__ import annotations

from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest

from dyngrasp.geometry import Pose, make_transform, rotation_z
from dyngrasp.grasps.database import load_grasp_database
from dyngrasp.quality import tracking
from dyngrasp.quality.collect import (
    DATA_PROTOCOLS,
    CollectConfig,
    MovingPadGripper,
    attempt_params,
)
from dyngrasp.quality.ranking import ranking_metrics
from dyngrasp.quality.tracking import TrackingSample
from dyngrasp.robots import get_robot


def _sample(n: int = 8, speeds=None, t: int = tracking.TRACE_SAMPLES) -> TrackingSample:
    speeds = np.linspace(0.01, 0.05, n) if speeds is None else np.asarray(speeds, float)
    hand = np.zeros((len(speeds), t, 3))
    hand[:, :, 0] = 0.01  # 1 cm ahead along the motion
    hand[:, :, 1] = np.linspace(-0.02, 0.0, t)  # closing in along the approach
    return TrackingSample(
        speed_mps=speeds,
        hand_m=hand,
        hand_angle_rad=np.full((len(speeds), t), 0.01),
        valid=np.full(len(speeds), t),
        belief_m=np.tile([-0.003, 0.001, 0.0], (len(speeds), 1)),
    )


def test_motion_basis_is_orthonormal_with_u_along_the_motion():
    b = tracking.motion_basis(np.array([0.0, 0.03, 0.0]), np.array([0.0, 0.0, 1.0]))
    np.testing.assert_allclose(b @ b.T, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(b[0], [0, 1, 0])
    np.testing.assert_allclose(b[1], [0, 0, 1])
    # an approach along the motion falls back to the frame's x axis
    b = tracking.motion_basis(np.array([0.0, 0.0, 0.02]), np.array([0.0, 0.0, 1.0]))
    np.testing.assert_allclose(b[1], [1, 0, 0])
    assert tracking.motion_basis(np.zeros(3), np.array([0.0, 0.0, 1.0])) is None


def test_offsets_carry_over_by_the_motion_and_scale_the_lag_with_speed():
    s = _sample(speeds=[0.02])
    # the attempt's motion along the pre-grasp frame's x at twice the trace's speed
    off = tracking.hand_offset(s, 0, np.array([0.04, 0.0, 0.0]), 0.04)
    np.testing.assert_allclose(off[:, 0], 0.02)  # 1 cm at 2 cm/s is 2 cm at 4 cm/s
    np.testing.assert_allclose(off[:, 2], s.hand_m[0, :, 1])  # along the approach, as is
    np.testing.assert_allclose(off[:, 1], 0.0, atol=1e-12)
    b = tracking.belief_offset(s, 0, np.pi / 2)  # motion along world y
    np.testing.assert_allclose(b, [-0.001, -0.003, 0.0], atol=1e-12)


def test_draw_picks_among_the_nearest_speeds():
    s = _sample(n=200, speeds=np.linspace(0.01, 0.05, 200))
    rng = np.random.default_rng(0)
    rows = [tracking.draw(s, 0.03, rng) for _ in range(200)]
    assert min(rows) >= 100 - tracking.NEAREST // 2 - 1
    assert max(rows) < 100 + tracking.NEAREST // 2 + 1
    assert all(0 <= tracking.draw(s, v, rng) < 200 for v in (0.0, 0.1))


def test_sample_round_trip_without_pickle(tmp_path):
    s = _sample()
    s.save(tmp_path / "t.npz")
    back = TrackingSample.load("ur5", tmp_path / "t.npz")
    for k in tracking.SAMPLE_ARRAYS:
        np.testing.assert_allclose(getattr(back, k), getattr(s, k), atol=1e-7)
    with pytest.raises(Exception, match="tracking_traces.py"):
        TrackingSample.load("ur5", tmp_path / "missing.npz")


class _FakeWorld:
    """The target moving along +x at 2 cm/s, the TCP 1 cm ahead of the pre-grasp."""

    def __init__(self, pregrasp: np.ndarray) -> None:
        self.t = 0.0
        self.pregrasp = pregrasp
        self.motion = SimpleNamespace(velocity=lambda t: np.array([0.02, 0.0, 0.0]))

    def target_pose(self) -> Pose:
        return Pose((0.02 * self.t, 0.0, 0.1), (0.0, 0.0, 0.0, 1.0))

    def tcp_pose(self) -> Pose:
        pre = self.target_pose().matrix() @ self.pregrasp
        return Pose.from_matrix(make_transform(np.eye(3), np.array([0.01, 0, 0])) @ pre)


def test_recorder_keeps_the_last_samples_of_one_grasp_until_cangrasp():
    pre = make_transform(rotation_z(0.3), np.array([0.0, -0.1, 0.05]))
    ctrl = SimpleNamespace(
        phase="track",
        current=3,
        grasps=SimpleNamespace(pregrasps={3: pre, 4: pre}),
        predictor=SimpleNamespace(predict=lambda h: Pose((0.0, 0.0, 0.1), (0, 0, 0, 1))),
    )
    world = _FakeWorld(pre)
    rec = tracking.TraceRecorder()
    rec.start(world, ctrl)
    for k in range(1, 12 * 10 + 1):  # 10 samples of grasp 4, then 50 of grasp 3
        ctrl.current = 4 if k <= 120 else 3
        world.t = k / 240
        rec.after_step(world)
    for k in range(121, 121 + 12 * 50):
        world.t = k / 240
        rec.after_step(world)
    assert rec.trace is None
    ctrl.phase = "grasping"
    rec.cycle(None)
    trace = rec.trace
    assert trace["valid"] == tracking.TRACE_SAMPLES
    np.testing.assert_allclose(trace["hand_m"][:, 0], 0.01, atol=1e-9)  # ahead along u
    np.testing.assert_allclose(trace["hand_m"][:, 1:], 0.0, atol=1e-9)
    assert trace["speed_mps"] == pytest.approx(0.02)
    # the estimate (at x = 0) trails the true object along the motion
    assert trace["belief_m"][0] == pytest.approx(-0.02 * world.t)


def test_the_executed_approach_data_protocol():
    cfg = DATA_PROTOCOLS["dyngrasp"]
    assert cfg.approach == "follow" and cfg.tracking and cfg.hand_follow == 1.0
    assert set(DATA_PROTOCOLS) == {"paper", "dyngrasp"}
    assert DATA_PROTOCOLS["paper"] == CollectConfig()
    with pytest.raises(ValueError, match="follow"):
        CollectConfig(tracking=True)
    with pytest.raises(ValueError, match="approach"):
        CollectConfig(approach="teleport")
    # the paper's draws are unchanged by the tracking fields; the executed approach's
    # attempts draw a trace near their speed
    s = _sample(n=100)
    a = attempt_params(cfg, 5, 100, s)
    b = attempt_params(CollectConfig(), 5, 100)
    assert (a.speed_mps, a.direction_world_rad) == (b.speed_mps, b.direction_world_rad)
    assert b.tracking_row == -1 and 0 <= a.tracking_row < 100
    assert np.linalg.norm(a.tracking_axis) == pytest.approx(1.0)


def test_replayed_trace_then_approach_grasps_and_repeats_itself():
    """A hand that tracked 1 cm ahead and closed in along its approach, then ran the
    controller's final approach: the cube is grasped, and again step for step."""
    grasps = load_grasp_database("ur5", "cube")
    cfg = replace(DATA_PROTOCOLS["dyngrasp"], n_attempts=1)
    s = _sample(n=4)
    hand = MovingPadGripper(get_robot("ur5"), "cube", solver_residual=cfg.solver_residual)
    try:
        a = replace(attempt_params(cfg, 0, len(grasps), s), tracking_row=1)
        run = lambda: hand.attempt(  # noqa: E731
            grasps.grasps[0], grasps.pregrasps[0], grasps.width_m[0], a, cfg, s
        )
        first = run()
        assert first.success
        replay = (tracking.TRACE_SAMPLES - 1) * 12
        assert first.steps > replay + round(cfg.approach_s * 240)
        assert run() == first
    finally:
        hand.close()


def test_ranking_metrics_of_a_perfect_and_a_tied_model():
    rng = np.random.default_rng(3)
    n, m = 20, 4000
    good = np.arange(n) < 10  # grasps 0-9 always succeed, the rest never
    grasp = rng.integers(0, n, m)
    speed = rng.uniform(0.005, 0.05, m)
    direction = rng.uniform(0, 2 * np.pi, m)
    success = good[grasp]
    perfect = ranking_metrics(lambda v, d: good.astype(float), grasp, speed, direction, success)
    for b in perfect["by_speed"]:
        assert b["top_success"] == 1.0
        assert b["random_success"] == pytest.approx(0.5, abs=0.1)
    tied = ranking_metrics(lambda v, d: np.ones(n), grasp, speed, direction, success)
    assert tied["spread"][0]["mean_at_or_above_tie"] == n
    assert tied["spread"][0]["mean_top_range"] == 0.0
    worst = ranking_metrics(lambda v, d: 1.0 - good, grasp, speed, direction, success)
    assert all(b["top_success"] == 0.0 for b in worst["by_speed"])


def test_each_protocol_has_its_models_and_a_missing_one_names_its_build(tmp_path, monkeypatch):
    import dyngrasp.quality.model as qm
    from dyngrasp.cli.common import missing_artifacts
    from dyngrasp.errors import DyngraspError
    from dyngrasp.quality.model import MODEL_PROTOCOLS, MotionAwareModel, weights_path

    assert set(MODEL_PROTOCOLS) == set(DATA_PROTOCOLS)
    assert weights_path("ur5", "cube", tmp_path) == tmp_path / "ur5" / "cube.npz"
    assert weights_path("ur5", "cube", tmp_path, "dyngrasp") == (
        tmp_path / "dyngrasp" / "ur5" / "cube.npz"
    )
    with pytest.raises(DyngraspError, match="choose one of paper, dyngrasp"):
        weights_path("ur5", "cube", tmp_path, "mine")
    with pytest.raises(DyngraspError, match="--data-protocol dyngrasp"):
        MotionAwareModel.load("ur5", "cube", tmp_path, protocol="dyngrasp")

    def nothing_built(robot, obj, directory=None, protocol="paper"):
        return weights_path(robot, obj, tmp_path, protocol)

    monkeypatch.setattr(qm, "weights_path", nothing_built)
    (line,) = missing_artifacts("ur5", {"motion-aware"}, ["cube"], "dyngrasp")
    assert "dyngrasp motion-aware models" in line and "--data-protocol dyngrasp" in line
    assert missing_artifacts("ur5", {"motion-aware"}, ["cube", "sugar_box"], "dyngrasp") == [
        "the dyngrasp motion-aware models: build them with `dyngrasp build motion-aware "
        "--robot ur5 --object cube,sugar_box --data-protocol dyngrasp`"
    ]


def test_quick_build_of_the_executed_approach(tmp_path):
    """Its attempts and model go where the protocol's do; the file holds the 64-unit
    network alone, whose predictions are the exact network's."""
    from dyngrasp.quality.bench import bench_motion_aware
    from dyngrasp.quality.build import build_motion_aware
    from dyngrasp.quality.model import MotionAwareModel

    out = build_motion_aware(
        "ur5", "cube", quick=True, out_dir=tmp_path, progress=False, data_protocol="dyngrasp"
    )
    assert out["path"] == str(tmp_path / "dyngrasp" / "ur5" / "cube.npz")
    assert (tmp_path / "attempts" / "dyngrasp" / "ur5_cube").is_dir()
    model = MotionAwareModel.load("ur5", "cube", tmp_path, protocol="dyngrasp")
    meta = model.meta
    assert meta["data_protocol"] == "dyngrasp"
    assert meta["collection"]["config"]["approach"] == "follow"
    assert meta["collection"]["config"]["tracking"] is True
    grasps = load_grasp_database("ur5", "cube")
    assert model.params["w2"].shape == (64, 64) and model.meta["table"] is None
    assert not model.has_table(grasps)
    np.testing.assert_array_equal(
        model.predict(grasps, 0.03, 1.0), model.predict(grasps, 0.03, 1.0, exact=True)
    )
    bench = bench_motion_aware("ur5", tmp_path, ["cube"], repeat=5, protocol="dyngrasp")
    row = bench["per_object"]["cube"]
    assert row["table_max_abs_error"] is None and row["ranking"]["k"] == 10


def test_the_collection_key_follows_the_traces():
    grasps = load_grasp_database("ur5", "cube")
    from dyngrasp.quality.collect import collection_key, database_digest

    cfg, paper = DATA_PROTOCOLS["dyngrasp"], DATA_PROTOCOLS["paper"]
    digest = database_digest(grasps)
    s = _sample()
    moved = replace(s, belief_m=s.belief_m + 1e-3)
    assert s.digest() != moved.digest()
    assert cfg.key(digest, s.digest()) != cfg.key(digest, moved.digest())
    assert paper.key(digest, s.digest()) == paper.key(digest, moved.digest()) == paper.key(digest)
    committed = TrackingSample.load("ur5").digest()
    assert collection_key("ur5", cfg, grasps) == cfg.key(digest, committed)


def test_network_sizes_are_compared_on_the_same_attempts(tmp_path, monkeypatch):
    from benchmark_scripts import load

    monkeypatch.setenv("DYNGRASP_CACHE", str(tmp_path))
    rows = load("motion_aware_network").compare("ur5", "cube", "dyngrasp", 24, [8, 16])
    assert [r["hidden"] for r in rows] == [8, 16]
    assert rows[0]["attempts"] == rows[1]["attempts"] == 24
    assert rows[0]["positive_rate"] == rows[1]["positive_rate"]
    assert all(len(r["by_speed"]) == 3 and len(r["ties"]) == 3 for r in rows)
    assert list(tmp_path.glob("quality/ur5_cube_*/chunk_*.npz"))


def test_a_trial_s_trace_ends_where_its_approach_offset_says_the_hand_was():
    """The recorder's last sample and the result row's ``approach_offset`` are the same
    measurement (CANGRASP's cycle), written on the motion's bases."""
    from dyngrasp.motions.sampling import sample_task
    from dyngrasp.options import trial_values, with_protocol
    from dyngrasp.pipeline.trial import TrialOptions, run_trial

    task = sample_task("ur5", "linear", "cube", 0, 0)
    values = trial_values(with_protocol({"protocol": "dyngrasp"}))
    rec = tracking.TraceRecorder()
    result = run_trial(task, TrialOptions(method="rm", **values), observers=[rec]).to_dict()
    offset, trace = result["approach_offset"], rec.trace
    assert offset and trace is not None and 1 <= trace["valid"] <= tracking.TRACE_SAMPLES
    basis = tracking.motion_basis(np.array(offset["velocity_mps"]), np.array([0.0, 0.0, 1.0]))
    np.testing.assert_allclose(trace["hand_m"][-1], basis @ offset["tcp_m"], atol=1e-4)
    assert trace["hand_angle_rad"][-1] == pytest.approx(np.radians(offset["angle_deg"]), abs=1e-3)
    assert np.linalg.norm(trace["belief_m"]) == pytest.approx(
        np.linalg.norm(offset["estimate_m"]), abs=1e-4
    )
    assert np.all(np.linalg.norm(trace["hand_m"][-trace["valid"] :], axis=1) <= 0.1 + 1e-9)


def test_a_model_is_ranked_on_fresh_attempts_of_either_data_protocol(tmp_path, monkeypatch):
    from benchmark_scripts import load
    from dyngrasp.quality.build import build_motion_aware

    monkeypatch.setenv("DYNGRASP_CACHE", str(tmp_path / "cache"))
    build_motion_aware(
        "ur5", "cube", quick=True, out_dir=tmp_path, progress=False, data_protocol="dyngrasp"
    )
    evaluate = load("motion_aware_ranking").evaluate
    row = evaluate("ur5", "cube", "paper", "dyngrasp", 16, 1, tmp_path)
    assert (row["data_protocol"], row["model_protocol"], row["seed"]) == ("paper", "dyngrasp", 1)
    assert sum(b["n"] for b in row["by_speed"]) <= 16 and len(row["ties"]) == 3
    assert list((tmp_path / "cache").glob("quality/ur5_cube_*/chunk_*.npz"))

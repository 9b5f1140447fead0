"""Motion-aware quality: the moving-pad attempts, resuming, and a quick build end to end."""

from __future__ import annotations

import json

import numpy as np
import pytest

from dyngrasp.grasps.database import load_grasp_database
from dyngrasp.quality.collect import (
    OUTCOMES,
    AttemptParams,
    CollectConfig,
    MovingPadGripper,
    attempt_params,
    collect,
)
from dyngrasp.robots import get_robot


def test_attempt_params_reproducible_and_spread():
    cfg = CollectConfig()
    a = [attempt_params(cfg, i, 100) for i in range(300)]
    assert [x.grasp for x in a[:3]] == [0, 1, 2] and a[100].grasp == 0
    assert attempt_params(cfg, 17, 100) == a[17]
    v = np.array([x.speed_mps for x in a])
    d = np.array([x.direction_world_rad for x in a])
    assert v.min() >= 0.005 and v.max() <= 0.05
    assert d.min() >= 0 and d.max() < 2 * np.pi
    for x in a:
        assert 0 <= x.direction_obj_rad < 2 * np.pi


def test_attempt_the_hand_does_not_follow_and_labels_are_deterministic():
    """The paper's protocol: the object moving away from a side grasp's palm at 5 cm/s
    leaves the closing fingers empty, moving toward it still ends in the hand; a hand
    that follows the object (hand_follow=1) grasps it either way. Repeating an attempt
    repeats its outcome step for step."""
    from dataclasses import replace

    grasps = load_grasp_database("ur5", "cube")
    approach = grasps.grasps[:, :3, 2]
    side = int(np.flatnonzero(np.linalg.norm(approach[:, :2], axis=1) > 0.9)[0])
    away = float(np.mod(np.arctan2(approach[side, 1], approach[side, 0]), 2 * np.pi))
    toward = float(np.mod(away + np.pi, 2 * np.pi))
    cfg = CollectConfig()
    assert cfg.hand_follow == 0.0 and cfg.noise_xy_m == cfg.lag_s == 0.0
    hand = MovingPadGripper(get_robot("ur5"), "cube")
    try:

        def run(direction, c=cfg):
            a = AttemptParams(0, side, 0.05, direction, 0.0, 0.0, 0.0)
            pose, pre, width = grasps.grasps[side], grasps.pregrasps[side], grasps.width_m[side]
            return hand.attempt(pose, pre, width, a, c)

        first_away, first_toward = run(away), run(toward)
        assert not first_away.success and OUTCOMES[first_away.outcome] == "no_contact"
        assert first_toward.success
        assert run(away, replace(cfg, hand_follow=1.0)).success
        assert run(away) == first_away and run(toward) == first_toward
    finally:
        hand.close()


def test_collect_resumes_from_checkpoints(tmp_path, monkeypatch):
    grasps = load_grasp_database("ur5", "cube")
    cfg = CollectConfig(n_attempts=4, chunk=2)
    first = collect("ur5", "cube", grasps, cfg, progress=False, folder=tmp_path)
    assert len(first["success"]) == 4 and len(list(tmp_path.glob("chunk_*.npz"))) == 2
    assert np.all(first["steps"] > 0)

    def fail(*args, **kwargs):
        raise AssertionError("a checkpointed attempt ran again")

    monkeypatch.setattr(MovingPadGripper, "attempt", fail)
    again = collect("ur5", "cube", grasps, cfg, progress=False, folder=tmp_path)
    for k in first:
        np.testing.assert_array_equal(first[k], again[k])


def test_quick_build_end_to_end(tmp_path):
    """About 5 s on an idle machine (30 s with both cores busy: torch import, physics)."""
    from dyngrasp.quality.bench import bench_motion_aware
    from dyngrasp.quality.build import build_motion_aware
    from dyngrasp.quality.model import MotionAwareModel

    out = build_motion_aware("ur5", "cube", quick=True, out_dir=tmp_path, progress=False)
    assert out["n_attempts"] == 24
    meta = json.loads((tmp_path / "ur5" / "cube.json").read_text())
    assert meta["collection"]["n_attempts"] == 24
    assert meta["collection"]["n_attempts_target"] == 10_000
    assert meta["train"]["n_train"] + meta["train"]["n_test"] == 24
    assert meta["features"][18:] == ["speed_mps", "direction_sin", "direction_cos"]
    model = MotionAwareModel.load("ur5", "cube", directory=tmp_path)
    grasps = load_grasp_database("ur5", "cube")
    assert model.has_table(grasps)
    p = model.predict(grasps, 0.03, 1.0)
    assert p.shape == (len(grasps),)
    np.testing.assert_allclose(p, model.predict(grasps, 0.03, 1.0, exact=True), atol=0.02)
    # The sidecar's numbers are those of the attempts: outcome counts, positive rate, and
    # the held-out confusion counts behind accuracy, FPR and FNR.
    collection = meta["collection"]
    assert sum(collection["outcomes"].values()) == 24
    assert collection["positive_rate"] == collection["outcomes"]["success"] / 24
    t = meta["train"]["test_metrics"]
    assert t["tp"] + t["tn"] + t["fp"] + t["fn"] == t["n"] == meta["train"]["n_test"]
    assert t["accuracy"] == pytest.approx((t["tp"] + t["tn"]) / t["n"])
    if t["fp"] + t["tn"]:
        assert t["fpr"] == pytest.approx(t["fp"] / (t["fp"] + t["tn"]))
    if t["fn"] + t["tp"]:
        assert t["fnr"] == pytest.approx(t["fn"] / (t["fn"] + t["tp"]))
    # The benchmark reports the stored held-out metrics, averaged over its one object.
    bench = bench_motion_aware("ur5", directory=tmp_path, objects=["cube"], repeat=10)
    assert bench["objects"] == ["cube"] and bench["missing"] == []
    assert bench["paper"] == {"accuracy": 0.963, "fpr": 0.017, "fnr": 0.117}
    row = bench["per_object"]["cube"]
    for key in ("accuracy", "fpr", "fnr"):
        assert row[key] == t[key] == bench[key] == out[key]
    assert (row["n_train"], row["n_test"]) == (meta["train"]["n_train"], t["n"])
    assert row["positive_rate"] == collection["positive_rate"] == out["positive_rate"]
    assert row["n_attempts"] == 24
    assert row["facing_motion"]["data"] == meta["facing_motion_data"]
    # The ranking the filter needs, on the held-out attempts.
    assert meta["data_protocol"] == "paper"
    ranking = meta["ranking"]
    assert ranking["k"] == 10 and len(ranking["spread"]) == 3
    assert sum(b["n"] for b in ranking["by_speed"]) <= t["n"]


def test_cli_attempts_reaches_the_build(monkeypatch, capsys):
    import dyngrasp.quality.build as qb
    from dyngrasp.cli import main

    seen = {}

    def fake(robot, obj, quick=False, workers=1, n_attempts=None, data_protocol="paper", **kw):
        seen[(robot, obj)] = n_attempts
        seen["data_protocol"] = data_protocol
        return {"n_attempts": n_attempts}

    monkeypatch.setattr(qb, "build_motion_aware", fake)
    argv = ["build", "motion-aware", "--robot", "mico", "--object", "cube", "--attempts", "300"]
    assert main(argv) == 0
    assert seen == {("mico", "cube"): 300, "data_protocol": "paper"}
    assert main([*argv, "--data-protocol", "dyngrasp"]) == 0
    assert seen["data_protocol"] == "dyngrasp"
    with pytest.raises(SystemExit) as stop:
        main(["build", "motion-aware", "--attempts", "0"])
    assert stop.value.code == 2
    assert "--attempts" in capsys.readouterr().err

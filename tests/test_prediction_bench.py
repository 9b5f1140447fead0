"""Prediction benchmark: JSON shape, fairness settings, plot; the quick LSTM build."""

from __future__ import annotations

import json

import numpy as np
import pytest

from dyngrasp.prediction import LSTMPredictor
from dyngrasp.prediction.bench import (
    HORIZONS_S,
    MOTIONS,
    PREDICTORS,
    bench_prediction,
    format_table,
    kf_sigma_m,
)
from dyngrasp.prediction.lstm import VARIANTS, weights_paths


def test_bench_json_has_exact_keys(tmp_path):
    png = tmp_path / "bench.png"
    result = bench_prediction(noise_mm=5, png=str(png), n_tracks=1, seed=0)
    assert list(result) == list(PREDICTORS) == ["cv", "kf", "lstm"]
    for per_motion in result.values():
        assert list(per_motion) == list(MOTIONS)
        for per_h in per_motion.values():
            assert list(per_h) == ["0.5", "1.0", "2.0"]
            for cell in per_h.values():
                assert set(cell) == {"mean_mm", "p95_mm"}
                # 5 mm of noise spreads the errors: millimetres, the tail above the mean.
                assert 1.0 < cell["mean_mm"] < cell["p95_mm"]
    for motion in MOTIONS:
        kf = [result["kf"][motion][h]["mean_mm"] for h in ("0.5", "1.0", "2.0")]
        assert kf[0] < kf[1] < kf[2]  # the filter's error grows with the horizon
        # Finite differences of noisy positions are far worse than the filter.
        assert result["cv"][motion]["1.0"]["mean_mm"] > 3 * kf[1]
    json.dumps(result)
    assert png.stat().st_size > 10_000
    assert "lstm" in format_table(result)
    assert HORIZONS_S == (0.5, 1.0, 2.0)


def test_bench_is_reproducible_and_noise_matters():
    a = bench_prediction(noise_mm=0, n_tracks=1, seed=1)
    b = bench_prediction(noise_mm=0, n_tracks=1, seed=1)
    assert a == b
    assert a["cv"]["linear"]["1.0"]["mean_mm"] < 1e-6
    assert a["kf"]["linear"]["1.0"]["mean_mm"] < 0.1


def test_kf_sigma_matches_noise():
    assert kf_sigma_m(0) == 0.0005
    assert kf_sigma_m(5) == 0.005


@pytest.mark.slow
def test_quick_build_end_to_end(tmp_path):
    from dyngrasp.prediction.train_lstm import build_predictor

    summary = build_predictor(quick=True, out_dir=tmp_path)
    assert set(summary["variants"]) == set(VARIANTS)
    for variant in VARIANTS:
        npz, meta_path = weights_paths(tmp_path, variant)
        meta = json.loads(meta_path.read_text())
        assert meta["variant"] == variant and meta["quick"] is True
        # The quick configuration of the variant: its window, the ten horizons 0.2 .. 2 s,
        # two epochs of 20 sequences per family, and the best epoch's validation loss.
        windows = {"clean": (25, 25), "noisy": (50, 10)}
        assert (meta["window"], meta["min_window"]) == windows[variant]
        assert meta["horizons_s"] == pytest.approx([0.2 * k for k in range(1, 11)])
        assert (meta["epochs"], meta["seed"], meta["scale_m"]) == (2, 0, 0.1)
        assert meta["dataset"]["n_sequences_per_family"] == 20
        assert meta["val_loss"] == min(h["val_loss"] for h in meta["history"])
        assert summary["variants"][variant]["val_loss"] == meta["val_loss"]
        with np.load(npz, allow_pickle=False) as data:
            assert data["out_w"].dtype == np.float32
        pred = LSTMPredictor(variant=variant, weights_dir=tmp_path)
        assert (pred.model.window, pred.model.min_window) == windows[variant]
        for k in range(40):
            pred.update(0.2 * k, [0.4 + 0.01 * k, 0.0, 0.05, 0, 0, 0, 1])
        assert pred.source() == "lstm"
        assert np.all(np.isfinite(pred.predict_many([0.5, 1.0, 2.5])))


def test_errors_by_history_length():
    """One error per track and history length; the finite difference is exact on a
    noise-free line from its second observation on; the shipped LSTM, answering from the
    third observation, predicts circles and sinusoids 1 s ahead from 1 s of history at
    least as well as the Kalman filter (issue 25's measure)."""
    from dyngrasp.prediction.bench import HISTORIES_S, bench_prediction_by_history

    result = bench_prediction_by_history(noise_mm=0, horizon_s=1.0, n_tracks=2, seed=0)
    keys = [f"{h:.1f}" for h in HISTORIES_S]
    for name in ("cv", "kf", "lstm"):
        for motion, by_h in result[name].items():
            assert list(by_h) == keys, (name, motion)
    assert all(result["cv"]["linear"][k]["mean_mm"] < 1e-6 for k in keys)
    for motion in ("circular", "sinusoid"):
        assert result["lstm"][motion]["1.0"]["mean_mm"] <= result["kf"][motion]["1.0"]["mean_mm"]

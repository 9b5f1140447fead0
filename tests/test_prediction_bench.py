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
                assert np.isfinite(cell["mean_mm"]) and cell["p95_mm"] >= 0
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
    pytest.importorskip("torch")
    from dyngrasp.prediction.train_lstm import build_predictor

    summary = build_predictor(quick=True, out_dir=tmp_path)
    assert set(summary["variants"]) == set(VARIANTS)
    for variant in VARIANTS:
        npz, meta_path = weights_paths(tmp_path, variant)
        meta = json.loads(meta_path.read_text())
        assert meta["variant"] == variant and meta["quick"] is True
        for key in ("window", "horizons_s", "scale_m", "dataset", "seed", "epochs", "val_loss"):
            assert key in meta
        with np.load(npz, allow_pickle=False) as data:
            assert data["out_w"].dtype == np.float32
        pred = LSTMPredictor(variant=variant, weights_dir=tmp_path)
        for k in range(40):
            pred.update(0.2 * k, [0.4 + 0.01 * k, 0.0, 0.05, 0, 0, 0, 1])
        assert pred.source() == "lstm"
        assert np.all(np.isfinite(pred.predict_many([0.5, 1.0, 2.5])))

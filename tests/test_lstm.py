"""LSTM predictor: numpy inference, normalisation, horizon interpolation, shipped weights."""

from __future__ import annotations

import json

import numpy as np
import pytest

from dyngrasp.errors import DyngraspError
from dyngrasp.motions import ConveyorMotion, sample_tasks
from dyngrasp.prediction import LSTMPredictor, make_predictor
from dyngrasp.prediction.lstm import (
    PARAM_NAMES,
    denormalise,
    interpolate_horizons,
    load_model,
    lstm_forward,
    normalise_windows,
    output_targets,
    variant_for_noise,
    weights_paths,
)

# Mean errors (m) of the shipped clean weights on the noise-free UR5 tracks below (seed 5),
# predicting from t >= 5 s: line 0.14 mm at 1 s and 0.20 mm at 2 s; circle 0.19 and
# 0.22 mm (on lines and circles every window is the same after normalisation, so the
# error is a constant bias). The bounds leave about a factor 2.
LINE_1S_M, LINE_2S_M = 0.0003, 0.0005
CIRCLE_1S_M, CIRCLE_2S_M = 0.0004, 0.0005
# The noisy weights on the same tracks with 5 mm noise (noise seed 1; seeds 1-3 gave
# line 4.2-5.0 / 4.3-5.3 mm and circle 4.9-5.7 / 6.2-7.9 mm at 1 / 2 s).
NOISY_LINE_1S_M, NOISY_LINE_2S_M = 0.006, 0.007
NOISY_CIRCLE_1S_M, NOISY_CIRCLE_2S_M = 0.007, 0.009


def random_params(rng: np.random.Generator, hidden: int = 100, n_out: int = 30) -> dict:
    shapes = {
        "lstm_w_ih": (4 * hidden, 3),
        "lstm_w_hh": (4 * hidden, hidden),
        "lstm_b_ih": (4 * hidden,),
        "lstm_b_hh": (4 * hidden,),
        "dense1_w": (100, hidden),
        "dense1_b": (100,),
        "dense2_w": (100, 100),
        "dense2_b": (100,),
        "out_w": (n_out, 100),
        "out_b": (n_out,),
    }
    return {k: 0.3 * rng.standard_normal(s) for k, s in shapes.items()}


def test_numpy_forward_matches_torch():
    import torch

    from dyngrasp.prediction.train_lstm import make_torch_net, net_params

    torch.manual_seed(0)
    net = make_torch_net(100, 100, 30)
    with torch.no_grad():
        for p in net.parameters():
            p.normal_(0.0, 0.2)
    params = net_params(net)
    x = np.random.default_rng(1).standard_normal((64, 25, 3)).astype(np.float32)
    with torch.no_grad():
        ref = net(torch.from_numpy(x)).numpy()
    got = lstm_forward(params, x)
    assert got.shape == (64, 30)
    np.testing.assert_allclose(got, ref, atol=1e-5, rtol=0)
    assert set(params) == set(PARAM_NAMES)


def test_forward_is_batched_and_rejects_bad_shapes():
    params = random_params(np.random.default_rng(0))
    x = np.random.default_rng(2).standard_normal((5, 12, 3))
    together = lstm_forward(params, x)
    alone = np.stack([lstm_forward(params, x[i : i + 1])[0] for i in range(5)])
    np.testing.assert_allclose(together, alone, atol=1e-12)
    with pytest.raises(DyngraspError):
        lstm_forward(params, x[0])


def test_normalisation_round_trip_and_invariance():
    rng = np.random.default_rng(3)
    w = rng.standard_normal((4, 10, 3))
    x, last, rot = normalise_windows(w, 0.1)
    np.testing.assert_allclose(x[:, 0], 0.0, atol=1e-12)
    np.testing.assert_allclose(x[:, -1, 1], 0.0, atol=1e-12)
    assert np.all(x[:, -1, 0] >= 0)
    future = rng.standard_normal((4, 7, 3))
    d = future - last[:, None]
    y = np.concatenate([np.einsum("bij,bkj->bki", rot, d[..., :2]), d[..., 2:]], axis=2) / 0.1
    np.testing.assert_allclose(denormalise(y, last, rot, 0.1), future, atol=1e-12)
    a = 0.7
    rz = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    moved = w @ rz.T + np.array([1.0, -2.0, 0.3])
    np.testing.assert_allclose(normalise_windows(moved, 0.1)[0], x, atol=1e-9)
    _, ref, _ = normalise_windows(w, 0.1, origin="mean")
    np.testing.assert_allclose(ref, w.mean(axis=1))
    np.testing.assert_allclose(output_targets(future, last, rot, 0.1), y.reshape(4, -1))
    with pytest.raises(DyngraspError):
        normalise_windows(w, 0.1, origin="first")


def test_interpolate_horizons():
    trained = np.array([0.5, 1.0, 2.0])
    pos = np.array([[1.0, 0, 0], [2.0, 0, 0], [2.0, 2.0, 0]])
    cur = np.zeros(3)
    got = interpolate_horizons(trained, pos, cur, np.array([0.0, 0.25, 0.75, 1.5, 3.0]))
    want = [[0, 0, 0], [0.5, 0, 0], [1.5, 0, 0], [2.0, 1.0, 0], [2.0, 4.0, 0]]
    np.testing.assert_allclose(got, want)
    with_zero = interpolate_horizons(
        np.array([0.0, 1.0]), np.array([[1.0, 0, 0], [2.0, 0, 0]]), cur, np.array([0.0, 0.5])
    )
    np.testing.assert_allclose(with_zero, [[1.0, 0, 0], [1.5, 0, 0]])


def test_variant_for_noise():
    assert variant_for_noise(0.0) == "clean"
    assert variant_for_noise(0.0004) == "clean"
    assert variant_for_noise(0.0005) == "noisy"
    assert variant_for_noise(0.005) == "noisy"
    with pytest.raises(DyngraspError):
        variant_for_noise(-1.0)
    with pytest.raises(DyngraspError):
        weights_paths(None, "tiny")


def test_missing_weights_raise_dyngrasp_error(tmp_path):
    with pytest.raises(DyngraspError, match="dyngrasp build predictor"):
        load_model(tmp_path)
    with pytest.raises(DyngraspError, match="dyngrasp build predictor"):
        LSTMPredictor(weights_dir=tmp_path)
    npz, meta = weights_paths(tmp_path)
    meta.write_text(json.dumps({"window": 10}))
    np.savez_compressed(npz, nothing=np.zeros(1))
    with pytest.raises(DyngraspError, match="dyngrasp build predictor"):
        load_model(tmp_path)


def test_make_predictor_lstm():
    p = make_predictor("lstm")
    assert isinstance(p, LSTMPredictor) and p.variant == "clean"
    assert (p.model.window, p.model.min_window) == (25, 3)
    assert p.model.params["lstm_w_ih"].dtype == np.float32
    q = make_predictor("lstm", noise_m=0.005)
    assert q.variant == "noisy" and (q.model.window, q.model.min_window) == (50, 3)


def _track_errors(task, horizons, noise_m=0.0, seed=0, warmup_s=5.0):
    motion = ConveyorMotion(task)
    t = np.arange(0.0, motion.duration + 1e-9, 0.2)
    p = motion.position(t) + np.random.default_rng(seed).normal(0.0, noise_m, (t.size, 3))
    pred = LSTMPredictor(noise_m=noise_m)
    errs = {h: [] for h in horizons}
    sources = []
    for ti, pi in zip(t, p, strict=True):
        pred.update(ti, np.concatenate([pi, [0, 0, 0, 1]]))
        sources.append(pred.source() if pred.ready else None)
        if ti < warmup_s:
            continue
        out = pred.predict_many(horizons)[:, :3]
        for j, h in enumerate(horizons):
            if ti + h <= motion.duration:
                errs[h].append(np.linalg.norm(out[j] - motion.position(ti + h)))
    return {h: np.asarray(e) for h, e in errs.items()}, sources


def test_lstm_on_noise_free_line_and_circle():
    horizons = (1.0, 2.0)
    line = sample_tasks("ur5", "linear", ["cube"], 1, seed=5)[0]
    errs, sources = _track_errors(line, horizons)
    # ready from the third observation (0.4 s of history), when the network answers
    assert sources[:3] == [None, None, "lstm"] and set(sources[2:]) == {"lstm"}
    assert errs[1.0].mean() < LINE_1S_M and errs[2.0].mean() < LINE_2S_M
    circle = sample_tasks("ur5", "circular", ["cube"], 1, seed=5)[0]
    errs, _ = _track_errors(circle, horizons)
    assert errs[1.0].mean() < CIRCLE_1S_M and errs[2.0].mean() < CIRCLE_2S_M


def test_lstm_on_noisy_line_and_circle():
    horizons = (1.0, 2.0)
    line = sample_tasks("ur5", "linear", ["cube"], 1, seed=5)[0]
    errs, sources = _track_errors(line, horizons, noise_m=0.005, seed=1)
    assert sources[:3] == [None, None, "lstm"]
    assert errs[1.0].mean() < NOISY_LINE_1S_M and errs[2.0].mean() < NOISY_LINE_2S_M
    circle = sample_tasks("ur5", "circular", ["cube"], 1, seed=5)[0]
    errs, _ = _track_errors(circle, horizons, noise_m=0.005, seed=1)
    assert errs[1.0].mean() < NOISY_CIRCLE_1S_M and errs[2.0].mean() < NOISY_CIRCLE_2S_M


def test_irregular_timestamps_and_gaps():
    pred = LSTMPredictor()
    rng = np.random.default_rng(0)
    v = np.array([0.03, -0.04, 0.0])
    t = np.cumsum(rng.uniform(0.1, 0.3, 60))
    for ti in t:
        pred.update(ti, np.concatenate([np.array([0.4, 0.1, 0.05]) + v * ti, [0, 0, 0, 1]]))
    assert pred.source() == "lstm"
    want = np.array([0.4, 0.1, 0.05]) + v * (t[-1] + 1.0)
    assert np.linalg.norm(pred.predict(1.0).position - want) < 0.003
    pred.update(
        t[-1] + 2.0, np.concatenate([np.array([0.4, 0.1, 0.05]) + v * (t[-1] + 2), [0, 0, 0, 1]])
    )
    assert pred.source() == "kf"
    np.testing.assert_allclose(pred.velocity(), v, atol=2e-3)

"""LSTM position predictor (the paper's network), numpy inference from shipped weights.

Network (paper, footnote 1): ``LSTM(100) -> Dense(100) -> ReLU -> Dense(100) -> ReLU ->
Dense(K x 3)``, trained with torch by :mod:`dyngrasp.prediction.train_lstm` and run here
in numpy only (torch is never imported at run time). The LSTM cell is torch's: gates
``i, f, g, o`` stacked in that order in ``W_ih`` (400, 3), ``W_hh`` (400, 100) and the two
biases; ``c' = sigmoid(f) c + sigmoid(i) tanh(g)``, ``h' = sigmoid(o) tanh(c')``, from
``h = c = 0``; the dense head reads the hidden state after the last step. Inference is
batched over windows (:func:`lstm_forward`, :meth:`LSTMModel.predict_windows`).

Weight sets (:data:`VARIANTS`), chosen by the expected observation noise
(:func:`variant_for_noise`), as a Kalman filter's measurement noise is matched to it:
``clean`` (noise below 0.5 mm; the simulator's exact poses) reads windows of 3 to 25 steps
(0.4 to 4.8 s); ``noisy`` (0.5 mm and more; trained on 1 to 6 mm) reads 3 to 50 steps
(0.4 to 9.8 s), the longer the better, as long windows average the noise down. The threshold is
where the benchmark's errors cross: at 0.25 mm noise the ``clean`` weights are better on
lines, at 0.5 mm the ``noisy`` ones are better on every motion type at 1 s.

Input and output normalisation (:func:`normalise_windows`, :func:`denormalise`). The
input is a window of ``L`` positions (m, robot base frame) sampled every ``dt`` s (0.2 s:
5 Hz, the paper's observation rate), oldest first, ending at the last observation:

1. the window's first point is subtracted (the paper's normalisation);
2. the window is turned about world z so that its horizontal displacement (last point
   minus first) points along +x: a rotation about the vertical is an isometry, so no
   information is lost, and the network need not learn every heading;
3. it is divided by ``scale_m`` (0.1 m).

The outputs are the future displacements from the window's *last* point (the current
position) at the trained horizons ``h_k = k dt``, ``k = 1 .. K`` (0.2 .. 2.0 s), in the
same turned and scaled frame; :func:`denormalise` turns them back to base-frame
positions.

Any horizon (:func:`interpolate_horizons`): with ``h_0 = 0`` and ``p_0`` the current
position, positions are linear between consecutive trained horizons; beyond ``h_K``
(2 s) the velocity of the last segment ``(p_K - p_{K-1}) / (h_K - h_{K-1})`` is
continued; a negative horizon continues the first segment backwards.

Observations (:class:`LSTMPredictor`). The window is resampled from the observation
history by linear interpolation at ``t_last - j dt``, so observations may arrive at any
rate or with jitter; it reaches back as many whole steps as the history covers (at
most the model's ``window``), and never across a gap between observations longer than
:attr:`LSTMPredictor.max_gap_s` (0.5 s). While fewer than the model's ``min_window``
steps are available (3 for both), the predictor is not :attr:`~LSTMPredictor.ready`
before the network can answer, so the first prediction a controller gets is the
network's; after a gap, until the window fills again, predictions come from an internal
constant-acceleration Kalman
filter fed the same observations, with measurement noise ``max(noise_m, 0.5 mm)``
(:meth:`LSTMPredictor.source` says which one answers). :meth:`LSTMPredictor.velocity`
is always that Kalman filter's estimate: smoother than a difference of the network's
first horizon.

Orientation: yaw about world z is extrapolated by the base class.
"""

from __future__ import annotations

import json
from collections import deque
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dyngrasp.errors import DyngraspError
from dyngrasp.files import DATA_DIR
from dyngrasp.prediction.base import Predictor
from dyngrasp.prediction.kalman import KalmanPredictor

__all__ = [
    "LSTMModel",
    "LSTMPredictor",
    "NOISY_THRESHOLD_M",
    "ORIGINS",
    "VARIANTS",
    "WEIGHTS_DIR",
    "denormalise",
    "interpolate_horizons",
    "load_model",
    "lstm_forward",
    "normalise_windows",
    "output_targets",
    "variant_for_noise",
    "weights_paths",
]

WEIGHTS_DIR = DATA_DIR / "predictor"
"""Directory of the shipped weights (``lstm-<variant>.npz``) and their parameters
(``lstm-<variant>.json``)."""

VARIANTS = ("clean", "noisy")
"""Weight sets, one per observation-noise regime (see :func:`variant_for_noise`)."""

NOISY_THRESHOLD_M = 0.0005
"""Observation noise std (m) from which the ``noisy`` weights are used."""
PARAM_NAMES = (
    "lstm_w_ih",
    "lstm_w_hh",
    "lstm_b_ih",
    "lstm_b_hh",
    "dense1_w",
    "dense1_b",
    "dense2_w",
    "dense2_b",
    "out_w",
    "out_b",
)
"""Arrays in the weights file; ``*_w`` are (out, in) as torch stores them."""

FALLBACK_SIGMA_FLOOR_M = 0.0005
"""Smallest measurement noise std (m) given to the default fallback Kalman filter."""

BUILD_HINT = "run `dyngrasp build predictor` (needs the train extra: pip install dyngrasp[train])"


def variant_for_noise(noise_m: float) -> str:
    """``'clean'`` for an observation noise std below :data:`NOISY_THRESHOLD_M`, else
    ``'noisy'``."""
    noise_m = float(noise_m)
    if not np.isfinite(noise_m) or noise_m < 0:
        raise DyngraspError(f"observation noise must be finite and >= 0 m, got {noise_m}")
    return "clean" if noise_m < NOISY_THRESHOLD_M else "noisy"


def weights_paths(directory: Path | str | None = None, variant: str = "clean") -> tuple[Path, Path]:
    """Paths of the weights ``.npz`` and parameters ``.json`` of ``variant`` in
    ``directory`` (default :data:`WEIGHTS_DIR`)."""
    if variant not in VARIANTS:
        raise DyngraspError(
            f"unknown LSTM variant {variant!r}: choose one of {', '.join(VARIANTS)}"
        )
    d = WEIGHTS_DIR if directory is None else Path(directory)
    return d / f"lstm-{variant}.npz", d / f"lstm-{variant}.json"


def lstm_forward(params: dict[str, np.ndarray], x: np.ndarray) -> np.ndarray:
    """Network outputs (B, K*3) for normalised windows ``x`` (B, W, 3), in numpy.

    ``params`` holds the arrays of :data:`PARAM_NAMES` (torch layout). Computation is in
    the dtype of the weights (float32 as shipped).
    """
    w_ih, w_hh = params["lstm_w_ih"], params["lstm_w_hh"]
    dtype = w_ih.dtype
    x = np.asarray(x, dtype=dtype)
    if x.ndim != 3 or x.shape[2] != w_ih.shape[1]:
        raise DyngraspError(f"LSTM input must be (batch, steps, {w_ih.shape[1]}), got {x.shape}")
    n_hidden = w_hh.shape[1]
    b, steps = x.shape[0], x.shape[1]
    # sigmoid(a) = (1 + tanh(a / 2)) / 2: the i, f, o rows are pre-scaled by 1/2 so that
    # one tanh over all 4 * n_hidden gate inputs serves the three sigmoids and tanh(g).
    half = np.full(4 * n_hidden, 0.5, dtype=dtype)
    half[2 * n_hidden : 3 * n_hidden] = 1.0
    gx = x @ (w_ih * half[:, None]).T + (params["lstm_b_ih"] + params["lstm_b_hh"]) * half
    w_hh_t = (w_hh * half[:, None]).T
    h = np.zeros((b, n_hidden), dtype=dtype)
    c = np.zeros((b, n_hidden), dtype=dtype)
    i_, f_, g_, o_ = (slice(k * n_hidden, (k + 1) * n_hidden) for k in range(4))
    for k in range(steps):
        a = np.tanh(gx[:, k] + h @ w_hh_t)
        sig = 0.5 + 0.5 * a
        c = sig[:, f_] * c + sig[:, i_] * a[:, g_]
        h = sig[:, o_] * np.tanh(c)
    z = np.maximum(h @ params["dense1_w"].T + params["dense1_b"], 0.0)
    z = np.maximum(z @ params["dense2_w"].T + params["dense2_b"], 0.0)
    return z @ params["out_w"].T + params["out_b"]


ORIGINS = ("last", "mean")
"""Output origins: the window's last point, or the mean of its points."""


def normalise_windows(
    windows: np.ndarray, scale_m: float, origin: str = "last"
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Network inputs of position windows ``windows`` (B, L, 3) m, oldest first.

    Returns ``(x, ref, rot)``: ``x`` (B, L, 3) the windows minus their first point,
    turned about z so that the horizontal displacement last - first lies along +x, over
    ``scale_m``; ``ref`` (B, 3) the output origin (m): each window's last point
    (``origin='last'``) or the mean of its points (``'mean'``); ``rot`` (B, 2, 2) the
    horizontal rotations applied (``x_xy = rot @ (p_xy - first_xy) / scale_m``).
    """
    if origin not in ORIGINS:
        raise DyngraspError(f"output origin must be one of {', '.join(ORIGINS)}, got {origin!r}")
    w = np.asarray(windows, dtype=float)
    rel = w - w[:, :1, :]
    d = rel[:, -1, :2]
    heading = np.arctan2(d[:, 1], d[:, 0])
    c, s = np.cos(heading), np.sin(heading)
    rot = np.stack([np.stack([c, s], -1), np.stack([-s, c], -1)], -2)
    out = np.empty_like(rel)
    out[..., :2] = np.einsum("bij,bwj->bwi", rot, rel[..., :2])
    out[..., 2] = rel[..., 2]
    ref = w[:, -1, :].copy() if origin == "last" else w.mean(axis=1)
    return out / scale_m, ref, rot


def output_targets(
    future: np.ndarray, ref: np.ndarray, rot: np.ndarray, scale_m: float
) -> np.ndarray:
    """Network targets (B, K*3) of future positions (B, K, 3) m: the inverse of
    :func:`denormalise`."""
    d = np.asarray(future, dtype=float) - ref[:, None, :]
    out = np.empty_like(d)
    out[..., :2] = np.einsum("bij,bkj->bki", rot, d[..., :2])
    out[..., 2] = d[..., 2]
    return (out / scale_m).reshape(d.shape[0], -1)


def denormalise(y: np.ndarray, ref: np.ndarray, rot: np.ndarray, scale_m: float) -> np.ndarray:
    """Base-frame positions (B, K, 3) m from network outputs ``y`` (B, K*3) or (B, K, 3).

    Inverse of the output normalisation: ``p_xy = ref_xy + rot^T y_xy * scale_m``,
    ``p_z = ref_z + y_z * scale_m``.
    """
    b = ref.shape[0]
    y = np.asarray(y, dtype=float).reshape(b, -1, 3) * scale_m
    out = np.empty_like(y)
    out[..., :2] = np.einsum("bji,bkj->bki", rot, y[..., :2])
    out[..., 2] = y[..., 2]
    return out + ref[:, None, :]


def interpolate_horizons(
    trained_s: np.ndarray, positions: np.ndarray, current: np.ndarray, horizons: np.ndarray
) -> np.ndarray:
    """Positions (H, 3) at ``horizons`` (s) from positions (K, 3) at ``trained_s`` (s).

    Piecewise linear through the trained horizons, preceded by ``(0, current)`` unless
    the first trained horizon is 0; beyond the last trained horizon (or before the
    first point) the end segment's velocity is continued.
    """
    t = np.asarray(trained_s, dtype=float)
    p = np.asarray(positions, dtype=float)
    if t[0] > 0.0:
        t = np.concatenate([[0.0], t])
        p = np.concatenate([np.asarray(current, dtype=float)[None, :], p], axis=0)
    h = np.asarray(horizons, dtype=float).reshape(-1)
    seg = np.clip(np.searchsorted(t, h, side="right") - 1, 0, t.size - 2)
    frac = (h - t[seg]) / (t[seg + 1] - t[seg])
    return p[seg] + frac[:, None] * (p[seg + 1] - p[seg])


@dataclass(frozen=True)
class LSTMModel:
    """Loaded weights and the parameters that made them (see :func:`load_model`).

    ``window`` is the longest input (steps), ``min_window`` the shortest it was trained
    on; ``dt_s`` the step (s), ``horizons_s`` (K,) the trained horizons (s).
    """

    params: dict[str, np.ndarray]
    window: int
    min_window: int
    dt_s: float
    horizons_s: np.ndarray
    scale_m: float
    origin: str
    meta: dict

    def predict_windows(self, windows: np.ndarray) -> np.ndarray:
        """Positions (B, K, 3) m at the trained horizons after each window (B, L, 3),
        ``min_window <= L <= window``, sampled every ``dt_s``, oldest first."""
        w = np.asarray(windows, dtype=float)
        if w.ndim != 3 or w.shape[2] != 3 or not self.min_window <= w.shape[1] <= self.window:
            raise DyngraspError(
                f"windows must be (batch, {self.min_window}..{self.window}, 3), got {w.shape}"
            )
        x, ref, rot = normalise_windows(w, self.scale_m, self.origin)
        return denormalise(lstm_forward(self.params, x), ref, rot, self.scale_m)


_CACHE: dict[tuple[str, int], LSTMModel] = {}


def load_model(directory: Path | str | None = None, variant: str = "clean") -> LSTMModel:
    """Load the LSTM weights ``variant`` from ``directory`` (default: the shipped
    :data:`WEIGHTS_DIR`).

    Raises :class:`DyngraspError` naming ``dyngrasp build predictor`` when the files are
    missing or inconsistent. Loaded models are cached per file and modification time.
    """
    npz, meta_path = weights_paths(directory, variant)
    if not npz.is_file() or not meta_path.is_file():
        raise DyngraspError(f"LSTM predictor weights not found at {npz}: {BUILD_HINT}")
    key = (str(npz.resolve()), npz.stat().st_mtime_ns)
    if key in _CACHE:
        return _CACHE[key]
    try:
        meta = json.loads(meta_path.read_text())
        with np.load(npz, allow_pickle=False) as data:
            params = {name: np.asarray(data[name]) for name in PARAM_NAMES}
        model = LSTMModel(
            params=params,
            window=int(meta["window"]),
            min_window=int(meta.get("min_window", meta["window"])),
            dt_s=float(meta["dt_s"]),
            horizons_s=np.asarray(meta["horizons_s"], dtype=float),
            scale_m=float(meta["scale_m"]),
            origin=str(meta.get("origin", "last")),
            meta=meta,
        )
    except (KeyError, ValueError, OSError, DyngraspError) as exc:
        raise DyngraspError(
            f"LSTM predictor weights at {npz} are unreadable ({exc}): {BUILD_HINT}"
        ) from None
    k = model.horizons_s.size
    bad_shape = model.params["out_w"].shape[0] != 3 * k
    if bad_shape or not 2 <= model.min_window <= model.window or model.origin not in ORIGINS:
        raise DyngraspError(f"LSTM weights at {npz} do not match {meta_path}: {BUILD_HINT}")
    _CACHE[key] = model
    return model


class LSTMPredictor(Predictor):
    """The paper's LSTM predictor of object position (numpy inference).

    Parameters
    ----------
    noise_m:
        Expected observation noise std (m, per axis) of the positions fed to
        :meth:`update`; picks the weight set (:func:`variant_for_noise`: ``clean``, trained
        on noise-free and up to 1 mm noisy windows, below 0.5 mm; ``noisy``, trained on 1
        to 6 mm, from 0.5 mm). Default 0: the simulator's exact poses.
    variant:
        Force a weight set (``'clean'`` or ``'noisy'``) regardless of ``noise_m``.
    weights_dir:
        Directory holding ``lstm-<variant>.npz`` and ``.json``; default the shipped weights.
    fallback:
        Predictor used while the window is shorter than the model's ``min_window`` and
        for :meth:`velocity`; default ``KalmanPredictor('ca', sigma=fallback_sigma)``.
    fallback_sigma:
        Measurement noise std (m) of the default fallback filter; default
        ``max(noise_m, 0.5 mm)``.
    max_gap_s:
        Largest gap (s) between observations inside the window that is still bridged by
        interpolation; the window never reaches back across a longer gap, so after one
        the fallback answers until ``min_window`` steps have arrived. Default ``2.5 dt``
        (0.5 s).
    yaw_window:
        Observations used by the yaw-rate fit of the base class.
    """

    def __init__(
        self,
        noise_m: float = 0.0,
        variant: str | None = None,
        weights_dir: Path | str | None = None,
        fallback: Predictor | None = None,
        fallback_sigma: float | None = None,
        max_gap_s: float | None = None,
        yaw_window: int = 10,
    ) -> None:
        self.variant = variant_for_noise(noise_m) if variant is None else variant
        self.model = load_model(weights_dir, self.variant)
        #: Ready once the network can answer: ``model.min_window`` observations (0.4 s of
        #: history at 5 Hz), so a controller's first cycle is the network's. After a gap
        #: longer than ``max_gap_s`` the fallback answers until the window fills again.
        self.min_observations = self.model.min_window
        if fallback_sigma is None:
            fallback_sigma = max(float(noise_m), FALLBACK_SIGMA_FLOOR_M)
        self._fallback = (
            KalmanPredictor("ca", sigma=fallback_sigma) if fallback is None else fallback
        )
        self.max_gap_s = 2.5 * self.model.dt_s if max_gap_s is None else float(max_gap_s)
        self._span_s = (self.model.window - 1) * self.model.dt_s
        super().__init__(yaw_window=yaw_window)

    def _reset_position(self) -> None:
        self._fallback.reset()
        self._hist_t: deque[float] = deque()
        self._hist_p: deque[np.ndarray] = deque()
        self._cached: tuple[float, np.ndarray | None] | None = None

    def _update_position(self, t: float, p: np.ndarray) -> None:
        self._fallback.update(t, p.tolist() + [0.0, 0.0, 0.0, 1.0])
        self._hist_t.append(t)
        self._hist_p.append(p)
        oldest_needed = t - self._span_s
        while len(self._hist_t) > 2 and self._hist_t[1] <= oldest_needed:
            self._hist_t.popleft()
            self._hist_p.popleft()
        self._cached = None

    def window(self) -> np.ndarray | None:
        """The current input window (L, 3) m resampled every ``dt``, oldest first, or None.

        ``L`` is the number of whole steps the history spans (without a gap longer than
        :attr:`max_gap_s`), at most ``model.window``; None while it is below
        ``model.min_window``.
        """
        if not self._hist_t:
            return None
        t = np.asarray(self._hist_t)
        gaps = np.flatnonzero(np.diff(t) > self.max_gap_s + 1e-9)
        start = int(gaps[-1]) + 1 if gaps.size else 0
        dt = self.model.dt_s
        steps = int(np.floor((t[-1] - t[start]) / dt + 1e-6)) + 1
        steps = min(steps, self.model.window)
        if steps < self.model.min_window:
            return None
        grid = t[-1] - dt * np.arange(steps - 1, -1, -1)
        grid[-1] = t[-1]
        p = np.asarray(self._hist_p)[start:]
        return np.stack([np.interp(grid, t[start:], p[:, k]) for k in range(3)], axis=1)

    def _network_positions(self) -> np.ndarray | None:
        if self._cached is None or self._cached[0] != self._t_last:
            w = self.window()
            out = None if w is None else self.model.predict_windows(w[None])[0]
            self._cached = (self._t_last, out)
        return self._cached[1]

    def source(self) -> str:
        """``'lstm'`` when the network predicts, the fallback's name (``'kf'``) while the
        fallback does."""
        return "lstm" if self._network_positions() is not None else self._fallback.source()

    def _predict_positions(self, horizons: np.ndarray) -> np.ndarray:
        net = self._network_positions()
        if net is None:
            return self._fallback.predict_many(horizons)[:, :3]
        return interpolate_horizons(self.model.horizons_s, net, self._p_last, horizons)

    def _velocity(self) -> np.ndarray:
        return self._fallback.velocity()

    def __repr__(self) -> str:
        return (
            f"LSTMPredictor(variant={self.variant!r}, window={self.model.window}, "
            f"dt_s={self.model.dt_s}, horizons_s={self.model.horizons_s.tolist()})"
        )

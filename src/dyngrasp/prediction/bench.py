"""Prediction benchmark: position error of cv, kf and lstm on the paper's conveyor motions.

Protocol (:func:`bench_prediction`):

* Tracks: for each motion type of :data:`MOTIONS` (the scenarios ``linear``,
  ``varyspeed``, ``circular``, ``sinusoid`` and ``zmotion`` of :mod:`dyngrasp.motions`),
  ``n_tracks`` tasks from :func:`dyngrasp.motions.sample_tasks` with the given ``seed``
  (object ``cube``; the motion does not depend on it), half with the UR5's parameters
  (distance range, speed) and half with the Mico's. The LSTM's training tasks use
  seeds from :data:`dyngrasp.prediction.dataset.TRAIN_SEED_BASE` on, so these are
  unseen.
* Observations: the pad-centre position every 0.2 s (5 Hz, the paper's rate) from
  ``t = 0`` to the end of the path, plus Gaussian noise of ``noise_mm`` per axis (seeded
  by ``seed``, the motion and the track: every predictor sees the same observations);
  orientation the task's constant object yaw.
* Predictions: after every observation at ``t >= warmup_s`` (5 s, so the LSTM's 4.8 s
  window is full and every predictor has settled) each predictor predicts ``t + h``;
  the error is the Euclidean distance (mm) to the true position, kept when ``t + h`` is
  still on the path (the pad stops at its end, which no predictor can know).
  Statistics pool all kept errors of a motion type: mean and 95th percentile.
* Predictors: ``cv`` = :class:`~dyngrasp.prediction.baselines.ConstantVelocityPredictor`
  (finite difference of the last two observations); ``kf`` = ``make_predictor('kf',
  sigma=max(noise, 0.5 mm))``: the constant-acceleration Kalman filter with its
  measurement noise matched to the observation noise (its default 5 mm assumes noisy
  observations and is 5x worse without noise); ``lstm`` =
  :class:`~dyngrasp.prediction.lstm.LSTMPredictor` from the shipped weights, told the
  noise level as the filter is: ``noise_m`` picks its weight set (``clean`` below
  0.5 mm, ``noisy`` from there), and its start-up Kalman filter gets the same matched
  ``sigma``.

Result: ``{"<predictor>": {"<motion>": {"<horizon_s>": {"mean_mm": x, "p95_mm": y}}}}``
with horizon keys ``"0.5"``, ``"1.0"``, ``"2.0"``.

By history (:func:`bench_prediction_by_history`): the same tracks and observations, each
predictor fed from the track's first observation; right after the observation that ends
``L`` s of history (:data:`HISTORIES_S`: 0.4, 1, 2 and 4.8 s, the LSTM's longest window),
it predicts ``horizon_s`` (default 1 s) ahead: one error per track and history length.
Result ``{"<predictor>": {"<motion>": {"<history_s>": {"mean_mm": x, "p95_mm": y}}}}``.

Measured with the shipped weights (``n_tracks=20``, ``seed=0``), mean / p95 mm::

    noise 0 mm     linear     varyspeed  circular   sinusoid   zmotion
    kf    1 s      0.00/0.00  0.00/0.00  0.26/0.58  1.11/1.78  0.00/0.00
          2 s      0.00/0.00  0.00/0.00  0.76/1.72  3.26/5.28  0.00/0.00
    lstm  1 s      0.16/0.19  0.19/0.68  0.10/0.13  0.19/0.45  0.20/0.33
          2 s      0.31/0.43  0.48/1.38  0.21/0.49  0.52/1.04  0.33/0.55
    noise 5 mm
    kf    1 s      5.79/10.2  5.69/10.1  5.92/10.4  7.78/13.2  5.76/10.1
          2 s      8.85/15.9  8.65/15.7  9.17/16.0  13.9/23.5  8.71/15.5
    lstm  1 s      3.46/6.88  4.05/7.94  3.87/7.54  4.34/8.83  3.91/6.99
          2 s      4.84/10.2  5.99/12.2  5.33/10.7  6.34/13.9  4.89/9.25

The LSTM beats the matched Kalman filter on circles and sinusoids at 1 and 2 s at both
noise levels, and under 5 mm noise on every motion at 0.5, 1 and 2 s. It loses where the
filter's model is exact (noise-free lines, ramps and vertical drift: a bias of 0.1 to
0.5 mm). ``cv`` (no filtering) is exact on noise-free lines and 62 mm off at 1 s under
5 mm noise.

By history, 1 s ahead (mean mm after 0.4 / 1 / 2 / 4.8 s of history)::

    noise 0 mm  circular                  sinusoid
    kf          1.21 / 1.22 / 0.23 / 0.29  0.35 / 0.72 / 0.96 / 1.50
    lstm        1.09 / 0.24 / 0.20 / 0.10  0.30 / 0.35 / 0.38 / 0.23
    noise 5 mm
    kf          27.8 / 15.4 / 9.45 / 8.89  38.2 / 14.5 / 9.83 / 10.0
    lstm        17.0 / 12.2 / 7.91 / 6.18  23.1 / 11.3 / 7.19 / 8.57
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from dyngrasp.geometry import yaw_quat
from dyngrasp.motions import ConveyorMotion, sample_tasks
from dyngrasp.prediction.base import Predictor
from dyngrasp.prediction.baselines import ConstantVelocityPredictor
from dyngrasp.prediction.factory import make_predictor
from dyngrasp.prediction.lstm import LSTMPredictor

__all__ = [
    "HORIZONS_S",
    "MOTIONS",
    "PREDICTORS",
    "bench_prediction",
    "format_table",
    "kf_sigma_m",
    "prediction_errors",
]

MOTIONS = ("linear", "varyspeed", "circular", "sinusoid", "zmotion")
"""Motion types (scenario names of :mod:`dyngrasp.motions`)."""

PREDICTORS = ("cv", "kf", "lstm")
"""Predictors compared."""

HORIZONS_S = (0.5, 1.0, 2.0)
"""Horizons (s) reported in the JSON."""

HISTORIES_S = (0.4, 1.0, 2.0, 4.8)
"""History lengths (s) of :func:`bench_prediction_by_history`."""

PLOT_FLOOR_MM = 0.01
PLOT_HORIZONS_S = (0.2, 0.4, 0.5, 0.6, 0.8, 1.0, 1.2, 1.4, 1.6, 1.8, 2.0)
RATE_HZ = 5.0
WARMUP_S = 5.0
KF_SIGMA_FLOOR_M = 0.0005
ROBOTS = ("ur5", "mico")
OBJECT = "cube"


def kf_sigma_m(noise_mm: float) -> float:
    """Kalman measurement noise (m) used for an observation noise of ``noise_mm``."""
    return max(float(noise_mm) / 1000.0, KF_SIGMA_FLOOR_M)


def _factories(noise_mm: float, weights_dir: Path | None) -> dict[str, Callable[[], Predictor]]:
    sigma = kf_sigma_m(noise_mm)
    return {
        "cv": ConstantVelocityPredictor,
        "kf": lambda: make_predictor("kf", sigma=sigma),
        "lstm": lambda: LSTMPredictor(
            noise_m=noise_mm / 1000.0, weights_dir=weights_dir, fallback_sigma=sigma
        ),
    }


def prediction_errors(
    predictor: Predictor,
    motion: ConveyorMotion,
    obs_t: np.ndarray,
    obs_poses: np.ndarray,
    horizons: np.ndarray,
    warmup_s: float = WARMUP_S,
) -> list[np.ndarray]:
    """Errors (m) per horizon of ``predictor`` fed ``obs_poses`` (N, 7) at ``obs_t`` (N,) s.

    One array per horizon, of the predictions made at ``t >= warmup_s`` whose target
    time is on the path.
    """
    predictor.reset()
    times, preds = [], []
    for t, pose in zip(obs_t, obs_poses, strict=True):
        predictor.update(float(t), pose)
        if t >= warmup_s - 1e-9:
            times.append(float(t))
            preds.append(predictor.predict_many(horizons)[:, :3])
    out = []
    if not times:
        return [np.zeros(0) for _ in horizons]
    tt = np.asarray(times)
    pp = np.stack(preds)
    for j, h in enumerate(horizons):
        ok = tt + h <= motion.duration + 1e-9
        truth = motion.position(tt[ok] + h)
        out.append(np.linalg.norm(pp[ok, j] - truth, axis=1))
    return out


def history_errors(
    predictor: Predictor,
    motion: ConveyorMotion,
    obs_t: np.ndarray,
    obs_poses: np.ndarray,
    histories: np.ndarray,
    horizon_s: float,
) -> list[np.ndarray]:
    """Errors (m), one array (0 or 1 element) per history length of ``histories`` (s):
    ``predictor`` fed ``obs_poses`` (N, 7) at ``obs_t`` (N,) from the first, predicting
    ``horizon_s`` ahead right after the observation ``histories[k]`` after the first,
    kept when the target time is on the path."""
    predictor.reset()
    out: list[np.ndarray] = [np.zeros(0) for _ in histories]
    for t, pose in zip(obs_t, obs_poses, strict=True):
        predictor.update(float(t), pose)
        at = np.flatnonzero(np.abs(histories - (t - obs_t[0])) < 1e-6)
        if at.size and t + horizon_s <= motion.duration + 1e-9:
            guess = predictor.predict(horizon_s).position
            out[int(at[0])] = np.array([np.linalg.norm(guess - motion.position(t + horizon_s))])
    return out


def _observations(motion_name: str, mi: int, ti: int, task, noise_mm: float, seed: int):
    """The track's motion, observation times (s) and poses (N, 7): the pad centre every
    1 / RATE_HZ s with ``noise_mm`` of Gaussian noise per axis, the task's object yaw."""
    motion = ConveyorMotion(task)
    t = np.arange(0.0, motion.duration + 1e-9, 1.0 / RATE_HZ)
    rng = np.random.default_rng([seed, mi, ti, int(round(noise_mm * 1000))])
    p = motion.position(t) + rng.standard_normal((t.size, 3)) * (noise_mm / 1000.0)
    q = np.broadcast_to(yaw_quat(task.object_yaw_rad), (t.size, 4))
    return motion, t, np.concatenate([p, q], axis=1)


def _tracks(motion_name: str, n_tracks: int, seed: int) -> list:
    n_ur5 = (n_tracks + 1) // 2
    counts = {"ur5": n_ur5, "mico": n_tracks - n_ur5}
    tasks = []
    for robot in ROBOTS:
        if counts[robot] > 0:
            tasks += sample_tasks(robot, motion_name, [OBJECT], counts[robot], seed)
    return tasks


def _run(
    noise_mm: float, n_tracks: int, seed: int, horizons: np.ndarray, weights_dir: Path | None
) -> dict[str, dict[str, list[np.ndarray]]]:
    factories = _factories(noise_mm, weights_dir)
    predictors = {name: f() for name, f in factories.items()}
    pooled: dict[str, dict[str, list[list[np.ndarray]]]] = {
        p: {m: [[] for _ in horizons] for m in MOTIONS} for p in PREDICTORS
    }
    for mi, motion_name in enumerate(MOTIONS):
        for ti, task in enumerate(_tracks(motion_name, n_tracks, seed)):
            motion, t, poses = _observations(motion_name, mi, ti, task, noise_mm, seed)
            for name, pred in predictors.items():
                errs = prediction_errors(pred, motion, t, poses, horizons)
                for j, e in enumerate(errs):
                    pooled[name][motion_name][j].append(e)
    return {
        p: {m: [np.concatenate(lists) for lists in per_h] for m, per_h in per_m.items()}
        for p, per_m in pooled.items()
    }


def _stats(e: np.ndarray) -> dict[str, float]:
    if e.size == 0:
        return {"mean_mm": float("nan"), "p95_mm": float("nan")}
    return {
        "mean_mm": round(float(e.mean()) * 1000.0, 3),
        "p95_mm": round(float(np.percentile(e, 95)) * 1000.0, 3),
    }


def bench_prediction(
    noise_mm: float = 0,
    png: str | None = None,
    n_tracks: int = 20,
    seed: int = 0,
    weights_dir: Path | str | None = None,
) -> dict:
    """Position errors (mm) of cv, kf and lstm per motion type and horizon.

    ``noise_mm``: observation noise std per axis (mm). ``n_tracks``: tracks per motion
    type (half UR5, half Mico). ``png``: if given, a plot of mean error (solid) and p95
    (dashed) against horizon, one panel per motion type. ``weights_dir``: LSTM weights
    (default the shipped ones). Returns
    ``{"<predictor>": {"<motion>": {"<horizon_s>": {"mean_mm": x, "p95_mm": y}}}}``;
    the protocol is in the module docstring.
    """
    noise_mm = float(noise_mm)
    wd = None if weights_dir is None else Path(weights_dir)
    horizons = np.asarray(PLOT_HORIZONS_S if png else HORIZONS_S, dtype=float)
    pooled = _run(noise_mm, int(n_tracks), int(seed), horizons, wd)
    keep = [int(np.argmin(np.abs(horizons - h))) for h in HORIZONS_S]
    result = {
        p: {
            m: {f"{HORIZONS_S[k]:.1f}": _stats(per_h[j]) for k, j in enumerate(keep)}
            for m, per_h in per_m.items()
        }
        for p, per_m in pooled.items()
    }
    if png:
        _plot(pooled, horizons, noise_mm, n_tracks, png)
    return result


def bench_prediction_by_history(
    noise_mm: float = 0,
    horizon_s: float = 1.0,
    n_tracks: int = 20,
    seed: int = 0,
    weights_dir: Path | str | None = None,
) -> dict:
    """Position errors (mm) of cv, kf and lstm ``horizon_s`` ahead per motion type and
    history length (:data:`HISTORIES_S`); the protocol is in the module docstring."""
    noise_mm = float(noise_mm)
    wd = None if weights_dir is None else Path(weights_dir)
    histories = np.asarray(HISTORIES_S, float)
    predictors = {name: f() for name, f in _factories(noise_mm, wd).items()}
    pooled = {p: {m: [[] for _ in histories] for m in MOTIONS} for p in PREDICTORS}
    for mi, motion_name in enumerate(MOTIONS):
        for ti, task in enumerate(_tracks(motion_name, int(n_tracks), int(seed))):
            motion, t, poses = _observations(motion_name, mi, ti, task, noise_mm, int(seed))
            for name, pred in predictors.items():
                errs = history_errors(pred, motion, t, poses, histories, float(horizon_s))
                for k, e in enumerate(errs):
                    pooled[name][motion_name][k].append(e)
    return {
        p: {
            m: {f"{h:.1f}": _stats(np.concatenate(per_l[k])) for k, h in enumerate(HISTORIES_S)}
            for m, per_l in per_m.items()
        }
        for p, per_m in pooled.items()
    }


def _plot(pooled: dict, horizons: np.ndarray, noise_mm: float, n_tracks: int, png: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(MOTIONS), figsize=(4 * len(MOTIONS), 3.6), sharey=True)
    colours = {"cv": "tab:gray", "kf": "tab:blue", "lstm": "tab:red"}
    top = PLOT_FLOOR_MM
    for ax, motion in zip(axes, MOTIONS, strict=True):
        for name in PREDICTORS:
            per_h = pooled[name][motion]
            mean = [1000 * e.mean() if e.size else np.nan for e in per_h]
            p95 = [1000 * np.percentile(e, 95) if e.size else np.nan for e in per_h]
            mean, p95 = np.maximum(mean, PLOT_FLOOR_MM), np.maximum(p95, PLOT_FLOOR_MM)
            top = max(top, float(np.nanmax(p95)))
            ax.plot(horizons, mean, "-o", ms=3, color=colours[name], label=f"{name} mean")
            ax.plot(horizons, p95, "--", color=colours[name], alpha=0.6, label=f"{name} p95")
        ax.set_title(motion)
        ax.set_xlabel("horizon (s)")
        ax.set_yscale("log")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylim(0.5 * PLOT_FLOOR_MM, 2.0 * top)
    axes[0].set_ylabel("position error (mm)")
    axes[-1].legend(fontsize=7)
    fig.suptitle(
        f"Prediction error, observations at 5 Hz with {noise_mm:g} mm noise, "
        f"{n_tracks} tracks per motion (errors below {PLOT_FLOOR_MM} mm drawn at {PLOT_FLOOR_MM})"
    )
    fig.tight_layout()
    Path(png).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(png, dpi=110)
    plt.close(fig)


def format_table(result: dict) -> str:
    """The result of :func:`bench_prediction` as a text table (mm, ``mean / p95``)."""
    motions = list(next(iter(result.values())).keys())
    head = f"{'predictor':9s} {'horizon':7s} " + " ".join(f"{m:>15s}" for m in motions)
    rows = [head]
    for name, per_m in result.items():
        for h in next(iter(per_m.values())).keys():
            cells = " ".join(
                f"{per_m[m][h]['mean_mm']:7.2f}/{per_m[m][h]['p95_mm']:7.2f}" for m in motions
            )
            rows.append(f"{name:9s} {h + ' s':7s} {cells}")
    return "\n".join(rows)

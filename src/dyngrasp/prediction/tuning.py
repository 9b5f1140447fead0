"""Evaluate predictors on synthetic conveyor tracks and grid-search Kalman parameters.

``python -m dyngrasp.prediction.tuning`` prints the grid search and the evaluation table.

Protocol: every track of :func:`~dyngrasp.prediction.synthetic.standard_tracks` is
observed at 5 Hz (optionally with Gaussian position noise); after each observation at
time ``t`` with ``t >= warmup_s`` (3 s) the predictor predicts ``t + h`` for each horizon
``h`` whose truth lies on the path (``t + h <= duration``) and the Euclidean position
error is recorded. Statistics are per track kind (mean and 95th percentile of the
errors pooled over the kind's tracks); the tuning objective averages the per-kind mean
1 s errors, so each kind weighs equally, over the noise levels given.

Measured with the defaults of :data:`~dyngrasp.prediction.kalman.DEFAULTS` on
``standard_tracks(4, seed=0)`` (20 tracks), errors in mm, ``mean / p95``::

    noise 0 mm     horizon  line       circle     sinusoid    ramp       zdrift
    cv (fin.diff)  1 s      0.0/ 0.0   0.7/ 1.0    1.7/ 2.7   0.5/ 0.5   0.0/ 0.0
                   2 s      0.0/ 0.0   2.7/ 3.6    6.4/ 9.7   1.8/ 1.8   0.0/ 0.0
    kf-cv          1 s      0.0/ 0.0   2.7/ 3.6    6.4/ 9.7   1.8/ 1.8   0.0/ 0.0
                   2 s      0.0/ 0.0   5.9/ 7.9   13.9/21.1   3.9/ 4.0   0.0/ 0.0
    kf-ca          1 s      0.0/ 0.0   0.6/ 1.0    5.2/ 8.4   0.1/ 0.7   0.0/ 0.0
                   2 s      0.0/ 0.0   1.3/ 2.0   10.5/17.2   0.2/ 1.3   0.0/ 0.0
    noise 5 mm
    cv (fin.diff)  1 s     64/110     63/108      62/106     62/108     61/110
                   2 s    122/209    121/206     118/204    116/200    117/207
    kf-cv          1 s     6.2/10.8   6.7/11.3    8.8/15.2   6.5/11.6   6.2/10.2
                   2 s     8.8/15.6  10.4/17.6   16.5/28.1   9.5/17.1   8.6/14.8
    kf-ca          1 s     5.9/10.5   5.8/10.5    7.8/13.4   6.2/11.9   6.6/12.7
                   2 s     9.0/16.7   9.0/17.5   13.9/23.3   9.8/21.5  10.5/22.2

For scale, no prediction (``none``) is off by 18-50 mm at 1 s and 37-101 mm at 2 s.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from dyngrasp.prediction.base import Predictor
from dyngrasp.prediction.kalman import KalmanPredictor
from dyngrasp.prediction.synthetic import Observations, Track, observe, standard_tracks

__all__ = ["TuneResult", "evaluate", "prediction_errors", "tune"]


def prediction_errors(
    predictor: Predictor,
    track: Track,
    obs: Observations,
    horizons: Sequence[float] = (1.0, 2.0),
    warmup_s: float = 3.0,
) -> dict[float, np.ndarray]:
    """Position errors (m) per horizon (s) of ``predictor`` run over ``obs`` of ``track``."""
    h = np.asarray(horizons, dtype=float)
    predictor.reset()
    t0 = float(obs.t[0])
    times: list[float] = []
    preds: list[np.ndarray] = []
    for t, pose in zip(obs.t, obs.poses, strict=True):
        predictor.update(float(t), pose)
        if t - t0 >= warmup_s - 1e-9:
            times.append(float(t))
            preds.append(predictor.predict_many(h)[:, :3])
    out: dict[float, np.ndarray] = {}
    if not times:
        return {float(x): np.zeros(0) for x in h}
    tt = np.asarray(times)
    pp = np.stack(preds)
    for j, hj in enumerate(h):
        valid = tt + hj <= track.duration_s + 1e-9
        truth = track.positions(tt[valid] + hj)
        out[float(hj)] = np.linalg.norm(pp[valid, j] - truth, axis=1)
    return out


def _observations(
    tracks: Sequence[Track], noise_m: float, seed: int, rate_hz: float
) -> list[Observations]:
    return [
        observe(tr, rate_hz=rate_hz, noise_m=noise_m, rng=np.random.default_rng([seed, i]))
        for i, tr in enumerate(tracks)
    ]


def evaluate(
    factory: Callable[[], Predictor],
    tracks: Sequence[Track] | None = None,
    noise_m: float = 0.0,
    horizons: Sequence[float] = (1.0, 2.0),
    warmup_s: float = 3.0,
    rate_hz: float = 5.0,
    seed: int = 0,
    _obs: Sequence[Observations] | None = None,
) -> dict[str, dict[float, dict[str, float]]]:
    """Error statistics ``{kind: {horizon: {"mean", "p95", "n"}}}`` (m) of ``factory()``.

    ``tracks`` defaults to :func:`standard_tracks`; observation noise is seeded by
    ``seed`` and the track index, so every predictor sees the same observations.
    """
    tracks = standard_tracks() if tracks is None else list(tracks)
    obs = _observations(tracks, noise_m, seed, rate_hz) if _obs is None else _obs
    pooled: dict[str, dict[float, list[np.ndarray]]] = {}
    pred = factory()
    for tr, ob in zip(tracks, obs, strict=True):
        errs = prediction_errors(pred, tr, ob, horizons, warmup_s)
        for hj, e in errs.items():
            pooled.setdefault(tr.kind, {}).setdefault(hj, []).append(e)
    stats: dict[str, dict[float, dict[str, float]]] = {}
    for kind, per_h in pooled.items():
        stats[kind] = {}
        for hj, lists in per_h.items():
            e = np.concatenate(lists)
            stats[kind][hj] = {
                "mean": float(e.mean()) if e.size else float("nan"),
                "p95": float(np.percentile(e, 95)) if e.size else float("nan"),
                "n": int(e.size),
            }
    return stats


def _objective(stats: dict[str, dict[float, dict[str, float]]], horizon: float) -> float:
    return float(np.mean([per_h[horizon]["mean"] for per_h in stats.values()]))


@dataclass(frozen=True)
class TuneResult:
    """Grid search outcome.

    ``scores[(q, sigma, accel_std0)]`` is the objective (m) of each grid point
    (``accel_std0`` is None when left at the model default); ``q``, ``sigma`` and
    ``accel_std0`` are the best point and ``score_m`` its objective.
    """

    model: str
    q: float
    sigma: float
    accel_std0: float | None
    score_m: float
    scores: dict[tuple[float, float, float | None], float]

    def table(self) -> str:
        """The grid as text, one row per point, objective in mm."""
        rows = [f"model {self.model}: mean 1 s error (mm), averaged over kinds and noises"]
        best = (self.q, self.sigma, self.accel_std0)
        for key, v in sorted(self.scores.items(), key=lambda kv: tuple(x or 0 for x in kv[0])):
            q, s, a = key
            acc = "default" if a is None else f"{a:7.4f}"
            mark = "  <- best" if key == best else ""
            rows.append(f"  q={q:8.1e}  sigma={s:6.4f}  accel_std0={acc}  {1000 * v:7.2f}{mark}")
        return "\n".join(rows)


def tune(
    model: str = "ca",
    qs: Sequence[float] | None = None,
    sigmas: Sequence[float] = (0.001, 0.005),
    accel_std0s: Sequence[float | None] = (None,),
    tracks: Sequence[Track] | None = None,
    noise_levels_m: Sequence[float] = (0.0, 0.005),
    horizon: float = 1.0,
    warmup_s: float = 3.0,
    seed: int = 0,
) -> TuneResult:
    """Grid-search the Kalman ``q``, ``sigma`` (and ``accel_std0``) for the mean error.

    The objective is the per-kind mean position error at ``horizon`` s averaged over track
    kinds and over ``noise_levels_m`` (the same seeded observations for every grid point).
    ``qs`` defaults to a log grid ``1e-9 .. 1e-2`` in half decades (m^2/s^3 for cv,
    m^2/s^5 for ca); ``tracks`` to :func:`standard_tracks`. It runs one filter per grid
    point, noise level and track (about 0.3 s per grid point on the default tracks).
    """
    qs = list(np.logspace(-9, -2, 15)) if qs is None else list(qs)
    tracks = standard_tracks() if tracks is None else list(tracks)
    obs = {n: _observations(tracks, n, seed, 5.0) for n in noise_levels_m}
    scores: dict[tuple[float, float, float | None], float] = {}
    for q, s, a in itertools.product(qs, sigmas, accel_std0s):
        per_noise = []
        for n in noise_levels_m:

            def factory(q: float = q, s: float = s, a: float | None = a) -> Predictor:
                return KalmanPredictor(model, q=q, sigma=s, accel_std0=a)

            st = evaluate(factory, tracks, n, (horizon,), warmup_s, seed=seed, _obs=obs[n])
            per_noise.append(_objective(st, horizon))
        key = (float(q), float(s), None if a is None else float(a))
        scores[key] = float(np.mean(per_noise))
    best = min(scores, key=scores.get)
    return TuneResult(model, best[0], best[1], best[2], scores[best], scores)


def _format_stats(name: str, noise: float, stats: dict) -> list[str]:
    rows = []
    for kind, per_h in stats.items():
        cells = "  ".join(
            f"{h:.0f}s mean {1000 * v['mean']:6.2f} p95 {1000 * v['p95']:6.2f}"
            for h, v in per_h.items()
        )
        rows.append(f"{name:6s} noise {1000 * noise:3.0f} mm  {kind:8s}  {cells}")
    return rows


def main() -> None:
    from dyngrasp.prediction.factory import make_predictor

    for model in ("cv", "ca"):
        print(tune(model).table())
    for noise in (0.0, 0.005):
        for name in ("cv", "kf-cv", "kf-ca", "none"):
            st = evaluate(lambda name=name: make_predictor(name), noise_m=noise)
            print("\n".join(_format_stats(name, noise, st)))


if __name__ == "__main__":
    main()

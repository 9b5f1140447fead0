"""Benchmark of the shipped motion-aware models: held-out quality, inference time, and
whether the model prefers grasps that face the motion.

``bench_motion_aware(robot)`` reads, for every object with a model, the held-out metrics
stored beside the weights at training time (accuracy, FPR, FNR, sizes, positive rate),
times :meth:`MotionAwareModel.predict` on 100 grasps of the object's database (median
of ``repeat`` calls, each with its own speed and direction, in microseconds; the table
path the controller uses, and the exact network), and measures the facing-motion
preference (:func:`facing_stats`) of the model on its database.

Facing the motion: a grasp's approach direction (the TCP's z axis, object frame) is
projected on the object's x-y plane; grasps whose approach is within 60 degrees of
horizontal (projection length >= 0.5) count. With ``c`` the cosine between the
projected approach and the direction of motion, the grasp *faces* the motion when
``c <= -0.5`` (the hand approaches against the motion: the object moves toward the
palm) and comes *from behind* when ``c >= 0.5`` (the object moves away from the hand).
Reported: the mean value (predicted probability, or success rate for the data) of each
group, their difference (facing minus behind), and the correlation of ``-c`` with the
value (positive: facing preferred).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from dyngrasp.quality.model import MotionAwareModel, weights_path

PAPER = {"accuracy": 0.963, "fpr": 0.017, "fnr": 0.117}
#: Speeds (m/s) at which the model's facing-motion preference is measured.
FACING_SPEEDS = (0.01, 0.03, 0.05)
FACING_DIRECTIONS = 72

__all__ = ["PAPER", "bench_motion_aware", "facing_stats", "model_facing"]


def facing_stats(approach: np.ndarray, direction_rad: np.ndarray, value: np.ndarray) -> dict:
    """Facing-motion statistics (see the module docstring) of samples with approach
    vectors (M, 3) in the object frame, motion directions (M,) rad about the object's
    z axis, and values (M,) (probabilities or 0/1 outcomes)."""
    a = np.asarray(approach, float).reshape(-1, 3)
    d = np.asarray(direction_rad, float).reshape(-1)
    y = np.asarray(value, float).reshape(-1)
    h = a[:, :2]
    norm = np.linalg.norm(h, axis=1)
    keep = norm >= 0.5
    c = np.zeros(len(a))
    c[keep] = (h[keep, 0] * np.cos(d[keep]) + h[keep, 1] * np.sin(d[keep])) / norm[keep]
    facing = keep & (c <= -0.5)
    behind = keep & (c >= 0.5)
    corr = None
    if keep.sum() > 2 and np.std(y[keep]) > 0 and np.std(c[keep]) > 0:
        corr = float(np.corrcoef(-c[keep], y[keep])[0, 1])
    mf = float(y[facing].mean()) if facing.any() else None
    mb = float(y[behind].mean()) if behind.any() else None
    return {
        "mean_facing": mf,
        "mean_behind": mb,
        "difference": mf - mb if mf is not None and mb is not None else None,
        "correlation": corr,
        "n_facing": int(facing.sum()),
        "n_behind": int(behind.sum()),
        "n_horizontal": int(keep.sum()),
        "n": len(a),
    }


def model_facing(model: MotionAwareModel, grasps) -> dict:
    """:func:`facing_stats` of the model's predictions for every grasp of ``grasps`` at
    each of :data:`FACING_SPEEDS` and :data:`FACING_DIRECTIONS` directions, pooled, plus
    the same at the fastest speed alone (``at_fastest``)."""
    directions = np.arange(FACING_DIRECTIONS) * (2.0 * np.pi / FACING_DIRECTIONS)
    approach = grasps.grasps[:, :3, 2]
    rows = []
    for v in FACING_SPEEDS:
        for d in directions:
            rows.append((v, d, model.predict(grasps, v, d)))
    n = len(grasps)
    a = np.concatenate([approach] * len(rows))
    d = np.concatenate([np.full(n, r[1]) for r in rows])
    p = np.concatenate([r[2] for r in rows])
    fastest = np.concatenate([np.full(n, r[0] == FACING_SPEEDS[-1]) for r in rows])
    out = facing_stats(a, d, p)
    out["speeds_mps"] = list(FACING_SPEEDS)
    out["at_fastest"] = facing_stats(a[fastest], d[fastest], p[fastest])
    return out


def _time_us(fn, repeat: int, rng: np.random.Generator) -> float:
    """Median wall time (us) of ``fn(speed, direction)`` over ``repeat`` calls."""
    args = [(rng.uniform(0.005, 0.05), rng.uniform(0, 2 * np.pi)) for _ in range(repeat)]
    for a in args[:5]:
        fn(*a)
    times = []
    for a in args:
        t = time.perf_counter()
        fn(*a)
        times.append(time.perf_counter() - t)
    return float(np.median(times) * 1e6)


def _hundred(grasps):
    """100 grasps of ``grasps`` (all of a 100-grasp database; repeated when fewer)."""
    if len(grasps) == 100:
        return grasps
    return grasps.subset(np.arange(100) % len(grasps))


def _mean(values) -> float | None:
    v = [x for x in values if x is not None]
    return float(np.mean(v)) if v else None


def bench_motion_aware(
    robot: str,
    directory: str | Path | None = None,
    objects: list[str] | None = None,
    repeat: int = 200,
    protocol: str = "paper",
) -> dict:
    """Per object and on average (over the objects that have a model of ``protocol``'s
    data): held-out ``accuracy``, ``fpr``, ``fnr``, ``ranking`` (from training),
    ``infer_us_100`` (the median time of ``predict`` on 100 grasps, us: the table where the
    model ships one, else the exact network), and ``facing_motion``; see the module
    docstring."""
    from dyngrasp.grasps.database import load_grasp_database
    from dyngrasp.objects.registry import object_names

    robot = getattr(robot, "name", robot)
    names = objects if objects is not None else object_names()
    rng = np.random.default_rng(0)
    per_object: dict[str, dict] = {}
    missing = []
    for name in names:
        if not weights_path(robot, name, directory, protocol).exists():
            missing.append(name)
            continue
        model = MotionAwareModel.load(robot, name, directory, protocol)
        meta = model.meta
        test = meta.get("train", {}).get("test_metrics", {})
        grasps = load_grasp_database(robot, name)
        hundred = _hundred(grasps)
        if meta.get("table") and not model.has_table(hundred):
            model.prepare(hundred)
        fast = _time_us(lambda v, d, g=hundred, m=model: m.predict(g, v, d), repeat, rng)
        exact = _time_us(
            lambda v, d, g=hundred, m=model: m.predict(g, v, d, exact=True), repeat, rng
        )
        collection = meta.get("collection", {})
        per_object[name] = {
            "accuracy": test.get("accuracy"),
            "fpr": test.get("fpr"),
            "fnr": test.get("fnr"),
            "n_train": meta.get("train", {}).get("n_train"),
            "n_test": meta.get("train", {}).get("n_test"),
            "positive_rate": collection.get("positive_rate"),
            "majority_accuracy": test.get("majority_accuracy"),
            "auc": test.get("auc"),
            "bce": test.get("bce"),
            "n_attempts": collection.get("n_attempts"),
            "infer_us_100": fast,
            "infer_exact_us_100": exact,
            "table_max_abs_error": (meta.get("table") or {}).get("max_abs_error"),
            "ranking": meta.get("ranking"),
            "facing_motion": {
                "model": model_facing(model, grasps),
                "data": meta.get("facing_motion_data"),
            },
        }
    rows = list(per_object.values())
    facing = {
        key: {
            "mean_facing": _mean(r["facing_motion"][key]["mean_facing"] for r in rows),
            "mean_behind": _mean(r["facing_motion"][key]["mean_behind"] for r in rows),
            "difference": _mean(r["facing_motion"][key]["difference"] for r in rows),
            "correlation": _mean(r["facing_motion"][key]["correlation"] for r in rows),
        }
        for key in ("model", "data")
        if all(r["facing_motion"][key] for r in rows)
    }
    return {
        "robot": robot,
        "objects": list(per_object),
        "missing": missing,
        "accuracy": _mean(r["accuracy"] for r in rows),
        "fpr": _mean(r["fpr"] for r in rows),
        "fnr": _mean(r["fnr"] for r in rows),
        "infer_us_100": _mean(r["infer_us_100"] for r in rows),
        "infer_exact_us_100": _mean(r["infer_exact_us_100"] for r in rows),
        "majority_accuracy": _mean(r["majority_accuracy"] for r in rows),
        "facing_motion": facing,
        "paper": PAPER,
        "per_object": per_object,
    }

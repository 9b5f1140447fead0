"""``dyngrasp build motion-aware``: collect attempts, train, and write the model.

``build_motion_aware(robot, object)`` runs (or resumes) the collection of
:mod:`dyngrasp.quality.collect` over the object's grasp database, trains the network of
:mod:`dyngrasp.quality.train`, tabulates it for the database (:mod:`.model`), and writes
``data/quality/<robot>/<object>.npz`` (compressed, no pickle) and ``<object>.json``: the
parameters that made it (collection and training configurations, the number of attempts,
the database digest), the cost of an attempt, the held-out metrics, the table's
interpolation error, and the facing-motion statistics of the collected data.

``n_attempts`` defaults to 10,000 per object (the paper's); a smaller number gives a
cheaper build with the same command, and the JSON records the number used. ``quick``:
24 attempts and 3 epochs into a new temporary directory (or ``out_dir``), checkpoints
inside it, for tests.
"""

from __future__ import annotations

import json
import os
import tempfile
import time
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any

import numpy as np

from dyngrasp import __version__
from dyngrasp.files import atomic_write_text
from dyngrasp.jobs import ProgressView
from dyngrasp.quality.bench import facing_stats
from dyngrasp.quality.collect import (
    DATA_PROTOCOLS,
    OUTCOMES,
    CollectConfig,
    collect,
    collection_key,
    database_digest,
)
from dyngrasp.quality.features import FEATURE_NAMES, motion_features
from dyngrasp.quality.model import (
    PARAM_NAMES,
    WEIGHTS_DIR,
    MotionAwareModel,
    grasp_digest,
    weights_path,
)
from dyngrasp.quality.ranking import model_ranking
from dyngrasp.quality.train import TrainConfig, split, train

FORMAT_VERSION = 1
QUICK_COLLECT = CollectConfig(n_attempts=24, chunk=8)
QUICK_TRAIN = TrainConfig(epochs=3, batch=8)
#: Each data protocol's network and whether its file carries the run-time table of the
#: database's logits (:mod:`dyngrasp.quality.model`): the paper's 512-unit layers for the
#: paper's data, with the table (the exact 512 x 512 layer costs about 0.4 ms per 100
#: grasps); 64-unit layers for the executed approach's, evaluated exactly (tens of us per
#: 100 grasps), so its files hold the weights alone (about 12 kB).
TRAIN_CONFIGS = {"paper": TrainConfig(), "dyngrasp": TrainConfig(hidden=64)}
TABLES = {"paper": True, "dyngrasp": False}
#: Random (speed, direction) queries per grasp to measure the table's interpolation error.
TABLE_CHECK_QUERIES = 20

__all__ = ["build_motion_aware", "dataset_arrays"]


def dataset_arrays(grasps, data: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Features (M, 21) and labels (M,) of collected attempts ``data`` on ``grasps``."""
    g = data["grasp"]
    x = motion_features(
        grasps.grasps[g], grasps.pregrasps[g], data["speed_mps"], data["direction_obj_rad"]
    )
    return x, np.asarray(data["success"], bool)


def _table_error(model: MotionAwareModel, grasps, rng: np.random.Generator) -> dict:
    """Max and mean absolute probability error of the table against the exact network."""
    lo, hi = model.speed_range_mps
    errs = []
    for _ in range(TABLE_CHECK_QUERIES):
        v = rng.uniform(lo, hi, len(grasps))
        d = rng.uniform(0, 2 * np.pi, len(grasps))
        errs.append(np.abs(model.predict(grasps, v, d) - model.predict(grasps, v, d, exact=True)))
    e = np.concatenate(errs)
    return {"max_abs_error": float(e.max()), "mean_abs_error": float(e.mean())}


def build_motion_aware(
    robot,
    object: str,
    quick: bool = False,
    workers: int = 1,
    n_attempts: int | None = None,
    out_dir: str | Path | None = None,
    progress: bool | ProgressView = True,
    log=None,
    cache_attempts: bool = False,
    data_protocol: str = "paper",
) -> dict:
    """Build (or resume) and write the motion-aware model of ``object`` ('all' for every
    object) for ``robot`` (a name or RobotSpec); returns a JSON-ready summary. ``workers``
    processes run the attempts (1: in this process). The attempts are checkpointed in the
    cache (:func:`~dyngrasp.quality.collect.collection_dir`), a quick build's inside
    ``out_dir`` unless ``cache_attempts``. ``data_protocol``: whose attempts
    (:data:`~dyngrasp.quality.collect.DATA_PROTOCOLS`); the model goes where
    :func:`~dyngrasp.quality.model.weights_path` puts that protocol's."""
    if data_protocol not in DATA_PROTOCOLS:
        raise ValueError(f"data protocol {data_protocol!r}: choose one of {list(DATA_PROTOCOLS)}")
    from dyngrasp.objects.registry import object_names

    if object == "all":
        if quick and out_dir is None:
            out_dir = tempfile.mkdtemp(prefix="dyngrasp-quality-")
        return {
            "objects": [
                build_motion_aware(
                    robot,
                    o,
                    quick,
                    workers,
                    n_attempts,
                    out_dir,
                    progress,
                    log,
                    cache_attempts,
                    data_protocol,
                )
                for o in object_names()
            ]
        }
    from dyngrasp.grasps.database import read_grasp_database
    from dyngrasp.robots import get_robot

    spec = get_robot(robot) if isinstance(robot, str) else robot
    if out_dir is None:
        out_dir = Path(tempfile.mkdtemp(prefix="dyngrasp-quality-")) if quick else WEIGHTS_DIR
    out_dir = Path(out_dir)
    db = read_grasp_database(spec.name, object)
    grasps = db.grasp_set
    ccfg = DATA_PROTOCOLS[data_protocol]
    if quick:
        ccfg = replace(ccfg, n_attempts=QUICK_COLLECT.n_attempts, chunk=QUICK_COLLECT.chunk)
    if n_attempts is not None:
        ccfg = replace(ccfg, n_attempts=int(n_attempts))
    tcfg = TRAIN_CONFIGS[data_protocol]
    if quick:
        tcfg = replace(tcfg, epochs=QUICK_TRAIN.epochs, batch=QUICK_TRAIN.batch)
    started = time.perf_counter()
    data = collect(
        spec,
        object,
        grasps,
        ccfg,
        workers=workers,
        progress=progress,
        log=log,
        folder=out_dir / "attempts" / data_protocol / f"{spec.name}_{object}"
        if quick and not cache_attempts
        else None,
    )
    collect_wall = time.perf_counter() - started
    x, y = dataset_arrays(grasps, data)
    params, tmeta = train(x, y, tcfg, log=log)
    model = MotionAwareModel(params, {"speed_range_mps": [ccfg.speed_min_mps, ccfg.speed_max_mps]})
    tables: dict[str, np.ndarray] = {}
    table_meta = None
    if TABLES[data_protocol]:
        table = model.table_logits(grasps)
        model.prepare(grasps, table.astype(np.float16))
        speeds, directions = model.table_grid()
        tables = {
            "table_speeds_mps": speeds.astype(np.float32),
            "table_directions_rad": directions.astype(np.float32),
            "table_logits": table.astype(np.float16),
        }
        table_meta = {
            "database_digest": grasp_digest(grasps),
            "n_speeds": len(speeds),
            "n_directions": len(directions),
            "dtype": "float16 logits",
            **_table_error(model, grasps, np.random.default_rng([ccfg.seed, 5])),
        }
    _, test = split(y, tcfg.test_fraction, tcfg.seed)
    ranking = model_ranking(model, grasps, data, test)
    seconds = data["seconds"]
    meta: dict[str, Any] = {
        "version": FORMAT_VERSION,
        "dyngrasp_version": __version__,
        "robot": spec.name,
        "object": object,
        "quick": bool(quick),
        "built": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "features": list(FEATURE_NAMES),
        "speed_range_mps": [ccfg.speed_min_mps, ccfg.speed_max_mps],
        "database": {
            "digest": database_digest(grasps),
            "n_grasps": len(grasps),
            "built": db.meta.get("built"),
        },
        "collection": {
            "n_attempts": int(len(y)),
            "n_attempts_target": 10_000,
            "attempts_per_grasp": len(y) / max(1, len(grasps)),
            "config": asdict(ccfg),
            "key": collection_key(spec.name, ccfg, grasps),
            "positive_rate": float(y.mean()) if len(y) else None,
            "outcomes": {
                name: int(np.sum(data["outcome"] == k)) for k, name in enumerate(OUTCOMES)
            },
            "attempt_s_mean": float(seconds.mean()),
            "attempt_s_median": float(np.median(seconds)),
            "attempt_steps_mean": float(data["steps"].mean()),
            "attempts_wall_s_sum": float(seconds.sum()),
            "wall_s_this_run": round(collect_wall, 1),
            "success_rate_by_speed": _by_speed(data, ccfg),
        },
        "data_protocol": data_protocol,
        "train": tmeta,
        "ranking": ranking,
        "table": table_meta,
        "facing_motion_data": facing_stats(
            grasps.grasps[data["grasp"], :3, 2], data["direction_obj_rad"], y
        ),
    }
    path = weights_path(spec.name, object, out_dir, data_protocol)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp.npz")
    np.savez_compressed(tmp, **{k: params[k] for k in PARAM_NAMES}, **tables)
    os.replace(tmp, path)
    atomic_write_text(path.with_suffix(".json"), json.dumps(meta, indent=1) + "\n")
    test = tmeta["test_metrics"]
    return {
        "robot": spec.name,
        "object": object,
        "path": str(path),
        "bytes": path.stat().st_size,
        "n_attempts": int(len(y)),
        "positive_rate": meta["collection"]["positive_rate"],
        "attempt_s_mean": meta["collection"]["attempt_s_mean"],
        "accuracy": test["accuracy"],
        "fpr": test["fpr"],
        "fnr": test["fnr"],
        "majority_accuracy": test["majority_accuracy"],
        "train_seconds": tmeta["train_seconds"],
        "build_s": round(time.perf_counter() - started, 1),
        "table_max_abs_error": table_meta["max_abs_error"] if table_meta else None,
    }


def _by_speed(data: dict[str, np.ndarray], cfg: CollectConfig) -> list[dict]:
    """Success rate of the attempts in three equal bins of speed (m/s)."""
    v = data["speed_mps"]
    s = np.asarray(data["success"], bool)
    edges = np.linspace(cfg.speed_min_mps, cfg.speed_max_mps, 4)
    out = []
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        m = (v >= lo) & (v <= hi)
        out.append(
            {
                "speed_mps": [round(float(lo), 4), round(float(hi), 4)],
                "n": int(m.sum()),
                "success_rate": float(s[m].mean()) if m.any() else None,
            }
        )
    return out

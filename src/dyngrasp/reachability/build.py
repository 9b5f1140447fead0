"""Building a reachability map: label every grid cell, then the signed distance field.

The grid's positions are labelled in chunks of ``CHUNK_POSITIONS`` (r, z) points, every
approach direction and roll of each, on a :class:`dyngrasp.jobs.Runner` whose
per-process state is a :class:`~dyngrasp.reachability.label.Labeller`. A finished chunk
is written atomically to ``cache_dir('reachability')/<robot>-<key>/chunk_NNNNN.npz``
(its packed labels, its labelling time and counts), so an interrupted build resumes
where it stopped; the key hashes the grid, the IK settings, the seed, the build version
and the URDF, so a changed build never reuses stale chunks. Chunk ``c`` draws its random
IK seeds from ``default_rng([seed, c])``: the labels do not depend on the order or the
number of worker processes.
"""

from __future__ import annotations

import hashlib
import tempfile
import time
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from dyngrasp.jobs import Arrays, Chunk, ProgressView, Runner, job_dir
from dyngrasp.reachability.grid import ReachGrid, default_grid, ray_poses
from dyngrasp.reachability.label import IKSettings, Labeller
from dyngrasp.reachability.lookup import MAP_DIR
from dyngrasp.reachability.sdf import (
    ANGLE_SCALE_M,
    FORMAT_VERSION,
    SEAM_PAD,
    quantise,
    save_map,
    signed_distance,
)
from dyngrasp.robots import RobotSpec, get_robot

BUILD_VERSION = 1
CHUNK_POSITIONS = 4


def _positions(grid: ReachGrid) -> np.ndarray:
    """All (r index, z index) pairs (P, 2), r-major."""
    ri, zi = np.meshgrid(np.arange(grid.n_r), np.arange(grid.n_z), indexing="ij")
    return np.stack([ri.reshape(-1), zi.reshape(-1)], axis=1)


def label_chunk(
    labeller: Labeller, grid: ReachGrid, positions: np.ndarray, rng: np.random.Generator
) -> np.ndarray:
    """Labels (P, n_azimuth, n_elevation, n_roll) of the grid cells at ``positions``
    (P, 2) (r index, z index)."""
    rolls = grid.axis("roll")
    out = np.zeros((len(positions), grid.n_azimuth, grid.n_elevation, grid.n_roll), bool)
    for k, (i, j) in enumerate(positions):
        rays = ray_poses(grid, np.array([i]), np.array([j])).reshape(-1, 4, 4)
        out[k] = labeller.rays(rays, rolls, rng).reshape(out.shape[1:])
    return out


def _build_params(spec: RobotSpec, grid: ReachGrid, settings: IKSettings, seed: int) -> dict:
    """What the labels depend on (hashed into the checkpoint directory's name)."""
    return {
        "grid": grid.to_dict(),
        "ik": settings.to_dict(),
        "seed": seed,
        "version": BUILD_VERSION,
        "urdf": hashlib.sha1(Path(spec.urdf_path).read_bytes()).hexdigest(),
    }


def _label_job(labeller: Labeller, args: tuple) -> Arrays:
    """Chunk ``c`` = ``args`` (grid, positions, seed, c): its labels packed into bits
    (``labels``, ``shape``), its labelling time (``seconds``, s) and the labeller's IK
    targets and collision checks it took (``ik_targets``, ``checks``)."""
    grid, positions, seed, c = args
    ik0, checks0 = labeller.ik_targets, labeller.checks
    t0 = time.perf_counter()
    labels = label_chunk(labeller, grid, positions, np.random.default_rng([seed, c]))
    return {
        "labels": np.packbits(labels.reshape(-1)),
        "shape": np.array(labels.shape),
        "seconds": np.float64(time.perf_counter() - t0),
        "ik_targets": np.int64(labeller.ik_targets - ik0),
        "checks": np.int64(labeller.checks - checks0),
    }


def build_reachability(
    robot,
    quick: bool = False,
    progress: bool | ProgressView = True,
    out_dir: Path | str | None = None,
    workers: int = 1,
    seed: int = 0,
    grid: ReachGrid | None = None,
    settings: IKSettings | None = None,
    angle_scale_m: float = ANGLE_SCALE_M,
) -> dict:
    """Label the grid of ``robot`` (name or spec), build its signed distance field and
    write ``<robot>.npz`` / ``<robot>.json``; returns build statistics.

    ``quick``: the coarse test grid, written to ``out_dir`` or a new temporary directory
    (never over the shipped map). Otherwise the shipped grid, written to ``out_dir`` or
    the package's ``data/reachability/``. ``workers`` processes label chunks in parallel
    (default 1). Checkpoints are kept under ``cache_dir('reachability')``.
    """
    spec = robot if isinstance(robot, RobotSpec) else get_robot(robot)
    name = spec.name
    grid = grid or default_grid(name, quick)
    settings = settings or IKSettings()
    if out_dir is None:
        out_dir = Path(tempfile.mkdtemp(prefix="dyngrasp-reach-")) if quick else MAP_DIR
    out_dir = Path(out_dir)
    ckpt = job_dir(
        "reachability", f"{name}-", _build_params(spec, grid, settings, seed), 12, "sha1"
    )
    positions = _positions(grid)
    chunks = [positions[i : i + CHUNK_POSITIONS] for i in range(0, len(positions), CHUNK_POSITIONS)]
    wall0 = time.perf_counter()
    with Runner(Labeller, (spec, settings), workers) as runner:
        done = runner.run(
            _label_job,
            [Chunk(f"chunk_{c:05d}", (grid, pos, seed, c)) for c, pos in enumerate(chunks)],
            ckpt,
            progress=progress,
            desc=f"reachability {name}",
        )
    label_wall = time.perf_counter() - wall0

    labels = np.zeros(grid.shape, bool)
    label_s, ik_targets, checks = 0.0, 0, 0
    for pos, d in zip(chunks, done.arrays, strict=True):
        shape = tuple(int(v) for v in d["shape"])
        packed = np.unpackbits(d["labels"], count=int(np.prod(shape))).astype(bool)
        labels[pos[:, 0], pos[:, 1]] = packed.reshape(shape)
        label_s += float(d["seconds"])
        ik_targets += int(d["ik_targets"])
        checks += int(d["checks"])
    t0 = time.perf_counter()
    sdf = signed_distance(labels, grid, angle_scale_m)
    sdf_q, scale = quantise(sdf)
    sdf_s = time.perf_counter() - t0
    meta = {
        "robot": name,
        "version": BUILD_VERSION,
        "format_version": FORMAT_VERSION,
        "quick": bool(quick),
        "grid": grid.to_dict(),
        "axes": {
            "r": [0.0, grid.r_max, grid.r_step],
            "z": [grid.z_min, grid.z_max, grid.z_step],
            "azimuth_deg_step": 360.0 / grid.n_azimuth,
            "elevation_deg_step": 180.0 / (grid.n_elevation - 1),
            "roll_deg_step": 360.0 / grid.n_roll,
        },
        "ik": (
            {"method": "analytic (every closed-form branch)"}
            if spec.ur_dh is not None
            else {
                "method": "damped least squares",
                **settings.to_dict(),
                "position_tol_m": 1e-4,
                "orientation_tol_rad": 1e-3,
            }
        ),
        "collision": "PlanningScene: floor plane and self collision, gripper open, margin 0",
        "seed": seed,
        "angle_scale_m": angle_scale_m,
        "seam_pad_cells": SEAM_PAD,
        "quantisation": {"dtype": "int8", "scale_m": scale},
        "cells": grid.size,
        "reachable_fraction": float(labels.mean()),
        "label_s": round(label_s, 2),
        "sdf_s": round(sdf_s, 2),
        "build_s": round(label_s + sdf_s, 2),
        "ik_targets": ik_targets,
        "collision_checks": checks,
        "built_at": datetime.now(UTC).isoformat(timespec="seconds"),
    }
    npz, js = save_map(out_dir, name, sdf_q, scale, labels, meta)
    return {
        **{k: meta[k] for k in ("robot", "quick", "cells", "reachable_fraction")},
        "label_s": meta["label_s"],
        "sdf_s": meta["sdf_s"],
        "build_s": meta["build_s"],
        "wall_s": round(label_wall + sdf_s, 2),
        "chunks": len(chunks),
        "chunks_resumed": done.resumed,
        "map_bytes": npz.stat().st_size,
        "map": str(npz),
        "params": str(js),
        "workers": workers,
        "checkpoints": str(ckpt),
    }


__all__ = ["build_reachability", "label_chunk"]

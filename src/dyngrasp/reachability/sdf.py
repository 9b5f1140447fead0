"""The signed distance field of a labelled reachability grid, and its file format.

Metric: a grid displacement ``(dr, dz, da, de, dg)`` (m, m, rad, rad, rad) has length
``sqrt(dr^2 + dz^2 + L^2 (da^2 + de^2 + dg^2))`` with ``L = angle_scale_m`` metres per
radian (about the distance from the wrist to the TCP: turning the hand by 1 rad about the
wrist moves the TCP about that far). The field is in metres of that metric: at a
reachable cell, plus the distance to the nearest unreachable cell; at an unreachable
cell, minus the distance to the nearest reachable one. Neighbouring cells of opposite
labels get values of opposite sign and equal size, so the interpolated zero level lies
halfway between them.

Distances run across the coordinate seams: azimuth and roll wrap; below ``elevation = 0``
and above ``elevation = pi`` the grid continues at ``azimuth + pi, roll + pi`` (the same
orientations, see :func:`dyngrasp.reachability.grid.pole_neighbour`); across the base axis
``r = 0`` it continues at ``r``, ``azimuth + pi`` (the same position and orientation seen
from the other side). The grid's outer faces (``r_max``, ``z_min``, ``z_max``) are not
seams: distances there are measured inside the grid only.

Files: ``<robot>.npz`` (``np.savez_compressed``, no pickle) holds ``sdf`` (int8, the field
divided by ``scale`` and rounded, clipped to +-127), ``scale`` (m per unit) and ``labels``
(the labels packed with ``np.packbits``); ``<robot>.json`` beside it holds the build
parameters and statistics.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from scipy.ndimage import distance_transform_edt

from dyngrasp.files import atomic_write_text
from dyngrasp.reachability.grid import ReachGrid

#: Metres of the distance metric per radian of azimuth, elevation or roll.
ANGLE_SCALE_M = 0.15
#: Most cells of wrapped or reflected context added on each side of a seam before the
#: distance transform (distances longer than this across a seam are overestimated).
SEAM_PAD = 8
FORMAT_VERSION = 1


def _half(n: int) -> int:
    return n // 2


def _pad_seams(labels: np.ndarray, pads: tuple[int, int, int, int]) -> np.ndarray:
    """``labels`` (r, z, azimuth, elevation, roll) with context across every seam:
    ``pads`` cells at r < 0, at both elevation poles, and on both sides of azimuth and
    roll."""
    pr, pa, pe, pg = pads
    n_a, n_g = labels.shape[2], labels.shape[4]
    # Across a pole: the elevation mirrored, azimuth and roll turned by half a turn.
    turned = np.roll(labels, (_half(n_a), _half(n_g)), axis=(2, 4))
    below = turned[:, :, :, 1 : pe + 1][:, :, :, ::-1]
    above = turned[:, :, :, -pe - 1 : -1][:, :, :, ::-1]
    x = np.concatenate([below, labels, above], axis=3)
    # Across the base axis: radius mirrored, azimuth turned by half a turn.
    if pr:
        mirror = np.roll(x[1 : pr + 1], _half(n_a), axis=2)[::-1]
        x = np.concatenate([mirror, x], axis=0)
    return np.pad(x, ((0, 0), (0, 0), (pa, pa), (0, 0), (pg, pg)), mode="wrap")


def signed_distance(
    labels: np.ndarray, grid: ReachGrid, angle_scale_m: float = ANGLE_SCALE_M
) -> np.ndarray:
    """The signed distance field (float32, metres of the documented metric) of boolean
    ``labels`` of shape ``grid.shape``. All-reachable or all-unreachable grids get
    ``+-`` the grid's diagonal."""
    labels = np.asarray(labels, bool)
    if labels.shape != grid.shape:
        raise ValueError(f"labels {labels.shape} do not match grid {grid.shape}")
    da, de, dg = grid.angle_steps
    sampling = (
        grid.r_step,
        grid.z_step,
        angle_scale_m * da,
        angle_scale_m * de,
        angle_scale_m * dg,
    )
    if labels.all() or not labels.any():
        diag = float(np.sqrt(np.sum((np.array(sampling) * np.array(grid.shape)) ** 2)))
        return np.full(grid.shape, diag if labels.all() else -diag, np.float32)
    pads = (
        min(SEAM_PAD, grid.n_r - 1),
        min(SEAM_PAD, grid.n_azimuth),
        min(SEAM_PAD, grid.n_elevation - 2),
        min(SEAM_PAD, grid.n_roll),
    )
    x = _pad_seams(labels, pads)
    inside = distance_transform_edt(x, sampling=sampling).astype(np.float32)
    outside = distance_transform_edt(~x, sampling=sampling).astype(np.float32)
    sdf = inside - outside
    pr, pa, pe, pg = pads
    return np.ascontiguousarray(
        sdf[pr:, :, pa : pa + grid.n_azimuth, pe : pe + grid.n_elevation, pg : pg + grid.n_roll]
    )


def quantise(sdf: np.ndarray, clip_m: float | None = None) -> tuple[np.ndarray, float]:
    """``(q, scale)``: int8 ``q = round(sdf / scale)`` with ``scale = clip_m / 127``;
    ``clip_m`` defaults to the largest positive value (distances further outside than
    that are clipped: they rank poses that are unreachable either way)."""
    sdf = np.asarray(sdf, np.float32)
    if clip_m is None:
        clip_m = float(max(sdf.max(), 1e-6))
    scale = clip_m / 127.0
    q = np.clip(np.rint(sdf / scale), -127, 127).astype(np.int8)
    return q, float(scale)


def map_paths(directory: Path, robot: str) -> tuple[Path, Path]:
    """``(<robot>.npz, <robot>.json)`` in ``directory``."""
    directory = Path(directory)
    return directory / f"{robot}.npz", directory / f"{robot}.json"


def save_map(
    directory: Path,
    robot: str,
    sdf_q: np.ndarray,
    scale: float,
    labels: np.ndarray,
    meta: dict,
) -> tuple[Path, Path]:
    """Write ``<robot>.npz`` and ``<robot>.json`` atomically into ``directory``."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    npz, js = map_paths(directory, robot)
    tmp = npz.with_name(f".{npz.stem}.tmp.npz")
    np.savez_compressed(
        tmp,
        sdf=np.asarray(sdf_q, np.int8),
        scale=np.float64(scale),
        labels=np.packbits(np.asarray(labels, bool).reshape(-1)),
        shape=np.array(labels.shape, np.int64),
    )
    tmp.replace(npz)
    atomic_write_text(js, json.dumps(meta, indent=2, sort_keys=True) + "\n")
    return npz, js


def load_arrays(npz: Path) -> dict[str, np.ndarray]:
    """The arrays of a map file: ``sdf`` (int8), ``scale`` (float), ``labels`` (bool)."""
    with np.load(npz, allow_pickle=False) as f:
        shape = tuple(int(v) for v in f["shape"])
        n = int(np.prod(shape))
        labels = np.unpackbits(f["labels"], count=n).astype(bool).reshape(shape)
        return {"sdf": f["sdf"], "scale": float(f["scale"]), "labels": labels}

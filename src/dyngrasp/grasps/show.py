"""Summaries and pictures of a grasp database (``dyngrasp grasps show``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from dyngrasp.geometry import transform_points
from dyngrasp.grasps.database import database_path, read_grasp_database
from dyngrasp.robots import get_robot

#: Orthographic views: (title, horizontal axis, vertical axis) of the object frame.
VIEWS = (("front (x-z)", 0, 2), ("side (y-z)", 1, 2), ("top (x-y)", 0, 1))
#: Length (m) of the wrist stem drawn behind the palm.
STEM_M = 0.04


def grasps_show(
    robot: str, object: str, png: str | Path | None = None, directory: str | Path | None = None
) -> dict:
    """JSON-ready summary of the database of ``object`` for ``robot``: ``count``, the
    success-rate distribution, the build parameters, and per grasp ``success_rate``,
    ``trials``, ``width_m``, ``position`` (m) and ``approach`` (unit vector), both in the
    object frame. With ``png``, draws the object in three orthographic views with every
    grasp as a gripper outline coloured by its success rate."""
    robot = getattr(robot, "name", robot)
    db = read_grasp_database(robot, object, directory)
    gs = db.grasp_set
    rate = np.asarray(gs.success_rate, float)
    out = {
        "robot": robot,
        "object": object,
        "path": str(database_path(robot, object, directory)),
        "count": len(gs),
        "success_rate_min": float(np.min(rate)) if len(gs) else None,
        "success_rate_median": float(np.median(rate)) if len(gs) else None,
        "success_rate_mean": float(np.mean(rate)) if len(gs) else None,
        "validation": db.meta.get("validation"),
        "built": db.meta.get("built"),
        "grasps": [
            {
                "success_rate": float(rate[i]),
                "trials": int(db.trials[i]),
                "width_m": float(gs.width_m[i]),
                "position": [float(v) for v in gs.grasps[i, :3, 3]],
                "approach": [float(v) for v in gs.grasps[i, :3, 2]],
            }
            for i in range(len(gs))
        ],
    }
    if png is not None:
        draw_grasps(robot, object, png, directory)
        out["png"] = str(png)
    return out


def gripper_outline(grasp: np.ndarray, width_m: float, pad_length_m: float) -> np.ndarray:
    """Line segments (4, 2, 3) of a parallel-jaw outline (two fingers, palm bar, wrist
    stem) for TCP pose ``grasp`` (4x4), fingers ``width_m`` apart, in the grasp's frame."""
    h, half = 0.5 * pad_length_m, 0.5 * width_m
    local = np.array(
        [
            [[0.0, half, -h], [0.0, half, h]],
            [[0.0, -half, -h], [0.0, -half, h]],
            [[0.0, -half, -h], [0.0, half, -h]],
            [[0.0, 0.0, -h], [0.0, 0.0, -h - STEM_M]],
        ]
    )
    return transform_points(np.asarray(grasp)[None, None], local)


def draw_grasps(
    robot: str, object: str, png: str | Path, directory: str | Path | None = None
) -> Path:
    """Write the PNG of :func:`grasps_show` and return its path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection, PolyCollection

    from dyngrasp.grasps.sampling import object_mesh
    from dyngrasp.objects.models import object_model

    db = read_grasp_database(robot, object, directory)
    gs = db.grasp_set
    mesh = object_mesh(object_model(object, "mesh"))
    tris = np.asarray(mesh.triangles)
    pad = get_robot(robot).finger_depth_m
    segments = np.array(
        [gripper_outline(g, w + 0.01, pad) for g, w in zip(gs.grasps, gs.width_m, strict=True)]
    ).reshape(-1, 2, 3)
    colours = plt.get_cmap("viridis")(np.repeat(np.clip(gs.success_rate, 0, 1), 4))
    fig, axes = plt.subplots(1, 3, figsize=(15, 5.4))
    for ax, (title, i, j) in zip(axes, VIEWS, strict=True):
        ax.add_collection(
            PolyCollection(tris[:, :, [i, j]], facecolor="#e8a060", edgecolor="none", alpha=0.35)
        )
        ax.add_collection(LineCollection(segments[:, :, [i, j]], colors=colours, linewidths=0.8))
        pts = np.concatenate([tris.reshape(-1, 3), segments.reshape(-1, 3)])
        lo, hi = pts.min(0), pts.max(0)
        ax.set_xlim(lo[i] - 0.01, hi[i] + 0.01)
        ax.set_ylim(lo[j] - 0.01, hi[j] + 0.01)
        ax.set_aspect("equal")
        ax.set_title(title)
        ax.set_xlabel("xyz"[i] + " (m)")
        ax.set_ylabel("xyz"[j] + " (m)")
    rate = gs.success_rate
    summary = (
        f"{object} / {robot}: {len(gs)} grasps, success rate min {rate.min():.2f}, "
        f"mean {rate.mean():.2f} (colour: viridis 0 to 1)"
        if len(gs)
        else f"{object} / {robot}: no grasps"
    )
    fig.suptitle(summary)
    fig.tight_layout()
    png = Path(png)
    fig.savefig(png, dpi=90)
    plt.close(fig)
    return png

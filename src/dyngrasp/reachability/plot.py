"""A picture of where the arm reaches: an x-y slice of the map at one height and orientation."""

from __future__ import annotations

import os

import numpy as np

from dyngrasp.errors import DyngraspError
from dyngrasp.geometry import rpy_to_matrix
from dyngrasp.reachability.grid import poses_from_coordinates
from dyngrasp.reachability.lookup import ReachabilityMap
from dyngrasp.robots import get_robot

#: Named orientations. ``down``: approach straight down, fingers closing along base y
#: (fixed in the base frame). ``outward`` / ``inward``: approach horizontal, pointing away
#: from / towards the base axis, fingers closing horizontally along the tangent (fixed
#: relative to the radial direction of each position).
ORIENTATIONS = ("down", "outward", "inward")


def slice_poses(xy: np.ndarray, z: float, orientation) -> np.ndarray:
    """TCP poses (N, 4, 4) at positions ``xy`` (N, 2) (m) and height ``z`` (m).

    ``orientation``: one of :data:`ORIENTATIONS`, a rotation matrix (3, 3) or roll, pitch,
    yaw (rad) of the TCP in the base frame."""
    xy = np.asarray(xy, float).reshape(-1, 2)
    r = np.hypot(xy[:, 0], xy[:, 1])
    phi = np.arctan2(xy[:, 1], xy[:, 0])
    if isinstance(orientation, str):
        if orientation == "down":
            return poses_from_coordinates(r, z, phi, -phi, np.pi, 0.0)
        if orientation in ("outward", "inward"):
            az = 0.0 if orientation == "outward" else -np.pi
            return poses_from_coordinates(r, z, phi, az, np.pi / 2, 0.0)
        raise DyngraspError(
            f"unknown orientation {orientation!r}: choose one of {', '.join(ORIENTATIONS)}, "
            "a 3x3 rotation or roll, pitch, yaw"
        )
    rot = np.asarray(orientation, float)
    if rot.shape == (3,):
        rot = rpy_to_matrix(rot)
    if rot.shape != (3, 3):
        raise DyngraspError("orientation must be a name, a 3x3 rotation or roll, pitch, yaw")
    t = np.tile(np.eye(4), (len(xy), 1, 1))
    t[:, :3, :3] = rot
    t[:, :2, 3] = xy
    t[:, 2, 3] = z
    return t


def plot_reachability(
    robot,
    png,
    z: float = 0.1,
    orientation="down",
    reach_map: ReachabilityMap | None = None,
    resolution_m: float = 0.01,
    check: int = 400,
    seed: int = 0,
) -> dict:
    """Write an x-y slice of ``robot``'s map at height ``z`` (m) and ``orientation`` (see
    :func:`slice_poses`) to ``png``: the interpolated value (m, colour; the zero level as a
    black contour), and, for ``check`` random positions of the slice, the ground-truth
    collision-free IK result (dots: reachable, crosses: not). Returns a summary."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    spec = robot if not isinstance(robot, str) else get_robot(robot)
    m = reach_map or ReachabilityMap.load(spec.name)
    png = os.fspath(png)
    parent = os.path.dirname(os.path.abspath(png))
    if not os.path.isdir(parent):
        raise DyngraspError(f"directory {parent} does not exist")
    half = m.grid.r_max
    xs = np.arange(-half, half + 1e-9, resolution_m)
    gx, gy = np.meshgrid(xs, xs, indexing="xy")
    xy = np.stack([gx.reshape(-1), gy.reshape(-1)], axis=1)
    value = m.value(slice_poses(xy, z, orientation)).reshape(gx.shape)

    fig, ax = plt.subplots(figsize=(6.4, 5.6))
    # Colours span the reachable values; deeper outside saturates.
    lim = max(float(value.max()), 0.02)
    im = ax.imshow(
        value,
        origin="lower",
        extent=(xs[0], xs[-1], xs[0], xs[-1]),
        cmap="RdBu",
        vmin=-lim,
        vmax=lim,
    )
    if value.min() < 0 < value.max():
        ax.contour(gx, gy, value, levels=[0.0], colors="k", linewidths=1.0)
    fig.colorbar(im, ax=ax, label="reachability (signed distance, m)")
    agree = None
    if check > 0:
        from dyngrasp.reachability.label import IKSettings, Labeller

        rng = np.random.default_rng(seed)
        r = half * np.sqrt(rng.uniform(size=check))
        phi = rng.uniform(-np.pi, np.pi, size=check)
        pts = np.stack([r * np.cos(phi), r * np.sin(phi)], axis=1)
        poses = slice_poses(pts, z, orientation)
        ik = m.meta.get("ik", {})
        lab = Labeller(
            spec, IKSettings(**{k: ik[k] for k in IKSettings.__dataclass_fields__ if k in ik})
        )
        try:
            truth = lab.poses(poses, rng)
        finally:
            lab.close()
        agree = float(np.mean(truth == (m.value(poses) > 0)))
        ax.scatter(
            *pts[truth].T, s=9, c="limegreen", edgecolors="k", linewidths=0.3, label="IK found"
        )
        ax.scatter(*pts[~truth].T, s=9, c="k", marker="x", linewidths=0.6, label="no IK")
        ax.legend(loc="upper right", fontsize=7, framealpha=0.8)
    ax.plot(0, 0, marker="+", color="m", markersize=12)
    name = orientation if isinstance(orientation, str) else "given"
    title = f"{spec.name} reachability, z = {z:.2f} m, orientation {name}"
    if agree is not None:
        title += f"\nmap sign agrees with IK at {100 * agree:.0f}% of {check} checks"
    ax.set_title(title, fontsize=9)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    plt.close(fig)
    return {
        "robot": spec.name,
        "png": png,
        "z": z,
        "orientation": name,
        "reachable_area_fraction": float((value > 0).mean()),
        "check_agreement": agree,
    }

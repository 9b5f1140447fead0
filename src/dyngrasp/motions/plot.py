"""Bird's-eye plots of tasks, in the style of the paper's Fig. 4.

The view is the base frame from above (x right, y up, metres, equal axes): a cross at the
robot base, a dashed x axis, each conveyor path as a line with an arrow at its end
showing the direction of travel and a dot at its start, obstacles as their footprint
circles with names, the top slab as a rectangle. For up to 10 tasks the obstacle
regions are drawn as well and obstacles are labelled.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Polygon

from dyngrasp.errors import DyngraspError
from dyngrasp.geometry import quat_to_matrix
from dyngrasp.motions.layout import obstacle_regions, slab_pose
from dyngrasp.motions.paths import ConveyorMotion
from dyngrasp.motions.task import Task
from dyngrasp.objects import get_object

_DETAIL_LIMIT = 10


def _slab_corners(task: Task) -> np.ndarray:
    centre, quat, size = slab_pose(task)
    rot = quat_to_matrix(np.array(quat))[:2, :2]
    hx, hy = 0.5 * size[0], 0.5 * size[1]
    local = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])
    return local @ rot.T + np.array(centre[:2])


def plot_tasks(tasks: list[Task], path_png: str | os.PathLike[str]) -> None:
    """Draw ``tasks`` from above into the PNG file ``path_png`` (written atomically)."""
    tasks = list(tasks)
    path_png = Path(path_png)
    fig = Figure(figsize=(7, 7), dpi=120)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    detail = len(tasks) <= _DETAIL_LIMIT
    extent = [0.3]
    ax.axhline(0.0, color="0.6", linestyle="--", linewidth=0.8, zorder=0)
    for task in tasks:
        motion = ConveyorMotion(task)
        xy = motion.position(np.linspace(0.0, motion.duration, 400))[:, :2]
        extent.append(float(np.abs(xy).max()))
        alpha = 1.0 if detail else 0.5
        ax.plot(xy[:, 0], xy[:, 1], color="tab:red", linewidth=1.5, alpha=alpha)
        ax.plot(*xy[0], "o", color="tab:red", markersize=3, alpha=alpha)
        ax.annotate(
            "",
            xy=tuple(xy[-1]),
            xytext=tuple(xy[-12]),
            arrowprops={"arrowstyle": "-|>", "color": "tab:red", "alpha": alpha},
        )
        if task.slab:
            ax.add_patch(
                Polygon(_slab_corners(task), closed=True, facecolor="0.5", alpha=0.4, zorder=1)
            )
        if task.obstacles and detail and task.scenario == "obstacles":
            for region in obstacle_regions():
                ax.add_patch(
                    Polygon(
                        region.corners(task.theta_rad, task.distance_m),
                        closed=True,
                        fill=False,
                        edgecolor="tab:green",
                        linewidth=0.6,
                    )
                )
        for obstacle in task.obstacles:
            x, y = obstacle.position[:2]
            radius = get_object(obstacle.object).footprint_radius
            extent.append(float(np.hypot(x, y)) + radius)
            ax.add_patch(Circle((x, y), radius, facecolor="tab:blue", alpha=0.35, zorder=2))
            if detail:
                ax.annotate(obstacle.object, (x, y), fontsize=6, ha="center", va="center")
    ax.plot(0.0, 0.0, "k+", markersize=14, markeredgewidth=2)
    lim = 1.05 * max(extent)
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    names = sorted({(t.robot, t.scenario) for t in tasks})
    title = ", ".join(f"{r} {s}" for r, s in names) if len(names) <= 3 else "mixed tasks"
    ax.set_title(f"{title} ({len(tasks)} task{'s' if len(tasks) != 1 else ''})")
    ax.grid(True, linewidth=0.3)
    fig.tight_layout()
    tmp = path_png.with_name(f".{path_png.name}.{os.getpid()}.tmp.png")
    try:
        fig.savefig(tmp, format="png")
        os.replace(tmp, path_png)
    except OSError as e:
        tmp.unlink(missing_ok=True)
        raise DyngraspError(
            f"cannot write plot {path_png}: {e.strerror or e} (choose a writable path)"
        ) from None

"""Conveyor trajectories as pure functions of time, task sampling per the paper, task files."""

from dyngrasp.lazy import lazy_attributes
from dyngrasp.motions.layout import (
    BASE_KEEPOUT_RADIUS_M,
    PAD_SIZE_M,
    obstacle_regions,
    place_obstacles,
    slab_pose,
)
from dyngrasp.motions.paths import ConveyorMotion
from dyngrasp.motions.sampling import sample_task, sample_tasks
from dyngrasp.motions.scenarios import Scenario, get_scenario, scenario_names
from dyngrasp.motions.task import TASK_FIELDS, Obstacle, Task, read_tasks, write_tasks

__all__ = [
    "BASE_KEEPOUT_RADIUS_M",
    "PAD_SIZE_M",
    "TASK_FIELDS",
    "ConveyorMotion",
    "Obstacle",
    "Scenario",
    "Task",
    "get_scenario",
    "obstacle_regions",
    "place_obstacles",
    "plot_tasks",
    "read_tasks",
    "sample_task",
    "sample_tasks",
    "scenario_names",
    "slab_pose",
    "write_tasks",
]


#: The plot (matplotlib, about 1 s to import) only when asked for.
__getattr__ = lazy_attributes(__name__, {"plot_tasks": "dyngrasp.motions.plot"})

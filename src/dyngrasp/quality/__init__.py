"""Motion-aware grasp quality: the success probability of a grasp given the object's
speed and direction of motion (the paper's M(g, pg, v, theta), Sec. IV-C.3).

* :mod:`~dyngrasp.quality.features`: the one feature order (training and run time);
* :mod:`~dyngrasp.quality.collect`: floating-gripper attempts on a moving pad;
* :mod:`~dyngrasp.quality.train`: the 2 x 512 MLP in torch (the ``train`` extra);
* :mod:`~dyngrasp.quality.model`: numpy inference from the shipped weights;
* :mod:`~dyngrasp.quality.build`, :mod:`~dyngrasp.quality.bench`: the ``dyngrasp build
  motion-aware`` and ``dyngrasp bench motion-aware`` commands.

Importing this package loads neither PyBullet nor torch.
"""

from dyngrasp.quality.features import direction_in_object_frame, motion_features
from dyngrasp.quality.model import MotionAwareModel

__all__ = [
    "MotionAwareModel",
    "bench_motion_aware",
    "build_motion_aware",
    "direction_in_object_frame",
    "motion_features",
]


def __getattr__(name: str):
    """The build and bench entry points, imported on first use (they pull in PyBullet)."""
    if name == "build_motion_aware":
        from dyngrasp.quality.build import build_motion_aware

        return build_motion_aware
    if name == "bench_motion_aware":
        from dyngrasp.quality.bench import bench_motion_aware

        return bench_motion_aware
    raise AttributeError(f"module 'dyngrasp.quality' has no attribute {name!r}")

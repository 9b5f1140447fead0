"""Offscreen camera that records a trial to MP4 (PyBullet's TinyRenderer, no screen needed)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from dyngrasp.bullet import pybullet as p
from dyngrasp.errors import DyngraspError
from dyngrasp.files import atomic_write

FPS = 30
#: The trials' camera (the video's and PyBullet's window's): distance (m) from the point
#: it looks at, yaw and pitch (degrees).
CAMERA_DISTANCE_M, CAMERA_YAW_DEG, CAMERA_PITCH_DEG = 1.2, 50.0, -35.0


def camera_target(task) -> tuple[float, float, float]:
    """The point (m, world frame) the camera looks at: half way from the robot's base to
    the conveyor path's centre, 0.15 m up."""
    r = 0.5 * task.distance_m
    th = task.theta_rad
    return (r * np.cos(th), r * np.sin(th), 0.15)


class VideoRecorder:
    """Renders ``FPS`` frames per simulated second from a fixed camera and writes an MP4.

    The camera looks at ``target`` (m, world frame) from ``distance`` m at ``yaw_deg`` /
    ``pitch_deg``; frames are ``width`` x ``height`` pixels.
    """

    def __init__(
        self,
        path: str | Path,
        client: int,
        target: tuple[float, float, float] = (0.3, 0.0, 0.15),
        distance: float = CAMERA_DISTANCE_M,
        yaw_deg: float = CAMERA_YAW_DEG,
        pitch_deg: float = CAMERA_PITCH_DEG,
        width: int = 640,
        height: int = 480,
    ) -> None:
        import imageio.v2 as imageio

        self.path = Path(path)
        self.client = client
        self.width, self.height = width, height
        self.view = p.computeViewMatrixFromYawPitchRoll(
            list(target), distance, yaw_deg, pitch_deg, 0.0, 2
        )
        self.proj = p.computeProjectionMatrixFOV(50.0, width / height, 0.05, 10.0)
        self.tmp = self.path.with_name(f".{self.path.name}.tmp.mp4")
        try:
            self.writer = imageio.get_writer(
                str(self.tmp), fps=FPS, codec="libx264", quality=6, macro_block_size=8
            )
        except OSError as e:
            raise DyngraspError(f"cannot write video {self.path}: {e}") from None
        self.frames = 0
        self.last_t = -np.inf

    def maybe_capture(self, t: float) -> None:
        """Capture a frame if ``1/FPS`` s of simulated time passed since the last one."""
        if t - self.last_t < 1.0 / FPS - 1e-9:
            return
        self.last_t = t
        _, _, rgba, _, _ = p.getCameraImage(
            self.width,
            self.height,
            self.view,
            self.proj,
            renderer=p.ER_TINY_RENDERER,
            physicsClientId=self.client,
        )
        frame = np.asarray(rgba, dtype=np.uint8).reshape(self.height, self.width, 4)[..., :3]
        self.writer.append_data(frame)
        self.frames += 1

    def close(self) -> Path:
        """Finish the file (renamed into place only when complete; the temporary file
        removed if that fails)."""
        try:
            self.writer.close()
            self.tmp.replace(self.path)
        except BaseException:
            self.tmp.unlink(missing_ok=True)
            raise
        return self.path

    def abort(self) -> None:
        """Drop the video: close the writer and remove the temporary file (a trial that
        raised leaves no file behind)."""
        try:
            self.writer.close()
        finally:
            self.tmp.unlink(missing_ok=True)


def mp4_to_gif(mp4: str | Path, gif: str | Path, every: int = 3, size: int = 2) -> Path:
    """A small looping GIF from an MP4: every ``every``-th frame, downscaled by ``size``."""
    import imageio.v2 as imageio

    frames = [
        f[::size, ::size] for i, f in enumerate(imageio.get_reader(str(mp4))) if i % every == 0
    ]
    gif = Path(gif)
    atomic_write(
        gif, lambda tmp: imageio.mimsave(str(tmp), frames, duration=every / FPS, loop=0), ".gif"
    )
    return gif

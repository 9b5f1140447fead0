"""PyBullet's own window on a trial (``dyngrasp run --gui``, ``demo --gui``): the world
drawn by PyBullet, paced to real time where the machine keeps up (PyBullet serves every
API call through its window's render loop, so a window drawn in software, as under Xvfb,
runs slower), with the overlays of :mod:`dyngrasp.sim.overlays`
drawn as debug lines after every controller cycle.

PyBullet's window needs a display (an X server on Linux). :func:`display_problem` says
why none is there before PyBullet is asked, since PyBullet without one aborts the
process; :func:`connect_gui` turns that into a one-line error.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import sys
import time

import numpy as np

from dyngrasp.bullet import pybullet as p
from dyngrasp.bullet import quiet_stdout
from dyngrasp.errors import DyngraspError
from dyngrasp.sim.overlays import OVERLAYS, chosen_segments, grasp_segments, path_segments
from dyngrasp.sim.recording import trajectory_samples
from dyngrasp.sim.video import CAMERA_DISTANCE_M, CAMERA_PITCH_DEG, CAMERA_YAW_DEG, camera_target

#: Wall seconds the loop may run behind real time before it stops trying to catch up.
MAX_LAG_S = 0.25
#: Debug line width (pixels).
LINE_PX = 2.0

NO_DISPLAY_FIX = (
    "run it on a machine with a display, under a virtual one (xvfb-run dyngrasp ...), or "
    "record the trial (--record FILE) and watch it with `dyngrasp view FILE`"
)


def display_problem() -> str | None:
    """Why PyBullet's window cannot open here (one sentence), or None where it can: on
    Linux, an X display must be named (``DISPLAY``) and accept a connection."""
    if not sys.platform.startswith("linux"):
        return None
    name = os.environ.get("DISPLAY", "")
    if not name:
        return "no display: DISPLAY is not set, so PyBullet's window cannot open"
    lib = ctypes.util.find_library("X11")
    if lib is None:
        return None  # cannot ask: let PyBullet try
    x11 = ctypes.CDLL(lib)
    x11.XOpenDisplay.restype = ctypes.c_void_p
    x11.XOpenDisplay.argtypes = [ctypes.c_char_p]
    handle = x11.XOpenDisplay(name.encode())
    if not handle:
        return f"no display: the X display {name} (DISPLAY) does not accept a connection"
    x11.XCloseDisplay.argtypes = [ctypes.c_void_p]
    x11.XCloseDisplay(handle)
    return None


def connect_gui() -> int:
    """A PyBullet client with its window open (DyngraspError where no display exists or
    the window does not open)."""
    problem = display_problem()
    if problem is not None:
        raise DyngraspError(f"--gui: {problem}: {NO_DISPLAY_FIX}")
    with quiet_stdout():
        client = p.connect(p.GUI, options="--width=960 --height=600")
    if client < 0:
        raise DyngraspError(f"--gui: PyBullet's window did not open: {NO_DISPLAY_FIX}")
    for flag in (p.COV_ENABLE_GUI, p.COV_ENABLE_SHADOWS):
        p.configureDebugVisualizer(flag, 0, physicsClientId=client)
    return client


class LiveView:
    """Paces the trial to real time and draws each cycle's overlays in PyBullet's window
    (a :class:`~dyngrasp.pipeline.trial.TrialObserver`; the world must be built with
    ``gui=True``)."""

    def __init__(self) -> None:
        self._items: dict[str, list[int]] = {}
        self._wall0 = 0.0
        self._sim0 = 0.0

    def start(self, world, controller) -> None:
        self.world = world
        self.robot = world.robot
        p.resetDebugVisualizerCamera(
            CAMERA_DISTANCE_M,
            CAMERA_YAW_DEG,
            CAMERA_PITCH_DEG,
            list(camera_target(world.task)),
            physicsClientId=world.client,
        )
        conveyor = path_segments(world.motion.position(np.linspace(0, world.motion.duration, 60)))
        self._draw("conveyor", conveyor, np.tile((0.5, 0.5, 0.5), (len(conveyor), 1)))
        self._wall0, self._sim0 = time.perf_counter(), world.t

    def observe(self, t, pose) -> None:
        pass

    def cycle(self, cmd) -> None:
        tr = cmd.trace
        if tr is None:
            return
        pred = path_segments(tr.predicted_path[:, :3])
        self._draw("predicted", pred, np.tile(OVERLAYS["predicted"].rgb, (len(pred), 1)))
        if tr.ranked_tcp is not None and len(tr.ranked_tcp):
            names = sorted(tr.scores)
            scores = tr.scores[names[0]] if names else np.full(len(tr.ranked_tcp), np.nan)
            self._draw("grasps", *grasp_segments(tr.ranked_tcp, scores))
        if tr.grasp is not None and tr.pregrasp is not None:
            self._draw("chosen", *chosen_segments(tr.grasp, tr.pregrasp))
        if cmd.trajectory is not None:
            _, _, tcp = trajectory_samples(cmd.trajectory, self.robot)
            planned = path_segments(tcp)
            self._draw("planned", planned, np.tile(OVERLAYS["planned"].rgb, (len(planned), 1)))

    def after_step(self, world) -> None:
        """Sleep until the wall clock catches up with the simulated time; a loop running
        behind by more than :data:`MAX_LAG_S` moves its reference instead of rushing."""
        ahead = (world.t - self._sim0) - (time.perf_counter() - self._wall0)
        if ahead > 0:
            time.sleep(ahead)
        elif ahead < -MAX_LAG_S:
            self._wall0 -= -ahead - MAX_LAG_S

    def _draw(self, name: str, segments: np.ndarray, colours: np.ndarray) -> None:
        """Replace overlay ``name``'s debug lines by ``segments`` (S, 2, 3) coloured
        ``colours`` (S, 3)."""
        c = self.world.client
        old = self._items.get(name, [])
        new = []
        for k, (seg, rgb) in enumerate(zip(segments, colours, strict=True)):
            kw = {"replaceItemUniqueId": old[k]} if k < len(old) else {}
            new.append(
                p.addUserDebugLine(
                    seg[0].tolist(),
                    seg[1].tolist(),
                    [float(x) for x in rgb],
                    lineWidth=LINE_PX,
                    physicsClientId=c,
                    **kw,
                )
            )
        for item in old[len(new) :]:
            p.removeUserDebugItem(item, physicsClientId=c)
        self._items[name] = new

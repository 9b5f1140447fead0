"""The browser viewer of a trial recording (``dyngrasp view FILE``).

It serves, with viser, a page that shows the recorded scene in 3D (the arm's links and
fingers, the object, the pad, the obstacles and the slab, posed frame by frame; the
conveyor's path; a floor grid), a timeline (play / pause, a time slider to scrub, the
playback speed, a jump to the previous or next controller cycle), a toggle per overlay
of :data:`dyngrasp.sim.overlays.OVERLAYS` (the ranked grasps coloured by the score
chosen in the panel), and the current cycle's status and numbers in the side panel.

viser renders in the browser (three.js, WebGL) and streams the scene over a WebSocket
from this process, so the page works over an SSH tunnel from a machine with no display;
it listens on 127.0.0.1 unless told otherwise.
"""

from __future__ import annotations

import contextlib
import errno
import io
import socket
import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from dyngrasp.errors import DyngraspError
from dyngrasp.sim.overlays import (
    OVERLAYS,
    chosen_segments,
    grasp_segments,
    path_segments,
)
from dyngrasp.sim.recording import Recording

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8080
#: The playback speeds offered (simulated seconds per wall second).
SPEEDS = ("0.1", "0.25", "0.5", "1", "2", "4")
DEFAULT_SPEED = "1"
#: Wall seconds between two playback updates.
TICK_S = 1.0 / 30.0
#: Line thickness of the overlays (screen pixels).
LINE_PX = 3.0
#: Colour of the conveyor's path and radius (m) of the observation and prediction marks.
CONVEYOR_RGB = (0.55, 0.55, 0.55)
OBSERVED_RGB = (0.1, 0.1, 0.1)
MARK_RADIUS_M = 0.012
#: The camera's first position relative to the point it looks at (m, world frame): half
#: way between the robot's base and the conveyor path's centre, 0.15 m up.
CAMERA_OFFSET_M = np.array([0.8, -1.0, 0.6])
#: The timeline's cycle buttons: label -> direction.
CYCLE_JUMPS = {"previous": -1, "next": +1}
#: The score choice that colours the ranked grasps by their rank instead.
BY_RANK = "rank"


def check_port(host: str, port: int) -> None:
    """DyngraspError unless ``port`` on ``host`` can be listened on now (viser itself
    would quietly take the next free port)."""
    try:
        with socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET) as s:
            # as the server will: a port left in TIME_WAIT is free, a listening one is not
            s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            s.bind((host, port))
    except OSError as e:
        if e.errno == errno.EADDRINUSE:
            raise DyngraspError(
                f"port {port} on {host} is in use: give another with --port (or stop what "
                "listens there)"
            ) from None
        raise DyngraspError(
            f"cannot listen on {host}:{port}: {e.strerror or e} (give another --host or --port)"
        ) from None


def _wxyz(quat_xyzw: np.ndarray) -> np.ndarray:
    x, y, z, w = np.asarray(quat_xyzw, float)
    return np.array([w, x, y, z])


def _rgb255(rgb) -> tuple[int, int, int]:
    return tuple(int(round(255 * float(c))) for c in rgb[:3])


class TrialViewer:
    """The page of one recording on a running viser ``server`` (``viser.ViserServer``)."""

    def __init__(self, rec: Recording, server: Any, t: float = 0.0) -> None:
        """Show ``rec`` on ``server``, opening at simulated time ``t`` (s)."""
        self.rec = rec
        self.server = server
        self.t = 0.0
        self.playing = False
        self._cycle: int | None = -1
        self._lock = threading.Lock()
        self._overlay_handles: dict[str, Any] = {}
        self._build_scene()
        self._build_panel()
        self.show(t)
        self.slider.value = min(self.t, float(self.slider.max))

    # ---------------------------------------------------------------- the scene
    def _build_scene(self) -> None:
        rec, scene = self.rec, self.server.scene
        scene.set_up_direction("+z")
        scene.add_grid("/floor", width=3.0, height=3.0, cell_size=0.1, plane="xy")
        self.links = [
            scene.add_frame(f"/links/{k}", show_axes=False) for k in range(len(rec.header["links"]))
        ]
        for m, shape in enumerate(rec.header["shapes"]):
            verts, faces = rec.shape(m)
            alpha = float(shape["rgba"][3])
            scene.add_mesh_simple(
                f"/links/{shape['link']}/shape{m}",
                np.asarray(verts, np.float32),
                np.asarray(faces, np.uint32),
                color=_rgb255(shape["rgba"]),
                opacity=None if alpha >= 1 else alpha,
            )
        conveyor = path_segments(rec["conveyor_path"])
        if len(conveyor):
            scene.add_line_segments(
                "/conveyor", conveyor, CONVEYOR_RGB, thickness=2.0, thickness_units="screen"
            )
        path = np.asarray(rec["conveyor_path"], float)
        centre = 0.5 * path.mean(axis=0) if len(path) else np.zeros(3)
        self.server.initial_camera.look_at = (float(centre[0]), float(centre[1]), 0.15)
        self.server.initial_camera.position = tuple(
            float(v) for v in np.array([centre[0], centre[1], 0.15]) + CAMERA_OFFSET_M
        )

    # ---------------------------------------------------------------- the panel
    def _build_panel(self) -> None:
        gui, h = self.server.gui, self.rec.header
        task, result = h["task"], h["result"] or {}
        outcome = (
            "success"
            if result.get("success")
            else f"failed: {result.get('failure_reason') or 'unknown'}"
        )
        gui.add_markdown(
            f"**{task.get('robot', h['robot'])}**, {task.get('object', '?')} on "
            f"{task.get('scenario', '?')}, method {h['method']}  \n"
            f"{outcome}; grasp time {_num(result.get('grasp_time_s'))} s; "
            f"{self.rec.num_cycles} cycles"
        )
        with gui.add_folder("Timeline"):
            self.play_button = gui.add_button("Play")
            self.play_button.on_click(lambda _: self.set_playing(not self.playing))
            step = 1.0 / float(h["rate_hz"])
            self.slider = gui.add_slider("time (s)", 0.0, max(self.rec.duration_s, step), step, 0.0)
            self.slider.on_update(lambda _: self._scrubbed())
            self.speed = gui.add_dropdown("speed", SPEEDS, initial_value=DEFAULT_SPEED)
            jump = gui.add_button_group("cycle", tuple(CYCLE_JUMPS))
            jump.on_click(lambda e: self.jump_cycle(CYCLE_JUMPS[e.target.value]))
        with gui.add_folder("Cycle"):
            self.panel = gui.add_markdown("")
        with gui.add_folder("Overlays"):
            self.toggles = {}
            for name, o in OVERLAYS.items():
                box = gui.add_checkbox(o.label, initial_value=True)
                box.on_update(lambda _: self._redraw())
                self.toggles[name] = box
            self.observed_box = gui.add_checkbox("observed / estimated pose", True)
            self.observed_box.on_update(lambda _: self._redraw())
            choices = (*h["score_names"], BY_RANK)
            self.score_choice = gui.add_dropdown("grasp colour", choices)
            self.score_choice.on_update(lambda _: self._redraw())

    # ---------------------------------------------------------------- showing a time
    def show(self, t: float) -> None:
        """Pose the scene at time ``t`` (s) and draw the cycle in force then."""
        with self._lock:
            self.t = float(np.clip(t, 0.0, self.rec.duration_s))
            frame = self.rec.frame_at(self.t)
            poses = self.rec["frame_poses"][frame]
            with self.server.atomic():
                for handle, pose in zip(self.links, poses, strict=True):
                    handle.position = np.asarray(pose[:3], float)
                    handle.wxyz = _wxyz(pose[3:])
            cycle = self.rec.cycle_at(self.t)
            if cycle != self._cycle:
                self._cycle = cycle
                self._draw_cycle(cycle)

    def _scrubbed(self) -> None:
        if abs(float(self.slider.value) - self.t) > 1e-9:
            self.show(float(self.slider.value))

    def _redraw(self) -> None:
        with self._lock:
            self._draw_cycle(self._cycle)

    def jump_cycle(self, direction: int) -> None:
        """Go to the previous (-1) or next (+1) cycle's time."""
        ts = self.rec["cycle_t"]
        if not len(ts):
            return
        if direction > 0:
            later = ts[ts > self.t + 1e-9]
            target = float(later[0]) if len(later) else self.t
        else:
            earlier = ts[ts < self.t - 1e-9]
            target = float(earlier[-1]) if len(earlier) else 0.0
        self.set_playing(False)
        self.slider.value = min(target, float(self.slider.max))
        self.show(target)

    def set_playing(self, on: bool) -> None:
        """Start or stop the playback (from the start again when at the end)."""
        if on and self.t >= self.rec.duration_s - 1e-9:
            self.show(0.0)
            self.slider.value = 0.0
        self.playing = on
        self.play_button.label = "Pause" if on else "Play"

    def tick(self, dt_s: float) -> None:
        """Advance the playback by ``dt_s`` wall seconds at the chosen speed."""
        if not self.playing:
            return
        t = min(self.t + dt_s * float(self.speed.value), self.rec.duration_s)
        self.show(t)
        self.slider.value = min(t, float(self.slider.max))
        if t >= self.rec.duration_s:
            self.set_playing(False)

    # ---------------------------------------------------------------- the overlays
    def _set_lines(self, name: str, segments: np.ndarray, colours) -> None:
        old = self._overlay_handles.pop(name, None)
        if old is not None:
            old.remove()
        if len(segments) == 0:
            return
        colours = np.asarray(colours, float)
        if colours.ndim == 2:  # per segment: the same at both ends
            colours = np.repeat(colours[:, None, :], 2, axis=1)
        self._overlay_handles[name] = self.server.scene.add_line_segments(
            f"/overlays/{name}",
            np.asarray(segments, np.float32),
            colours,
            thickness=LINE_PX,
            thickness_units="screen",
        )

    def _set_mark(self, name: str, position, rgb, show: bool) -> None:
        old = self._overlay_handles.pop(name, None)
        if old is not None:
            old.remove()
        position = np.asarray(position, float)
        if show and np.all(np.isfinite(position)):
            self._overlay_handles[name] = self.server.scene.add_icosphere(
                f"/overlays/{name}", MARK_RADIUS_M, _rgb255(rgb), position=position
            )

    def _draw_cycle(self, c: int | None) -> None:
        rec, on = self.rec, {k: b.value for k, b in self.toggles.items()}
        none = np.zeros((0, 2, 3))
        if c is None:
            for name in (*OVERLAYS, "observed", "estimate", "aim"):
                self._set_lines(name, none, ())
                self._set_mark(name, (np.nan,) * 3, (0, 0, 0), False)
            self.panel.content = "no controller cycle yet (waiting for observations)"
            return
        with self.server.atomic():
            pred = path_segments(rec["cycle_path"][c][:, :3])
            self._set_lines(
                "predicted", pred if on["predicted"] else none, OVERLAYS["predicted"].rgb
            )
            self._set_mark(
                "aim", rec["cycle_predicted"][c][:3], OVERLAYS["predicted"].rgb, on["predicted"]
            )
            rows = rec.ranked(c)
            choice = self.score_choice.value
            names = rec.header["score_names"]
            if choice in names:
                scores = rec["ranked_scores"][rows][:, names.index(choice)]
            else:
                scores = np.full(rows.stop - rows.start, np.nan)
            segs, colours = grasp_segments(rec["ranked_tcp"][rows], scores)
            self._set_lines("grasps", segs if on["grasps"] else none, colours)
            segs, colours = chosen_segments(rec["cycle_grasp"][c], rec["cycle_pregrasp"][c])
            self._set_lines("chosen", segs if on["chosen"] else none, colours)
            traj = path_segments(rec["traj_tcp"][rec.trajectory(c)])
            self._set_lines("planned", traj if on["planned"] else none, OVERLAYS["planned"].rgb)
            show_obs = bool(self.observed_box.value)
            self._set_mark("observed", rec["cycle_observed"][c][:3], OBSERVED_RGB, show_obs)
            self._set_mark("estimate", rec["cycle_estimate"][c][:3], (0.9, 0.9, 0.9), show_obs)
        self.panel.content = cycle_text(rec, c)

    # ---------------------------------------------------------------- running
    def run(self, stop: threading.Event) -> None:
        """Play back until ``stop`` is set."""
        last = time.perf_counter()
        while not stop.wait(TICK_S):
            now = time.perf_counter()
            self.tick(now - last)
            last = now


def _num(v: float | None, digits: int = 3) -> str:
    """``v`` with ``digits`` decimals; "-" for None or NaN."""
    return "-" if v is None or not np.isfinite(v) else f"{float(v):.{digits}f}"


def cycle_text(rec: Recording, c: int) -> str:
    """The side panel's markdown for cycle ``c``: its status and numbers."""
    a, h = rec.arrays, rec.header
    rows = rec.ranked(c)
    chosen = int(a["cycle_chosen"][c])
    d_m, ang = a["cycle_cangrasp"][c]
    parts = ", ".join(
        f"{k} {_num(v, 1)}" for k, v in zip(h["cycle_parts"], a["cycle_parts_ms"][c], strict=True)
    )
    lines = [
        f"**cycle {c + 1} of {rec.num_cycles}** at t = {_num(a['cycle_t'][c])} s",
        f"status: **{rec.status(c)}**",
        f"CANGRASP: {'yes' if a['cycle_can_grasp'][c] else 'no'} "
        f"(TCP {_num(1e3 * d_m, 1)} mm, {_num(ang, 1)} deg from its frame)",
        f"charged: {_num(a['cycle_compute_s'][c])} s; wall: {_num(a['cycle_ms'][c], 1)} ms",
        f"parts (ms): {parts}",
        f"observed at {_num(a['cycle_observed_t'][c])} s; "
        f"predicted for {_num(a['cycle_predicted_t'][c])} s",
        f"ranked grasps: {rows.stop - rows.start}; chosen: {chosen if chosen >= 0 else 'none'}",
    ]
    if chosen >= 0 and rows.stop > rows.start:
        where = np.flatnonzero(a["ranked_index"][rows] == chosen)
        if len(where):
            k = rows.start + int(where[0])
            scores = ", ".join(
                f"{n} {_num(s)}"
                for n, s in zip(h["score_names"], a["ranked_scores"][k], strict=True)
            )
            lines.append(
                f"chosen is ranked {int(where[0]) + 1}" + (f" ({scores})" if scores else "")
            )
    if np.isfinite(a["cycle_close_at"][c]):
        lines.append(
            f"final approach: close at {_num(a['cycle_close_at'][c])} s, hold until "
            f"{_num(a['cycle_done_at'][c])} s"
        )
    return "  \n".join(lines)


def serve(
    rec: Recording,
    host: str = DEFAULT_HOST,
    port: int = DEFAULT_PORT,
    ready: Callable[[str], None] | None = None,
    stop: threading.Event | None = None,
    t: float = 0.0,
) -> None:
    """Serve ``rec`` on ``host``:``port``, opening at simulated time ``t`` (s), until
    interrupted (or ``stop`` is set); ``ready`` is called with the page's URL once it is
    up. DyngraspError if the port is taken."""
    check_port(host, port)
    import viser

    with contextlib.redirect_stdout(io.StringIO()):  # viser's banner: stdout is ours
        server = viser.ViserServer(host=host, port=port, label="dyngrasp", verbose=False)
    stop = stop or threading.Event()
    try:
        if server.get_port() != port:
            raise DyngraspError(
                f"port {port} on {host} is in use: give another with --port (or stop what "
                "listens there)"
            )
        viewer = TrialViewer(rec, server, t)
        shown = f"[{host}]" if ":" in host else host
        if ready is not None:
            ready(f"http://{shown}:{port}/")
        try:
            viewer.run(stop)
        except KeyboardInterrupt:
            pass
    finally:
        with contextlib.redirect_stdout(io.StringIO()):
            server.stop()

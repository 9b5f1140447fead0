"""A trial's recording: what :class:`TrialRecorder` captures while a trial runs, and the
file it is written to (:func:`save_recording`, :func:`load_recording`).

The file is a compressed NumPy archive (``np.savez_compressed``) of plain arrays, read
with ``allow_pickle=False``: never a pickle. Its member ``header`` is UTF-8 JSON naming
the format (:data:`FORMAT`) and its version (:data:`VERSION`), the task, method, options
and result row, the scene's bodies and shapes, and the names behind the arrays' codes;
:data:`ARRAYS` lists every other member with its shape, unit and frame. Poses are in the
world (robot base) frame, ``[x, y, z, qx, qy, qz, qw]`` (m, xyzw quaternion); times are
seconds of simulated time since the trial's start.

What is recorded:

* the scene, once: every visual shape of the arm's links and fingers, the pad, the
  target, the obstacles and the slab, as a triangle mesh in the frame of the link it
  belongs to, with its colour; and the conveyor's path;
* every :data:`RECORD_RATE_HZ` s of simulated time, the pose of every link frame that
  carries a shape, and the arm's and fingers' joints;
* every pose observation the controller received;
* per computing controller cycle (:class:`~dyngrasp.pipeline.controller.CycleTrace`):
  its status, charged and wall time (by part), CANGRASP, the estimated, observed and
  predicted object poses and the predicted path, the ranked ("filtered") grasps as TCP
  poses with their scores, the chosen grasp and pre-grasp, and the new trajectory (joint
  positions and TCP positions every :data:`TRAJECTORY_DT_S`); for the cycle that starts
  the final approach, when the hand closes and when the hold ends.

Recording reads the simulator and the commands; it changes neither, so a recorded trial
has the result of the same trial unrecorded.
"""

from __future__ import annotations

import json
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from dyngrasp.bullet import pybullet as p
from dyngrasp.errors import DyngraspError
from dyngrasp.files import atomic_write
from dyngrasp.geometry import Pose, make_transform, matrix_to_quat, quat_to_matrix

#: The format's name in every recording's header.
FORMAT = "dyngrasp-trial-recording"
#: The version this code writes and the newest it reads.
VERSION = 1
#: Body poses are sampled this often (Hz of simulated time).
RECORD_RATE_HZ = 30.0
#: A cycle's trajectory is kept every this many seconds (and its last sample).
TRAJECTORY_DT_S = 0.05
#: The file name suffix the command line suggests (any name is accepted).
SUFFIX = ".dgrec.npz"
#: The first bytes of every recording (a zip archive's, as NumPy writes it).
ZIP_MAGIC = b"PK\x03\x04"
#: Segments of a cylinder's or sphere's triangulation.
ROUND_SECTIONS = 20

#: Every array member beside ``header``: (what it is, dtype). N: frames; L: link frames;
#: D: arm joints; G: finger joints; M: shapes; O: observations; C: cycles; R: ranked
#: grasps over all cycles; S: score names; H: predicted-path horizons; K: trajectory
#: samples over all cycles; P: cycle parts.
ARRAYS: dict[str, tuple[str, str]] = {
    "shape_vertex_start": ("(M+1,) shape m's vertices are rows [start[m], start[m+1])", "i8"),
    "shape_face_start": ("(M+1,) shape m's faces are rows [start[m], start[m+1])", "i8"),
    "shape_vertices": ("(V, 3) m, vertices in the frame of the shape's link", "f4"),
    "shape_faces": ("(F, 3) vertex indices within the shape's own vertices", "i4"),
    "conveyor_path": ("(Q, 3) m, the pad's path over the trial's duration", "f4"),
    "frame_t": ("(N,) s, the times of the frames", "f8"),
    "frame_poses": ("(N, L, 7) the link frames' poses", "f4"),
    "frame_q": ("(N, D) rad, the arm's joints", "f4"),
    "frame_fingers": ("(N, G) m or rad, the finger joints", "f4"),
    "obs_t": ("(O,) s, the capture time of each observation the controller received", "f8"),
    "obs_pose": ("(O, 7) the observed object pose (NaN: the object was not detected)", "f4"),
    "cycle_t": ("(C,) s, each computing cycle's time", "f8"),
    "cycle_status": ("(C,) index into header statuses", "i1"),
    "cycle_compute_s": ("(C,) s of simulated time charged to the cycle", "f4"),
    "cycle_ms": ("(C,) ms, the cycle's wall time", "f4"),
    "cycle_parts_ms": ("(C, P) ms, the wall time of each of header cycle_parts", "f4"),
    "cycle_can_grasp": ("(C,) CANGRASP held", "?"),
    "cycle_cangrasp": ("(C, 2) m and degrees from the TCP to the CANGRASP frame (NaN)", "f4"),
    "cycle_observed": ("(C, 7) the latest observed pose before the cycle (NaN: none)", "f4"),
    "cycle_observed_t": ("(C,) s, that observation's capture time (NaN: none)", "f8"),
    "cycle_estimate": ("(C, 7) the predictor's pose at its latest observation", "f4"),
    "cycle_predicted": ("(C, 7) the pose the tracking aimed at (NaN: no tracking)", "f4"),
    "cycle_predicted_t": ("(C,) s, the time that pose is predicted for (NaN)", "f8"),
    "cycle_path": ("(C, H, 7) the predicted poses at cycle_t + header path_horizons_s", "f4"),
    "cycle_chosen": ("(C,) the chosen grasp's index in the grasp set (-1: none)", "i4"),
    "cycle_grasp": ("(C, 4, 4) the chosen grasp's TCP pose (NaN: none)", "f4"),
    "cycle_pregrasp": ("(C, 4, 4) the chosen pre-grasp's TCP pose (NaN: none)", "f4"),
    "cycle_q_pre": ("(C, D) rad, the pre-grasp's IK (NaN: none)", "f4"),
    "cycle_close_at": ("(C,) s, when the hand closes (NaN: not a final approach)", "f8"),
    "cycle_done_at": ("(C,) s, when the hold ends (NaN: not a final approach)", "f8"),
    "ranked_start": ("(C+1,) cycle c's ranked grasps are rows [start[c], start[c+1])", "i8"),
    "ranked_index": ("(R,) each ranked grasp's index in the grasp set, best first", "i4"),
    "ranked_tcp": ("(R, 7) each ranked grasp's TCP pose at the predicted pose", "f4"),
    "ranked_scores": ("(R, S) its score under each of header score_names (NaN: none)", "f4"),
    "traj_start": ("(C+1,) cycle c's trajectory samples are rows [start[c], start[c+1])", "i8"),
    "traj_t": ("(K,) s, the trajectory's sample times", "f8"),
    "traj_q": ("(K, D) rad, its joint positions", "f4"),
    "traj_tcp": ("(K, 3) m, its TCP positions", "f4"),
}

#: The header's keys.
HEADER_KEYS = (
    "format",
    "version",
    "dyngrasp",
    "task",
    "method",
    "options",
    "result",
    "robot",
    "rate_hz",
    "links",
    "shapes",
    "arm_joints",
    "finger_joints",
    "statuses",
    "cycle_parts",
    "score_names",
    "path_horizons_s",
)


@dataclass(frozen=True)
class Recording:
    """A loaded (or just captured) recording: its ``header`` (JSON object, keys
    :data:`HEADER_KEYS`) and its ``arrays`` (:data:`ARRAYS`)."""

    header: dict[str, Any]
    arrays: dict[str, np.ndarray]

    def __getitem__(self, name: str) -> np.ndarray:
        return self.arrays[name]

    @property
    def num_frames(self) -> int:
        return len(self.arrays["frame_t"])

    @property
    def num_cycles(self) -> int:
        return len(self.arrays["cycle_t"])

    @property
    def duration_s(self) -> float:
        """The simulated time (s) the frames span."""
        t = self.arrays["frame_t"]
        return float(t[-1]) if len(t) else 0.0

    def frame_at(self, t: float) -> int:
        """The index of the latest frame at or before ``t`` (s)."""
        return max(0, int(np.searchsorted(self.arrays["frame_t"], t, side="right")) - 1)

    def cycle_at(self, t: float) -> int | None:
        """The index of the latest cycle at or before ``t`` (s), None before the first."""
        k = int(np.searchsorted(self.arrays["cycle_t"], t, side="right")) - 1
        return k if k >= 0 else None

    def ranked(self, c: int) -> slice:
        """The rows of cycle ``c``'s ranked grasps (``ranked_*`` arrays)."""
        s = self.arrays["ranked_start"]
        return slice(int(s[c]), int(s[c + 1]))

    def trajectory(self, c: int) -> slice:
        """The rows of cycle ``c``'s trajectory samples (``traj_*`` arrays); empty when
        the cycle kept the trajectory it had."""
        s = self.arrays["traj_start"]
        return slice(int(s[c]), int(s[c + 1]))

    def shape(self, m: int) -> tuple[np.ndarray, np.ndarray]:
        """Shape ``m``'s vertices (V, 3) (m, its link's frame) and faces (F, 3)."""
        vs, fs = self.arrays["shape_vertex_start"], self.arrays["shape_face_start"]
        return (
            self.arrays["shape_vertices"][vs[m] : vs[m + 1]],
            self.arrays["shape_faces"][fs[m] : fs[m + 1]],
        )

    def status(self, c: int) -> str:
        """Cycle ``c``'s status (a :class:`~dyngrasp.pipeline.controller.Status` value)."""
        return self.header["statuses"][int(self.arrays["cycle_status"][c])]


# ---------------------------------------------------------------------------- capture
def _nan(shape: tuple[int, ...] | int) -> np.ndarray:
    return np.full(shape, np.nan)


def _pose_rows(m: np.ndarray) -> np.ndarray:
    """Pose rows (..., 7) from transforms (..., 4, 4)."""
    return np.concatenate([m[..., :3, 3], matrix_to_quat(m)], axis=-1)


def _pose_matrix(pos, quat) -> np.ndarray:
    return make_transform(quat_to_matrix(np.asarray(quat, float)), np.asarray(pos, float))


class TrialRecorder:
    """Captures one trial (see the module's docstring); :meth:`recording` hands it over.

    The trial loop calls :meth:`start` once the world and controller exist,
    :meth:`observe` for every observation delivered, :meth:`cycle` for every command, and
    :meth:`after_step` after every physics step."""

    def __init__(self, rate_hz: float = RECORD_RATE_HZ) -> None:
        self.rate_hz = rate_hz
        self._next_t = 0.0
        self._frames: dict[str, list] = {"t": [], "poses": [], "q": [], "fingers": []}
        self._obs: list[tuple[float, np.ndarray]] = []
        self._last_obs: tuple[float, np.ndarray] | None = None
        self._cycles: list[dict[str, Any]] = []
        #: Whether :meth:`start` read the scene (a trial that failed before has nothing).
        self.started = False

    # ---------------------------------------------------------------- scene
    def start(self, world, controller) -> None:
        """Read the scene's shapes from ``world`` (a :class:`~dyngrasp.sim.world.World`)
        and take the first frame (``controller`` is not read: each cycle's command
        carries what is recorded of it)."""
        from dyngrasp.pipeline.controller import CYCLE_PARTS, TRACE_PATH_S, Status

        c = world.client
        bodies = [("arm", world.arm), ("pad", world.pad), ("target", world.target)]
        bodies += [(f"obstacle{k}", b) for k, b in enumerate(world.obstacles)]
        if world.slab is not None:
            bodies.append(("slab", world.slab))
        links: list[dict[str, Any]] = []
        shapes: list[dict[str, Any]] = []
        verts: list[np.ndarray] = []
        faces: list[np.ndarray] = []
        self._link_ids: list[tuple[int, int]] = []
        for name, body in bodies:
            for v in p.getVisualShapeData(body, physicsClientId=c):
                link = int(v[1])
                key = (body, link)
                if key not in self._link_ids:
                    self._link_ids.append(key)
                    links.append({"body": name, "link": link, "name": _link_name(body, link, c)})
                mesh = _shape_mesh(int(v[2]), v[3], v[4].decode(errors="replace"))
                if mesh is None:
                    continue
                local = _pose_matrix(v[5], v[6])
                vv = mesh[0] @ local[:3, :3].T + local[:3, 3]
                verts.append(vv.astype(np.float32))
                faces.append(mesh[1].astype(np.int32))
                shapes.append(
                    {
                        "link": self._link_ids.index(key),
                        "body": name,
                        "rgba": [round(float(x), 4) for x in v[7]],
                    }
                )
        self._by_body: dict[int, list[int]] = {}
        for k, (body, _) in enumerate(self._link_ids):
            self._by_body.setdefault(body, []).append(k)
        self._base_offsets = {
            body: _inertial_inverse(body, c) for body, link in self._link_ids if link == -1
        }
        robot = world.robot
        motion = world.motion
        ts = np.linspace(0.0, motion.duration, 200)
        self._scene = {
            "shape_vertex_start": np.cumsum([0] + [len(v) for v in verts]).astype(np.int64),
            "shape_face_start": np.cumsum([0] + [len(f) for f in faces]).astype(np.int64),
            "shape_vertices": np.concatenate(verts) if verts else np.zeros((0, 3), np.float32),
            "shape_faces": np.concatenate(faces) if faces else np.zeros((0, 3), np.int32),
            "conveyor_path": np.asarray(motion.position(ts), np.float32).reshape(-1, 3),
        }
        self._header = {
            "format": FORMAT,
            "version": VERSION,
            "robot": robot.name,
            "rate_hz": self.rate_hz,
            "links": links,
            "shapes": shapes,
            "arm_joints": list(robot.arm_joints),
            "finger_joints": list(robot.gripper_joints),
            "statuses": [s.value for s in Status],
            "cycle_parts": list(CYCLE_PARTS),
            "path_horizons_s": [round(float(h), 6) for h in TRACE_PATH_S],
        }
        self._robot = robot
        self._capture(world)
        self.started = True

    # ---------------------------------------------------------------- per step
    def after_step(self, world) -> None:
        """Take a frame if ``1 / rate_hz`` s passed since the last one."""
        if world.t >= self._next_t - 1e-9:
            self._capture(world)

    def _capture(self, world) -> None:
        c = world.client
        poses = np.empty((len(self._link_ids), 7))
        for body, rows in self._by_body.items():
            links = [self._link_ids[k][1] for k in rows]
            moving = [j for j in links if j >= 0]
            states = iter(
                p.getLinkStates(body, moving, computeForwardKinematics=True, physicsClientId=c)
                if moving
                else ()
            )
            for k, j in zip(rows, links, strict=True):
                if j >= 0:
                    s = next(states)
                    poses[k, :3], poses[k, 3:] = s[4], s[5]
                else:
                    pos, quat = p.getBasePositionAndOrientation(body, physicsClientId=c)
                    poses[k] = _pose_rows(_pose_matrix(pos, quat) @ self._base_offsets[body])
        q, _ = world.arm_state()
        fingers, _ = world.gripper_state()
        f = self._frames
        f["t"].append(world.t)
        f["poses"].append(poses)
        f["q"].append(q)
        f["fingers"].append(fingers)
        self._next_t = world.t + 1.0 / self.rate_hz

    # ---------------------------------------------------------------- controller
    def observe(self, t: float, pose: Pose | None) -> None:
        """An observation (capture time ``t``, s) the controller received."""
        row = _nan(7) if pose is None else np.array(pose.to_list(), float)
        self._obs.append((t, row))
        if pose is not None:
            self._last_obs = (t, row)

    def cycle(self, cmd) -> None:
        """A controller :class:`~dyngrasp.pipeline.controller.Command`; recorded when its
        cycle computed (it has a trace)."""
        tr = cmd.trace
        if tr is None:
            return
        if cmd.trajectory is not None:
            traj_t, traj_q, traj_tcp = trajectory_samples(cmd.trajectory, self._robot)
        else:
            dof = self._robot.dof
            traj_t, traj_q, traj_tcp = np.zeros(0), np.zeros((0, dof)), np.zeros((0, 3))
        ranked = np.zeros(0, int) if tr.ranked is None else np.asarray(tr.ranked, int)
        scores = {k: np.asarray(v, float) for k, v in tr.scores.items()}
        self._cycles.append(
            {
                "t": tr.t,
                "status": cmd.status.value,
                "compute_s": cmd.compute_s,
                "ms": tr.cycle_ms,
                "parts_ms": [tr.parts_ms.get(k, np.nan) for k in self._header["cycle_parts"]],
                "can_grasp": tr.can_grasp,
                "cangrasp": [
                    np.nan if tr.cangrasp_m is None else tr.cangrasp_m,
                    np.nan if tr.cangrasp_deg is None else tr.cangrasp_deg,
                ],
                "observed": _nan(7) if self._last_obs is None else self._last_obs[1],
                "observed_t": np.nan if self._last_obs is None else self._last_obs[0],
                "estimate": np.asarray(tr.estimate, float),
                "predicted": _nan(7) if tr.predicted is None else np.asarray(tr.predicted),
                "predicted_t": np.nan if tr.predicted_t is None else tr.predicted_t,
                "path": np.asarray(tr.predicted_path, float),
                "chosen": -1 if tr.chosen is None else int(tr.chosen),
                "grasp": _nan((4, 4)) if tr.grasp is None else np.asarray(tr.grasp),
                "pregrasp": _nan((4, 4)) if tr.pregrasp is None else np.asarray(tr.pregrasp),
                "q_pre": _nan(self._robot.dof) if tr.q_pre is None else np.asarray(tr.q_pre),
                "close_at": np.nan if cmd.close_at is None else cmd.close_at,
                "done_at": np.nan if cmd.done_at is None else cmd.done_at,
                "ranked": ranked,
                "ranked_tcp": np.zeros((0, 7)) if tr.ranked_tcp is None else tr.ranked_tcp,
                "scores": scores,
                "traj_t": traj_t,
                "traj_q": traj_q,
                "traj_tcp": traj_tcp,
            }
        )

    # ---------------------------------------------------------------- hand-over
    def recording(self, task: dict, method: str, options: dict, result: dict) -> Recording:
        """The captured trial as a :class:`Recording` (``task``: its task line;
        ``options``: its option values; ``result``: its result row)."""
        from dyngrasp import __version__

        cyc = self._cycles
        names = sorted({k for c in cyc for k in c["scores"]})
        dof = self._robot.dof
        f = self._frames

        def stack(key: str, shape: tuple[int, ...], dtype: str) -> np.ndarray:
            if not cyc:
                return np.zeros((0, *shape), dtype)
            return np.asarray([c[key] for c in cyc], dtype).reshape(len(cyc), *shape)

        def cat(key: str, width: int | None, dtype: str) -> np.ndarray:
            parts = [np.asarray(c[key]) for c in cyc]
            shape = (0,) if width is None else (0, width)
            return np.concatenate(parts).astype(dtype) if parts else np.zeros(shape, dtype)

        def starts(key: str) -> np.ndarray:
            return np.cumsum([0] + [len(c[key]) for c in cyc]).astype(np.int64)

        scores = [
            np.stack([c["scores"].get(n, _nan(len(c["ranked"]))) for n in names], axis=1)
            if names
            else np.zeros((len(c["ranked"]), 0))
            for c in cyc
        ]
        arrays = {
            **self._scene,
            "frame_t": np.asarray(f["t"], np.float64),
            "frame_poses": np.asarray(f["poses"], np.float32),
            "frame_q": np.asarray(f["q"], np.float32).reshape(-1, dof),
            "frame_fingers": np.asarray(f["fingers"], np.float32).reshape(
                len(f["t"]), len(self._header["finger_joints"])
            ),
            "obs_t": np.asarray([o[0] for o in self._obs], np.float64),
            "obs_pose": np.asarray([o[1] for o in self._obs], np.float32).reshape(-1, 7),
            "cycle_t": stack("t", (), "f8"),
            "cycle_status": np.asarray(
                [self._header["statuses"].index(c["status"]) for c in cyc], np.int8
            ),
            "cycle_compute_s": stack("compute_s", (), "f4"),
            "cycle_ms": stack("ms", (), "f4"),
            "cycle_parts_ms": stack("parts_ms", (len(self._header["cycle_parts"]),), "f4"),
            "cycle_can_grasp": stack("can_grasp", (), "?"),
            "cycle_cangrasp": stack("cangrasp", (2,), "f4"),
            "cycle_observed": stack("observed", (7,), "f4"),
            "cycle_observed_t": stack("observed_t", (), "f8"),
            "cycle_estimate": stack("estimate", (7,), "f4"),
            "cycle_predicted": stack("predicted", (7,), "f4"),
            "cycle_predicted_t": stack("predicted_t", (), "f8"),
            "cycle_path": stack("path", (len(self._header["path_horizons_s"]), 7), "f4"),
            "cycle_chosen": stack("chosen", (), "i4"),
            "cycle_grasp": stack("grasp", (4, 4), "f4"),
            "cycle_pregrasp": stack("pregrasp", (4, 4), "f4"),
            "cycle_q_pre": stack("q_pre", (dof,), "f4"),
            "cycle_close_at": stack("close_at", (), "f8"),
            "cycle_done_at": stack("done_at", (), "f8"),
            "ranked_start": starts("ranked"),
            "ranked_index": cat("ranked", None, "i4"),
            "ranked_tcp": cat("ranked_tcp", 7, "f4"),
            "ranked_scores": (
                np.concatenate(scores).astype(np.float32)
                if scores
                else np.zeros((0, len(names)), np.float32)
            ),
            "traj_start": starts("traj_t"),
            "traj_t": cat("traj_t", None, "f8"),
            "traj_q": cat("traj_q", dof, "f4"),
            "traj_tcp": cat("traj_tcp", 3, "f4"),
        }
        header = {
            **self._header,
            "dyngrasp": __version__,
            "task": task,
            "method": method,
            "options": options,
            "result": result,
            "score_names": names,
        }
        return Recording({k: header[k] for k in HEADER_KEYS}, arrays)


def trajectory_samples(traj, robot) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A :class:`~dyngrasp.planning.trajectory.JointTrajectory` every
    :data:`TRAJECTORY_DT_S` and at its end: times (K,) s, joints (K, D) rad, TCP positions
    (K, 3) m (``robot``'s forward kinematics)."""
    from dyngrasp.robots import fk

    n = len(traj.positions)
    step = max(1, int(round(TRAJECTORY_DT_S / traj.dt)))
    rows = np.unique(np.append(np.arange(0, n, step), n - 1))
    q = np.asarray(traj.positions[rows], float)
    return traj.t0 + rows * traj.dt, q, fk(robot, q)[:, :3, 3]


def _link_name(body: int, link: int, client: int) -> str:
    if link == -1:
        return p.getBodyInfo(body, physicsClientId=client)[0].decode(errors="replace")
    return p.getJointInfo(body, link, physicsClientId=client)[12].decode(errors="replace")


def _inertial_inverse(body: int, client: int) -> np.ndarray:
    """The base link's frame relative to its inertial frame (PyBullet's base pose is the
    inertial frame's; visual shapes are placed in the link's frame)."""
    pos, quat = p.getDynamicsInfo(body, -1, physicsClientId=client)[3:5]
    m = _pose_matrix(pos, quat)
    inv = np.eye(4)
    inv[:3, :3] = m[:3, :3].T
    inv[:3, 3] = -m[:3, :3].T @ m[:3, 3]
    return inv


def _shape_mesh(kind: int, dims, filename: str) -> tuple[np.ndarray, np.ndarray] | None:
    """A PyBullet visual shape as (vertices (V, 3), faces (F, 3)) in its own frame, or
    None for a shape with nothing to draw (a plane)."""
    import trimesh

    if kind == p.GEOM_BOX:
        m = trimesh.creation.box(extents=[float(d) for d in dims[:3]])
    elif kind == p.GEOM_SPHERE:
        m = trimesh.creation.icosphere(subdivisions=2, radius=float(dims[0]))
    elif kind == p.GEOM_CYLINDER:
        m = trimesh.creation.cylinder(
            radius=float(dims[1]), height=float(dims[0]), sections=ROUND_SECTIONS
        )
    elif kind == p.GEOM_CAPSULE:
        m = trimesh.creation.capsule(height=float(dims[0]), radius=float(dims[1]))
    elif kind == p.GEOM_MESH:
        try:
            m = trimesh.load(filename, force="mesh", process=False)
        except (OSError, ValueError) as e:
            raise DyngraspError(f"cannot read the mesh {filename} to record it: {e}") from None
        m.vertices = np.asarray(m.vertices) * np.asarray(dims[:3], float)
    else:
        return None
    return np.asarray(m.vertices, float), np.asarray(m.faces, np.int64)


# ---------------------------------------------------------------------------- the file
def save_recording(path: str | Path, rec: Recording) -> Path:
    """Write ``rec`` to ``path`` atomically (the name is kept as given)."""
    path = Path(path)
    header = np.frombuffer(json.dumps(rec.header).encode(), dtype=np.uint8)

    def write(tmp: Path) -> None:
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, header=header, **rec.arrays)

    atomic_write(path, write, ".npz")
    return path


def load_recording(path: str | Path) -> Recording:
    """The recording in ``path``; DyngraspError (one line naming the problem and the fix)
    for a missing, foreign, damaged or newer-version file."""
    path = Path(path)
    if not path.exists():
        raise DyngraspError(f"{path}: no such recording (write one with `dyngrasp run --record`)")
    if not path.is_file():
        raise DyngraspError(f"{path}: not a file (give a recording written by `dyngrasp run`)")
    foreign = (
        f"{path}: not a dyngrasp trial recording (give a file written by `dyngrasp run --record`)"
    )
    try:
        with open(path, "rb") as fh:
            magic = fh.read(4)
    except OSError as e:
        raise DyngraspError(f"{path}: cannot read the recording: {e.strerror or e}") from None
    if magic != ZIP_MAGIC:
        raise DyngraspError(foreign)
    try:
        with np.load(path, allow_pickle=False) as z:
            if not isinstance(z, np.lib.npyio.NpzFile) or "header" not in z.files:
                raise DyngraspError(foreign)
            try:
                header = json.loads(z["header"].tobytes().decode())
            except (UnicodeDecodeError, json.JSONDecodeError):
                raise DyngraspError(foreign) from None
            if not isinstance(header, dict) or header.get("format") != FORMAT:
                raise DyngraspError(foreign)
            version = header.get("version")
            if not isinstance(version, int) or version > VERSION:
                raise DyngraspError(
                    f"{path}: a trial recording of version {version}, newer than this "
                    f"dyngrasp reads ({VERSION}): upgrade dyngrasp to view it"
                )
            missing = [k for k in (*HEADER_KEYS, *ARRAYS) if k not in header and k not in z]
            if missing:
                raise DyngraspError(
                    f"{path}: a damaged trial recording (it lacks {', '.join(missing[:3])}): "
                    "record the trial again"
                )
            arrays = {k: z[k] for k in ARRAYS}
    except (ValueError, OSError, EOFError, zipfile.BadZipFile) as e:
        if isinstance(e, DyngraspError):
            raise
        reason = str(e).splitlines()[0][:120] if str(e) else type(e).__name__
        raise DyngraspError(
            f"{path}: not a readable trial recording ({reason}): give a file written by "
            "`dyngrasp run --record`, or record the trial again"
        ) from None
    rec = Recording(header, arrays)
    _check_consistent(path, rec)
    return rec


def _check_consistent(path: Path, rec: Recording) -> None:
    """DyngraspError if the arrays' lengths disagree with each other (a damaged file)."""
    a, h = rec.arrays, rec.header
    n, c = len(a["frame_t"]), len(a["cycle_t"])
    problems = []
    if a["frame_poses"].shape[:2] != (n, len(h["links"])):
        problems.append("frame_poses")
    for k in [k for k in ARRAYS if k.startswith("cycle_")]:
        if len(a[k]) != c:
            problems.append(k)
    for k, rows in (("ranked_start", "ranked_index"), ("traj_start", "traj_t")):
        s = a[k]
        if len(s) != c + 1 or (len(s) and (s[0] != 0 or s[-1] != len(a[rows]))):
            problems.append(k)
    vs = a["shape_vertex_start"]
    if len(vs) != len(h["shapes"]) + 1 or vs[-1] != len(a["shape_vertices"]):
        problems.append("shape_vertex_start")
    if n == 0:
        problems.append("frame_t (no frames)")
    if problems:
        raise DyngraspError(
            f"{path}: a damaged trial recording ({', '.join(problems[:3])} inconsistent): "
            "record the trial again"
        )

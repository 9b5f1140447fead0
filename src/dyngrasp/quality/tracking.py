"""The arm's tracking error before CANGRASP, as measured in trials: the traces that the
motion-aware data of the executed approach replays.

A trace is the hand's offset from the chosen grasp's pre-grasp at the *true* object pose
over the last :data:`TRACE_S` seconds before CANGRASP held (sampled at
:data:`TRACE_HZ`; fewer where the grasp was chosen later or the hand came within
:data:`TRACE_NEAR_M` of its pre-grasp later), recorded by
:class:`TraceRecorder` in trials. Each sample is written in frames of the motion so
that it carries over to any grasp and direction of motion:

* ``hand_m`` (T, 3): the TCP's position (m) in the pre-grasp's frame on the basis
  (u, w, n) of that frame: u the conveyor's direction of motion, w the pre-grasp's
  approach axis (its z) made orthogonal to u, n = u x w (:func:`motion_basis`);
* ``hand_angle_rad`` (T,): the angle between the TCP's and the pre-grasp's orientations;
* ``valid``: how many of the T samples (the last ones) were recorded; the earlier ones
  repeat the first recorded;
* ``belief_m`` (3,): the estimated minus the true object position (m) when CANGRASP
  held, on the world basis (u_h, h, z): u_h the horizontal direction of motion,
  h = z x u_h, z up;
* ``speed_mps``: the conveyor's speed when CANGRASP held.

:func:`draw` picks a trace among the :data:`NEAREST` of closest speed, and
:func:`hand_offset` / :func:`belief_offset` put it back on an attempt's own grasp and
motion. The hand's offset along the motion scales with the speed (a lag, in seconds of
the motion, carries over; a distance would not); the other components carry over as
they are. The rotation's axis is not recorded, so an attempt draws one.

The sample is committed as ``data/quality/tracking_<robot>.npz`` (float32 arrays, no
pickle), written by ``benchmarks/tracking_traces.py`` from trials it runs.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from dyngrasp.errors import DyngraspError
from dyngrasp.files import DATA_DIR
from dyngrasp.geometry import angle_between_rotations, invert_transform

#: Rows of closest speed among which :func:`draw` picks one.
NEAREST = 64
#: Conveyor speeds (m/s) below this have no direction of motion to measure against.
MIN_SPEED_MPS = 1e-3
#: A trace's rate (Hz) and length (s) before CANGRASP.
TRACE_HZ = 20.0
TRACE_S = 2.0
TRACE_SAMPLES = int(round(TRACE_HZ * TRACE_S))
#: A trace keeps the samples since the hand last came within this distance (m) of the
#: pre-grasp: farther out the arm is still arriving on a path planned around the object
#: for its own grasp, which would not carry over to another grasp.
TRACE_NEAR_M = 0.1
SAMPLE_ARRAYS = ("speed_mps", "hand_m", "hand_angle_rad", "valid", "belief_m")

__all__ = [
    "TRACE_HZ",
    "TraceRecorder",
    "TrackingSample",
    "belief_offset",
    "draw",
    "hand_offset",
    "motion_basis",
    "pregrasp_basis",
    "sample_path",
    "trace_steps",
]


def trace_steps() -> int:
    """Physics steps between a trace's samples (:data:`TRACE_HZ`)."""
    from dyngrasp.sim.world import TIME_STEP

    return int(round(1.0 / (TIME_STEP * TRACE_HZ)))


def sample_path(robot: str) -> Path:
    """``data/quality/tracking_<robot>.npz``."""
    return DATA_DIR / "quality" / f"tracking_{robot}.npz"


def motion_basis(velocity: np.ndarray, approach: np.ndarray) -> np.ndarray | None:
    """Rows (u, w, n): the unit direction of ``velocity``, ``approach`` made orthogonal to
    it, their cross product; None for a velocity under :data:`MIN_SPEED_MPS` (m/s). An
    approach along the motion is replaced by the frame's x axis (then y)."""
    v = np.asarray(velocity, float)
    speed = float(np.linalg.norm(v))
    if speed < MIN_SPEED_MPS:
        return None
    u = v / speed
    for axis in (np.asarray(approach, float), np.array([1.0, 0, 0]), np.array([0, 1.0, 0])):
        w = axis - (axis @ u) * u
        if np.linalg.norm(w) > 1e-6:
            w = w / np.linalg.norm(w)
            return np.stack([u, w, np.cross(u, w)])
    raise AssertionError("x and y cannot both be parallel to u")


def pregrasp_basis(velocity_pre: np.ndarray) -> np.ndarray | None:
    """:func:`motion_basis` of a velocity (m/s) in a pre-grasp's frame, whose z axis is the
    approach."""
    return motion_basis(velocity_pre, np.array([0.0, 0.0, 1.0]))


def _horizontal_basis(velocity_world: np.ndarray) -> np.ndarray | None:
    """Rows (u_h, h, z) of a world velocity; None when it is (nearly) vertical."""
    v = np.asarray(velocity_world, float)
    speed = float(np.linalg.norm(v[:2]))
    if speed < MIN_SPEED_MPS:
        return None
    u = np.array([v[0], v[1], 0.0]) / speed
    return np.stack([u, np.array([-u[1], u[0], 0.0]), np.array([0.0, 0.0, 1.0])])


@dataclass(frozen=True)
class TrackingSample:
    """A robot's measured traces (module docstring), sorted by speed."""

    speed_mps: np.ndarray
    hand_m: np.ndarray
    hand_angle_rad: np.ndarray
    valid: np.ndarray
    belief_m: np.ndarray

    def __len__(self) -> int:
        return len(self.speed_mps)

    def digest(self) -> str:
        """A hash of the sample's arrays as saved (float32; what attempts depend on)."""
        h = hashlib.sha256()
        for k in SAMPLE_ARRAYS:
            a = getattr(self, k)
            h.update(np.ascontiguousarray(a, np.int32 if k == "valid" else np.float32).tobytes())
        return h.hexdigest()[:16]

    @staticmethod
    def from_traces(traces: list[dict]) -> TrackingSample:
        """The sample of :class:`TraceRecorder` traces."""
        if not traces:
            raise DyngraspError("no trace: no trial reached CANGRASP on a moving conveyor")
        return TrackingSample._sorted({k: np.array([t[k] for t in traces]) for k in SAMPLE_ARRAYS})

    @staticmethod
    def _sorted(arrays: dict[str, np.ndarray]) -> TrackingSample:
        """The sample of ``arrays`` (by name; ``valid`` as integers, the rest as floats),
        rows sorted by speed."""
        arrays = {k: v.astype(np.int64 if k == "valid" else float) for k, v in arrays.items()}
        order = np.argsort(arrays["speed_mps"], kind="stable")
        return TrackingSample(**{k: v[order] for k, v in arrays.items()})

    @staticmethod
    def load(robot: str, path: str | Path | None = None) -> TrackingSample:
        """The committed sample of ``robot`` (or the one at ``path``)."""
        path = Path(path) if path is not None else sample_path(robot)
        if not path.is_file():
            raise DyngraspError(
                f"no tracking traces for {robot} at {path}: record them with "
                f"python benchmarks/tracking_traces.py --robot {robot} --out {path}"
            )
        with np.load(path, allow_pickle=False) as z:
            return TrackingSample._sorted({k: np.asarray(z[k]) for k in SAMPLE_ARRAYS})

    def save(self, path: str | Path) -> None:
        """Write the sample (float32, compressed) to ``path`` atomically."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.stem}.tmp.npz")
        arrays = {k: getattr(self, k) for k in SAMPLE_ARRAYS}
        arrays = {k: v.astype(np.int32 if k == "valid" else np.float32) for k, v in arrays.items()}
        np.savez_compressed(tmp, **arrays)
        tmp.replace(path)


def draw(sample: TrackingSample, speed_mps: float, rng: np.random.Generator) -> int:
    """The index of a trace drawn uniformly among the :data:`NEAREST` of speed closest to
    ``speed_mps`` (m/s)."""
    n = len(sample)
    if n == 0:
        raise DyngraspError("the tracking sample is empty")
    k = min(NEAREST, n)
    centre = int(np.searchsorted(sample.speed_mps, speed_mps))
    lo = int(np.clip(centre - k // 2, 0, n - k))
    return lo + int(rng.integers(k))


def hand_offset(
    sample: TrackingSample, row: int, velocity_pre: np.ndarray, speed_mps: float
) -> np.ndarray:
    """Trace ``row``'s TCP offsets (m, (T, 3)) in an attempt's pre-grasp frame, where the
    object moves with ``velocity_pre`` (m/s, that frame) at ``speed_mps``: the component
    along the motion scaled by the speeds' ratio."""
    basis = pregrasp_basis(velocity_pre)
    c = sample.hand_m[row].copy()
    if basis is None:
        return np.zeros_like(c)
    c[:, 0] *= speed_mps / max(float(sample.speed_mps[row]), MIN_SPEED_MPS)
    return c @ basis


def belief_offset(sample: TrackingSample, row: int, direction_world_rad: float) -> np.ndarray:
    """Trace ``row``'s estimate error (m, (3,), world) for horizontal motion in direction
    ``direction_world_rad``."""
    basis = _horizontal_basis(np.array([np.cos(direction_world_rad), np.sin(direction_world_rad)]))
    return sample.belief_m[row] @ basis


@dataclass
class TraceRecorder:
    """A trial observer (:class:`dyngrasp.pipeline.trial.TrialObserver`) that records the
    trace of a trial's tracking: every ``1 / TRACE_HZ`` s while the controller tracks a
    grasp, the hand's offset from that grasp's pre-grasp at the true pose (restarting
    when the grasp changes or the hand is farther than :data:`TRACE_NEAR_M`); when
    CANGRASP holds, the last :data:`TRACE_SAMPLES` of them and the estimate error become
    :attr:`trace`. Only reads the world and controller."""

    steps_per_sample: int = field(default_factory=trace_steps)
    #: The finished trace (a dict of :data:`SAMPLE_ARRAYS` for one row), else None.
    trace: dict | None = None
    _samples: list[tuple[np.ndarray, float]] = field(default_factory=list)
    _grasp: int | None = None
    _step: int = 0

    def start(self, world, controller) -> None:
        self.world, self.controller = world, controller
        self.trace, self._samples, self._grasp, self._step = None, [], None, 0

    def observe(self, t: float, pose) -> None:
        """Observations are not part of a trace."""

    def _offset(self) -> tuple[np.ndarray, float, np.ndarray] | None:
        """The hand's (u, w, n) offset (m), angle (rad) and the true world velocity now,
        against the current grasp (the samples restart when it changed)."""
        world, ctrl = self.world, self.controller
        if ctrl.current != self._grasp:
            self._samples, self._grasp = [], ctrl.current
        pre = world.target_pose().matrix() @ ctrl.grasps.pregrasps[ctrl.current]
        tcp = world.tcp_pose().matrix()
        velocity = np.asarray(world.motion.velocity(world.t), float)
        basis = pregrasp_basis(pre[:3, :3].T @ velocity)
        if basis is None:
            return None
        rel = invert_transform(pre) @ tcp
        return basis @ rel[:3, 3], float(angle_between_rotations(tcp, pre)), velocity

    def cycle(self, cmd) -> None:
        """At the cycle whose final approach was committed, the trace ends."""
        ctrl = self.controller
        if self.trace is not None or ctrl.phase != "grasping" or ctrl.current is None:
            return
        now = self._offset()
        basis = None if now is None else _horizontal_basis(now[2])
        if basis is None:
            return
        self._samples.append(now[:2])
        kept = self._samples[-TRACE_SAMPLES:]
        pad = [kept[0]] * (TRACE_SAMPLES - len(kept))
        true = np.asarray(self.world.target_pose().position, float)
        estimate = np.asarray(ctrl.predictor.predict(0.0).position, float)
        self.trace = {
            "speed_mps": float(np.linalg.norm(now[2])),
            "hand_m": np.array([s[0] for s in pad + kept]),
            "hand_angle_rad": np.array([s[1] for s in pad + kept]),
            "valid": len(kept),
            "belief_m": basis @ (estimate - true),
        }

    def after_step(self, world) -> None:
        """Every ``steps_per_sample`` steps while a grasp is tracked: a sample."""
        self._step += 1
        ctrl = self.controller
        if self.trace is not None or ctrl.phase != "track" or ctrl.current is None:
            return
        if self._step % self.steps_per_sample:
            return
        now = self._offset()
        if now is None or np.linalg.norm(now[0]) > TRACE_NEAR_M:
            self._samples = []
        else:
            self._samples.append(now[:2])

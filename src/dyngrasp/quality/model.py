"""The motion-aware grasp quality model at run time: numpy inference from shipped weights.

``MotionAwareModel.load(robot, object)`` reads ``data/quality/<robot>/<object>.npz``
(compressed, no pickle: it loads with ``allow_pickle=False``) and its JSON sidecar.
``predict(grasps, speed_mps, direction_obj_rad)`` gives each grasp's probability of
success when the object moves at that speed (m/s) in that direction (rad about the
object's z axis, any range: see :func:`~dyngrasp.quality.features.direction_in_object_frame`).
At run time both come from the motion estimate (the predictor's velocity and the
estimated object pose), never from the true conveyor.

The npz holds the network (:data:`PARAM_NAMES`: the features' training ``mean`` and
``std`` in float32; ``w1`` (21, H), ``b1`` (H,), ``w2`` (H, H), ``b2`` (H,), ``w3`` (H, 1),
``b3`` (1,) in float16, applied as ``x @ w + b``) and, for the database it was trained on,
a table of its logits on a grid of speeds (``table_speeds_mps``) and directions
(``table_directions_rad``, 0 to 2 pi exclusive, uniform), ``table_logits``
(N, S, D) float16, keyed by the database's digest (JSON ``table.database_digest``).

Speeds are clamped to the trained range (JSON ``speed_range_mps``): the model has seen
nothing slower or faster.

Two ways to evaluate, the same model:

* exact: the network on every grasp (float32 matrix products; about 0.4 ms for 100
  grasps on one core here, dominated by the 512 x 512 layer);
* table: when ``grasps`` has a table (the shipped one, matched by digest, or one made by
  :meth:`MotionAwareModel.prepare`), the logits are interpolated bilinearly in speed
  and direction (periodic) from the four nearest grid nodes, where they are exact.
  The build measures the interpolation error against the exact network (JSON
  ``table.max_abs_error``).

``predict`` uses the table when one exists for the grasp set and the exact network
otherwise; ``predict(..., exact=True)`` forces the network.
"""

from __future__ import annotations

import functools
import hashlib
import json
import weakref
from pathlib import Path

import numpy as np

from dyngrasp.errors import DyngraspError
from dyngrasp.files import DATA_DIR, build_command, find_artifact
from dyngrasp.grasps.grasp_set import GraspSet
from dyngrasp.quality.features import N_FEATURES, motion_columns, pose_features

PARAM_NAMES = ("mean", "std", "w1", "b1", "w2", "b2", "w3", "b3")
TABLE_NAMES = ("table_speeds_mps", "table_directions_rad", "table_logits")
WEIGHTS_DIR = DATA_DIR / "quality"
#: Whose attempts a model was trained on (:data:`dyngrasp.quality.collect.DATA_PROTOCOLS`):
#: ``paper``, the paper's data protocol; ``dyngrasp``, the approach the controller
#: executes. The ``motion_model`` trial option names one.
MODEL_PROTOCOLS = ("paper", "dyngrasp")
#: Grid of the run-time table: speeds across the trained range, directions every 5 deg.
TABLE_SPEEDS = 10
TABLE_DIRECTIONS = 72

__all__ = [
    "PARAM_NAMES",
    "WEIGHTS_DIR",
    "MODEL_PROTOCOLS",
    "MotionAwareModel",
    "grasp_digest",
    "mlp_forward",
    "weights_path",
]


def weights_path(
    robot: str, object_name: str, directory: str | Path | None = None, protocol: str = "paper"
) -> Path:
    """``<dir>/<robot>/<object>.npz`` for the ``paper`` protocol's model, else
    ``<dir>/<protocol>/<robot>/<object>.npz`` (:data:`MODEL_PROTOCOLS`); without
    ``directory`` the package's model (``data/quality``), else the user's
    (:func:`dyngrasp.files.find_artifact`)."""
    if protocol not in MODEL_PROTOCOLS:
        choices = ", ".join(MODEL_PROTOCOLS)
        raise DyngraspError(f"motion model {protocol!r}: choose one of {choices}")
    relative = f"{robot}/{object_name}.npz"
    if protocol != "paper":
        relative = f"{protocol}/{relative}"
    if directory is None:
        return find_artifact("quality", relative)
    return Path(directory) / relative


def model_build_command(robot: str, object_name: str, protocol: str = "paper") -> str:
    """The command that builds the model of ``object_name`` for ``robot``."""
    if protocol == "paper":
        return build_command(robot, object_name)
    return (
        f"`dyngrasp build motion-aware --robot {robot} --object {object_name} "
        f"--data-protocol {protocol}`"
    )


def mlp_forward(params: dict[str, np.ndarray], x_std: np.ndarray) -> np.ndarray:
    """Logits (N,) float32 of standardised features ``x_std`` (N, 21)."""
    h = np.maximum(x_std @ params["w1"] + params["b1"], 0.0)
    h = np.maximum(h @ params["w2"] + params["b2"], 0.0)
    return (h @ params["w3"] + params["b3"])[:, 0]


def _hidden_from_pose(params: dict[str, np.ndarray], pose: np.ndarray) -> np.ndarray:
    """First-layer pre-activations (N, H) from the pose columns alone (motion columns 0)."""
    x = (pose - params["mean"][:18]) / params["std"][:18]
    return x.astype(np.float32) @ params["w1"][:18] + params["b1"]


def _motion_hidden(params: dict[str, np.ndarray], motion: np.ndarray) -> np.ndarray:
    """First-layer contribution (M, H) of motion columns (M, 3)."""
    x = (motion - params["mean"][18:]) / params["std"][18:]
    return x.astype(np.float32) @ params["w1"][18:]


def grasp_digest(grasps: GraspSet) -> str:
    """A hash of a grasp set's grasp and pre-grasp poses (what the features depend on)."""
    h = hashlib.sha256()
    for a in (grasps.grasps, grasps.pregrasps):
        h.update(np.ascontiguousarray(a, np.float64).tobytes())
    return h.hexdigest()[:16]


@functools.lru_cache(maxsize=64)
def _read(path: str, mtime_ns: int) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray], dict]:
    with np.load(path, allow_pickle=False) as z:
        params = {k: np.asarray(z[k], np.float32) for k in PARAM_NAMES}
        table = {k: np.asarray(z[k], np.float32) for k in TABLE_NAMES if k in z.files}
    sidecar = Path(path).with_suffix(".json")
    meta = json.loads(sidecar.read_text()) if sidecar.exists() else {}
    return params, table, meta


class _Table:
    """Logits (N, S, D) on a speed grid (S,) and a uniform periodic direction grid (D,)."""

    def __init__(self, speeds: np.ndarray, directions: np.ndarray, logits: np.ndarray):
        self.speeds = np.asarray(speeds, np.float64)
        self.d_step = 2.0 * np.pi / logits.shape[2]
        self.logits = np.asarray(logits, np.float32)
        self.n = logits.shape[0]
        self.rows = np.arange(self.n)

    def lookup(self, speed: np.ndarray, direction: np.ndarray) -> np.ndarray:
        s = self.speeds
        v = np.clip(speed, s[0], s[-1])
        i0 = np.clip(np.searchsorted(s, v, side="right") - 1, 0, len(s) - 2)
        fv = (v - s[i0]) / (s[i0 + 1] - s[i0])
        w = np.mod(direction, 2.0 * np.pi) / self.d_step
        j0 = np.floor(w).astype(np.int64) % self.logits.shape[2]
        fd = w - np.floor(w)
        j1 = (j0 + 1) % self.logits.shape[2]
        t = self.logits
        if np.ndim(i0) == 0 and np.ndim(j0) == 0:
            a = t[:, i0, j0] * (1 - fd) + t[:, i0, j1] * fd
            b = t[:, i0 + 1, j0] * (1 - fd) + t[:, i0 + 1, j1] * fd
            return a * (1 - fv) + b * fv
        r = self.rows
        i0, j0, j1 = (np.broadcast_to(q, (self.n,)) for q in (i0, j0, j1))
        fv, fd = (np.broadcast_to(q, (self.n,)) for q in (fv, fd))
        a = t[r, i0, j0] * (1 - fd) + t[r, i0, j1] * fd
        b = t[r, i0 + 1, j0] * (1 - fd) + t[r, i0 + 1, j1] * fd
        return a * (1 - fv) + b * fv


class MotionAwareModel:
    """The trained network of one robot and object, evaluated in numpy (no torch)."""

    def __init__(
        self,
        params: dict[str, np.ndarray],
        meta: dict | None = None,
        table: dict[str, np.ndarray] | None = None,
    ) -> None:
        self.params = {k: np.asarray(params[k], np.float32) for k in PARAM_NAMES}
        if self.params["w1"].shape[0] != N_FEATURES:
            raise ValueError(f"w1 must have {N_FEATURES} rows, got {self.params['w1'].shape}")
        self.meta = dict(meta or {})
        lo, hi = self.meta.get("speed_range_mps", (0.005, 0.05))
        self.speed_range_mps = (float(lo), float(hi))
        self._tables: dict[str, _Table] = {}
        self._by_set: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
        if table and all(k in table for k in TABLE_NAMES):
            digest = (self.meta.get("table") or {}).get("database_digest")
            if digest:
                self._tables[digest] = _Table(
                    table["table_speeds_mps"], table["table_directions_rad"], table["table_logits"]
                )

    # ------------------------------------------------------------------ loading
    @classmethod
    def load(
        cls,
        robot: str,
        object_name: str,
        directory: str | Path | None = None,
        protocol: str = "paper",
    ) -> MotionAwareModel:
        """The shipped model of ``object_name`` for ``robot`` (a name or a RobotSpec)
        trained on ``protocol``'s attempts (:data:`MODEL_PROTOCOLS`); DyngraspError
        naming the build command when it is missing or unreadable."""
        robot = getattr(robot, "name", robot)
        path = weights_path(robot, object_name, directory, protocol)
        fix = model_build_command(robot, object_name, protocol)
        if not path.exists():
            raise DyngraspError(
                f"no motion-aware model for {object_name} and {robot} ({path}): build it with {fix}"
            )
        try:
            params, table, meta = _read(str(path), path.stat().st_mtime_ns)
        except (OSError, ValueError, KeyError) as e:
            raise DyngraspError(
                f"motion-aware model {path} is unreadable ({e}): rebuild it with {fix}"
            ) from None
        return cls(params, meta, table)

    # ------------------------------------------------------------------ inference
    def forward(self, features: np.ndarray) -> np.ndarray:
        """Probabilities (N,) of raw features (N, 21) in the order of
        :func:`~dyngrasp.quality.features.motion_features` (no speed clamping)."""
        p = self.params
        x = ((np.asarray(features, np.float64) - p["mean"]) / p["std"]).astype(np.float32)
        return _sigmoid(mlp_forward(p, x))

    def _pose_hidden(self, grasps: GraspSet) -> np.ndarray:
        cached = self._by_set.get(grasps)
        if cached is None or cached[0] is None:
            h = _hidden_from_pose(self.params, pose_features(grasps.grasps, grasps.pregrasps))
            digest = cached[1] if cached is not None else grasp_digest(grasps)
            self._by_set[grasps] = (h, digest)
            return h
        return cached[0]

    def _digest(self, grasps: GraspSet) -> str:
        cached = self._by_set.get(grasps)
        if cached is None:
            cached = (None, grasp_digest(grasps))
            self._by_set[grasps] = cached
        return cached[1]

    def logits_exact(self, grasps: GraspSet, speed_mps, direction_obj_rad) -> np.ndarray:
        """Logits (N,) of the network on every grasp (speed clamped to the trained range)."""
        n = len(grasps)
        p = self.params
        v = np.clip(np.asarray(speed_mps, float), *self.speed_range_mps)
        motion = motion_columns(v, direction_obj_rad, n)
        h = np.maximum(self._pose_hidden(grasps) + _motion_hidden(p, motion), 0.0)
        h = np.maximum(h @ p["w2"] + p["b2"], 0.0)
        return (h @ p["w3"] + p["b3"])[:, 0]

    def predict(
        self, grasps: GraspSet, speed_mps, direction_obj_rad, exact: bool = False
    ) -> np.ndarray:
        """Success probabilities (N,) of ``grasps`` (object frame) when the object moves
        at ``speed_mps`` (m/s, scalar or (N,)) in ``direction_obj_rad`` (rad about the
        object's z axis, scalar or (N,)). Uses the grasp set's table when it has one
        (see the module docstring) unless ``exact``."""
        if len(grasps) == 0:
            return np.zeros(0)
        if not exact:
            table = self._tables.get(self._digest(grasps))
            if table is not None and table.n == len(grasps):
                v = np.clip(np.asarray(speed_mps, float), *self.speed_range_mps)
                return _sigmoid(table.lookup(v, np.asarray(direction_obj_rad, float)))
        return _sigmoid(self.logits_exact(grasps, speed_mps, direction_obj_rad))

    # ------------------------------------------------------------------ tables
    def table_grid(self) -> tuple[np.ndarray, np.ndarray]:
        """The table's speeds (S,) m/s over the trained range and directions (D,) rad."""
        lo, hi = self.speed_range_mps
        speeds = np.linspace(lo, hi, TABLE_SPEEDS)
        directions = np.arange(TABLE_DIRECTIONS) * (2.0 * np.pi / TABLE_DIRECTIONS)
        return speeds, directions

    def table_logits(self, grasps: GraspSet) -> np.ndarray:
        """The exact logits (N, S, D) of ``grasps`` on :meth:`table_grid`."""
        speeds, directions = self.table_grid()
        vv, dd = np.meshgrid(speeds, directions, indexing="ij")
        motion = motion_columns(vv.ravel(), dd.ravel(), vv.size)
        m_hidden = _motion_hidden(self.params, motion)
        base = self._pose_hidden(grasps)
        p = self.params
        out = np.empty((len(grasps), vv.size), np.float32)
        for i in range(len(grasps)):
            h = np.maximum(base[i] + m_hidden, 0.0)
            h = np.maximum(h @ p["w2"] + p["b2"], 0.0)
            out[i] = (h @ p["w3"] + p["b3"])[:, 0]
        return out.reshape(len(grasps), len(speeds), len(directions))

    def prepare(self, grasps: GraspSet, logits: np.ndarray | None = None) -> None:
        """Make (or install the given ``logits`` (N, S, D) as) the table of ``grasps``, so
        that :meth:`predict` interpolates it. Costs about 2 ms of network per grasp."""
        speeds, directions = self.table_grid()
        t = self.table_logits(grasps) if logits is None else np.asarray(logits, np.float32)
        self._tables[self._digest(grasps)] = _Table(speeds, directions, t)

    def has_table(self, grasps: GraspSet) -> bool:
        """Does :meth:`predict` interpolate a table for ``grasps``?"""
        table = self._tables.get(self._digest(grasps))
        return table is not None and table.n == len(grasps)


def _sigmoid(z: np.ndarray) -> np.ndarray:
    z = np.asarray(z, np.float64)
    return 0.5 * (1.0 + np.tanh(0.5 * z))

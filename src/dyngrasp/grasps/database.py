"""Grasp databases on disk: ``<dir>/<robot>/<object>.npz`` plus ``<object>.json``.

Without a directory given, a database is read from the package's ``data/grasps``
(shipped) or else the user's artifacts (:func:`dyngrasp.files.find_artifact`), and written
to the package's. The npz
(compressed, no pickled objects: it loads with ``allow_pickle=False``) holds, in the object
frame (origin at the centre of mass, z up) and the TCP convention of
:mod:`dyngrasp.grasps.grasp_set`:

* ``grasps``, ``pregrasps`` (N, 4, 4) float64: TCP poses, most robust first;
* ``success_rate`` (N,) float64: successes / trials of the build's noisy trials;
* ``trials`` (N,) int64: how many trials each grasp had;
* ``width_m`` (N,) float64: the object's width between the contacts;
* ``slip_m`` (N,) float64: mean slip (m) of the successful trials (see
  :mod:`dyngrasp.grasps.evaluate`; NaN when none succeeded).

The JSON sidecar holds the parameters that made the database (candidate count, trial
plan, noise, seeds, physics, version, build time) and the build's statistics.
"""

from __future__ import annotations

import functools
import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dyngrasp.errors import DyngraspError
from dyngrasp.files import DATA_DIR, atomic_write_text, build_command, find_artifact
from dyngrasp.grasps.grasp_set import GraspSet

DATABASE_VERSION = 1
ARRAYS = ("grasps", "pregrasps", "success_rate", "trials", "width_m", "slip_m")


def grasp_dir(directory: str | Path | None = None) -> Path:
    """The root directory of grasp databases (default: the package's shipped ones)."""
    return Path(directory) if directory is not None else DATA_DIR / "grasps"


def database_path(robot: str, object_name: str, directory: str | Path | None = None) -> Path:
    """``<dir>/<robot>/<object>.npz``; without ``directory`` the shipped database, else
    the user's (:func:`dyngrasp.files.find_artifact`)."""
    if directory is None:
        return find_artifact("grasps", f"{robot}/{object_name}.npz")
    return grasp_dir(directory) / robot / f"{object_name}.npz"


@dataclass(frozen=True)
class GraspDatabase:
    """A loaded database: the :class:`GraspSet`, each grasp's ``trials`` (N,) and mean
    ``slip_m`` (N,), and ``meta`` (the JSON sidecar; empty when missing)."""

    grasp_set: GraspSet
    trials: np.ndarray
    slip_m: np.ndarray
    meta: dict

    def __len__(self) -> int:
        return len(self.grasp_set)


def save_grasp_database(
    robot: str,
    object_name: str,
    arrays: dict[str, np.ndarray],
    meta: dict,
    directory: str | Path | None = None,
) -> Path:
    """Write the npz (atomically) and its JSON sidecar into ``directory`` (default the
    package's); returns the npz path."""
    path = grasp_dir(directory) / robot / f"{object_name}.npz"
    path.parent.mkdir(parents=True, exist_ok=True)
    missing = [k for k in ARRAYS if k not in arrays]
    if missing:
        raise ValueError(f"grasp database needs arrays {missing}")
    data = {
        "grasps": np.asarray(arrays["grasps"], np.float64).reshape(-1, 4, 4),
        "pregrasps": np.asarray(arrays["pregrasps"], np.float64).reshape(-1, 4, 4),
        "success_rate": np.asarray(arrays["success_rate"], np.float64),
        "trials": np.asarray(arrays["trials"], np.int64),
        "width_m": np.asarray(arrays["width_m"], np.float64),
        "slip_m": np.asarray(arrays["slip_m"], np.float64),
    }
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp.npz")
    np.savez_compressed(tmp, **data)
    os.replace(tmp, path)
    meta = {"version": DATABASE_VERSION, "robot": robot, "object": object_name, **meta}
    atomic_write_text(path.with_suffix(".json"), json.dumps(meta, indent=2, sort_keys=True) + "\n")
    return path


@functools.lru_cache(maxsize=64)
def _read_arrays(path: str, inode: int, size: int, mtime_ns: int) -> dict[str, np.ndarray]:
    """The arrays of the database file ``path`` as it is now (``inode``, ``size``,
    ``mtime_ns``: a rewrite replaces the file), read once per process and read-only."""
    with np.load(path, allow_pickle=False) as z:
        data = {k: np.array(z[k]) for k in ARRAYS}
    for a in data.values():
        a.flags.writeable = False
    return data


def read_grasp_database(
    robot: str, object_name: str, directory: str | Path | None = None
) -> GraspDatabase:
    """The database of ``object_name`` for ``robot``; DyngraspError when it is missing."""
    robot = getattr(robot, "name", robot)
    path = database_path(robot, object_name, directory)
    if not path.exists():
        raise DyngraspError(
            f"no grasp database for {object_name} and {robot} ({path}): build it with "
            f"{build_command(robot, object_name)}"
        )
    stat = path.stat()
    try:
        data = _read_arrays(str(path), stat.st_ino, stat.st_size, stat.st_mtime_ns)
    except (OSError, ValueError, KeyError) as e:
        raise DyngraspError(
            f"grasp database {path} is unreadable ({e}): rebuild it with "
            f"{build_command(robot, object_name)}"
        ) from None
    sidecar = path.with_suffix(".json")
    meta = json.loads(sidecar.read_text()) if sidecar.exists() else {}
    grasp_set = GraspSet(
        object_name,
        robot,
        data["grasps"],
        data["pregrasps"],
        data["success_rate"],
        data["width_m"],
    )
    return GraspDatabase(grasp_set, data["trials"], data["slip_m"], meta)


def load_grasp_database(
    robot: str, object_name: str, directory: str | Path | None = None
) -> GraspSet:
    """The :class:`GraspSet` of ``object_name`` for ``robot`` (a name or a RobotSpec), most
    robust first; DyngraspError naming the build command when it is missing."""
    return read_grasp_database(robot, object_name, directory).grasp_set

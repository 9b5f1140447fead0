"""Objects the user registers (``dyngrasp object add``), kept in the user data directory.

A registration is the folder ``<data>/objects/<name>/`` (:func:`dyngrasp.files.data_home`),
made from an OBJ or STL mesh as the YCB objects' models are (:mod:`dyngrasp.objects.models`):

* ``mesh.obj``: the mesh scaled by ``--scale`` (to metres), its faces wound so the normals
  point outward (grasp sampling reads them), and recentred so its centre of mass is the
  origin (the mesh's own if it is watertight, else its convex hull's, as for the scanned
  YCB meshes); its z axis stays up: the object rests on its lowest point;
* ``collision.obj``: PyBullet's V-HACD convex decomposition of ``mesh.obj``, with the
  YCB objects' settings;
* ``object.json``: the mass, the scale, the extents, where the source sat (its path,
  SHA-256, and the offset the recentring applied), the decomposition's hull count, and
  the procedural stand-in: up to four axis-aligned boxes and upright cylinders that
  contain the mesh (:func:`dyngrasp.robots.collision_model.fit_mesh`), which the planner
  checks the object as (as it checks the YCB objects as their stand-ins).

The folder is written whole into a temporary folder and renamed into place; the user's
mesh is only read. A registered object is an :class:`~dyngrasp.objects.registry.ObjectSpec`
with ``mesh`` set.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from pathlib import Path

import numpy as np

from dyngrasp.errors import DyngraspError
from dyngrasp.files import atomic_write_text, check_registration_name, data_home
from dyngrasp.meshes import read_mesh
from dyngrasp.objects.registry import ObjectSpec, Primitive

FORMAT_VERSION = 1
#: Mass (kg) of an object added without ``--mass-kg``: what the original gave every mesh.
DEFAULT_MASS_KG = 0.3
#: Allowed masses (kg): the paper's objects weigh 0.1-1.13 kg.
MASS_LIMITS_KG = (0.01, 5.0)
#: Allowed extents (m) of an object after scaling: its smallest at least this, its largest
#: at most that (the paper's objects are 0.05-0.25 m; the hands open 0.08-0.12 m).
EXTENT_LIMITS_M = (0.005, 0.4)


def objects_dir() -> Path:
    """``<data>/objects``: one folder per registered object."""
    return data_home() / "objects"


def user_object_names() -> list[str]:
    """The names of the user's objects, sorted."""
    d = objects_dir()
    if not d.is_dir():
        return []
    return sorted(p.name for p in d.iterdir() if (p / "object.json").is_file())


def object_record(name: str) -> dict:
    """The ``object.json`` of the user's object ``name``."""
    path = objects_dir() / name / "object.json"
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError) as e:
        raise DyngraspError(
            f"object {name!r}'s registration {path} is unreadable ({e}): remove it with "
            f"`dyngrasp object remove {name}` and add it again"
        ) from None


def user_object(name: str) -> ObjectSpec:
    """The spec of the user's object ``name``."""
    record = object_record(name)
    lo, hi = np.array(record["lower_m"]), np.array(record["upper_m"])
    parts = tuple(
        Primitive(p["kind"], tuple(p["size"]), tuple(p["offset"])) for p in record["parts"]
    )
    return ObjectSpec(
        name,
        tuple(map(float, hi - lo)),
        float(record["mass_kg"]),
        None,
        parts,
        mesh=objects_dir() / name / "mesh.obj",
    )


def stand_in(mesh) -> list[dict]:
    """The procedural stand-in of ``mesh`` (object frame): the axis-aligned boxes and
    upright cylinders of :func:`~dyngrasp.robots.collision_model.fit_mesh` that contain
    it, as ``{"kind", "size", "offset"}`` (:class:`~dyngrasp.objects.registry.Primitive`)."""
    from dyngrasp.robots.collision_model import fit_mesh

    fits = fit_mesh(np.asarray(mesh.vertices), np.asarray(mesh.faces), aligned=True)
    return [
        {
            "kind": f.shape.kind,
            "size": [round(float(v), 6) for v in f.shape.size],
            "offset": [round(float(v), 6) + 0.0 for v in f.shape.xyz],
        }
        for f in fits
    ]


def read_scaled_mesh(path: Path, scale: float):
    """The mesh at ``path`` (trimesh) scaled by ``scale``; DyngraspError (one line, the
    fix) when it is not a mesh dyngrasp can grasp."""
    path = Path(path)
    mesh = read_mesh(path, f"--mesh {path}")
    mesh.apply_scale(float(scale))
    ext = mesh.extents
    lo, hi = EXTENT_LIMITS_M
    if ext.max() > hi:
        hint = "; is it in millimetres? give --scale 0.001" if ext.max() > 10 else ""
        raise DyngraspError(
            f"--mesh {path} is {ext.max():.3g} m across at --scale {scale:g}: dyngrasp's "
            f"objects are at most {hi} m{hint or ' (give a --scale that makes it smaller)'}"
        )
    if ext.min() < lo:
        what = "flat" if ext.max() >= lo else "tiny"
        hint = " (is it in metres where millimetres were meant? give --scale 1000)"
        raise DyngraspError(
            f"--mesh {path} is {what}: {ext.min() * 1000:.3g} mm thin at --scale {scale:g}, "
            f"under the {lo * 1000:g} mm dyngrasp's hands can hold"
            + (hint if ext.max() < 0.01 else ": give a solid object")
        )
    return mesh


def add_object(
    name: str, mesh_path: Path, builtin: list[str], mass_kg: float | None, scale: float
) -> dict:
    """Register the mesh at ``mesh_path`` as the user's object ``name`` (not one of
    dyngrasp's ``builtin`` objects nor the user's): scaled by ``scale``, recentred and
    convex-decomposed as the YCB objects are. Returns the registration record; nothing is
    written when a check fails."""
    from dyngrasp.objects.models import convex_decomposition

    check_registration_name(name, "object", builtin, user_object_names())
    mesh_path = Path(mesh_path).expanduser().resolve()
    if not scale > 0 or not np.isfinite(scale):
        raise DyngraspError(f"--scale {scale:g}: must be a finite number > 0")
    mass = DEFAULT_MASS_KG if mass_kg is None else float(mass_kg)
    if not MASS_LIMITS_KG[0] <= mass <= MASS_LIMITS_KG[1]:
        raise DyngraspError(
            f"--mass-kg {mass:g}: must be in [{MASS_LIMITS_KG[0]}, {MASS_LIMITS_KG[1]}] kg"
        )
    source = mesh_path.read_bytes()
    mesh = read_scaled_mesh(mesh_path, scale)
    inward = bool(mesh.is_volume is False and mesh.volume < 0)
    mesh.fix_normals()  # faces wound consistently, normals outward (grasp sampling needs them)
    watertight = bool(mesh.is_watertight)
    com = np.asarray(mesh.center_mass if watertight else mesh.convex_hull.center_mass)
    mesh.apply_translation(-com)
    folder = objects_dir() / name
    tmp = objects_dir() / f".{name}.{os.getpid()}.tmp"
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir(parents=True)
    try:
        mesh.export(tmp / "mesh.obj")
        hulls = convex_decomposition(tmp / "mesh.obj", tmp / "collision.obj", tmp / "vhacd.log")
        lo, hi = mesh.bounds
        record = {
            "format": FORMAT_VERSION,
            "name": name,
            "source": {
                "mesh": str(mesh_path),
                "sha256": hashlib.sha256(source).hexdigest(),
                "scale": float(scale),
                "offset_m": [float(v) for v in -com + 0.0],
            },
            "mass_kg": mass,
            "mass_given": mass_kg is not None,
            "lower_m": [round(float(v), 6) for v in lo],
            "upper_m": [round(float(v), 6) for v in hi],
            "extents_m": [round(float(v), 6) for v in hi - lo],
            "watertight": watertight,
            "normals_turned_outward": inward,
            "centre_of_mass": "mesh" if watertight else "convex hull",
            "faces": int(len(mesh.faces)),
            "convex_hulls": hulls,
            "parts": stand_in(mesh),
        }
        atomic_write_text(tmp / "object.json", json.dumps(record, indent=2) + "\n")
        os.replace(tmp, folder)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return record


def remove_object(name: str) -> list[Path]:
    """Remove the user's object ``name`` and the artifacts built for it (grasp databases
    and motion-aware models of every robot in the user's artifacts); returns what went."""
    from dyngrasp.files import ARTIFACT_KINDS, user_artifact_dir

    if name not in user_object_names():
        raise DyngraspError(
            f"no object {name!r} of yours to remove: yours are "
            f"{', '.join(user_object_names()) or '(none)'}"
        )
    gone = []
    for kind in ARTIFACT_KINDS:
        for p in sorted(user_artifact_dir(kind).glob(f"*/{name}.*")):
            p.unlink()
            gone.append(p)
    trash = objects_dir() / f".{name}.{os.getpid()}.removed"
    os.replace(objects_dir() / name, trash)
    shutil.rmtree(trash)
    gone.append(objects_dir() / name)
    return gone


__all__ = [
    "DEFAULT_MASS_KG",
    "add_object",
    "object_record",
    "objects_dir",
    "read_scaled_mesh",
    "remove_object",
    "user_object",
    "user_object_names",
]

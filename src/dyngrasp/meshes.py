"""Reading mesh files the user gives (a robot's collision meshes, an object's mesh).

OBJ and STL (:data:`MESH_FORMATS`), read with trimesh; anything else, a damaged file, a
mesh without triangles or with vertices that are not finite numbers is a
:class:`~dyngrasp.errors.DyngraspError` of one line naming the file and the fix.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from dyngrasp.errors import DyngraspError

#: The mesh formats dyngrasp reads, by file extension.
MESH_FORMATS = (".obj", ".stl")


def read_mesh(path: Path, what: str = "mesh", process: bool = True):
    """The triangle mesh (trimesh) in the file ``path``, in its own units; ``what`` names
    the file in errors (``"--mesh x.obj"``). ``process``: trimesh's merging of duplicate
    vertices (off keeps the file's vertices as they are)."""
    import trimesh

    path = Path(path)
    if path.suffix.lower() not in MESH_FORMATS:
        raise DyngraspError(
            f"{what}: format {path.suffix or '(none)'} is not read: give an OBJ or STL file"
        )
    try:
        mesh = trimesh.load(str(path), force="mesh", process=False)
    except Exception as e:  # trimesh raises many types for a damaged file
        reason = " ".join(str(e).split())[:80]
        raise DyngraspError(
            f"{what}: cannot be read as {path.suffix[1:].upper()} "
            f"({type(e).__name__}: {reason}): give an intact mesh file"
        ) from None
    faces = np.asarray(getattr(mesh, "faces", np.zeros((0, 3))))
    vertices = np.asarray(getattr(mesh, "vertices", np.zeros((0, 3))), float)
    if len(faces) == 0 or len(vertices) < 3:
        raise DyngraspError(
            f"{what}: no triangles in it (empty or damaged): give a mesh with faces"
        )
    if not np.all(np.isfinite(vertices)):
        raise DyngraspError(f"{what}: some vertices are not finite numbers: fix them")
    if process:
        mesh.process()
    return mesh


__all__ = ["MESH_FORMATS", "read_mesh"]

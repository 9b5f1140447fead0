"""A collision model the planner can use: boxes and cylinders fitted to a URDF's meshes.

The planner's sphere filter (:mod:`dyngrasp.planning.spheres`) covers boxes and
cylinders only, and its exact check is PyBullet on the same URDF, so a robot whose
``<collision>`` elements are meshes (pybullet_data's Franka Panda, most vendors' URDFs)
gets a copy of its URDF in which every collision mesh is replaced by primitives that
*contain* it (:func:`fit_mesh`), and a ``<sphere>`` by the cylinder around it. Visual
meshes stay, their file names made absolute (:func:`mesh_file`) so the copy loads from
anywhere; everything else of the URDF (inertias, limits, contact parameters) is kept.

Fitting one mesh (in the frame of its ``<collision>`` origin, scaled by its ``scale``):

1. the candidates are the box around the points in the mesh frame and in the frame of
   their principal axes, and the cylinder around them along each of those six axes (its
   cross-section the smallest circle around the projected points, Welzl's algorithm);
   the one of least volume (a box's weighted by :data:`BOX_WEIGHT`) is the fit;
2. a fit more than :data:`LOOSENESS` times the volume of the points' convex hull is
   split: the mesh is cut by a plane across one of the candidate frames' axes (at
   :data:`CUT_QUANTILES` of the points along it, and at each of its distinct coordinates
   when they are few), each side (with the points where the cut crosses the mesh's
   edges) fitted again, and the cut of least total cost kept when it is smaller; at most
   :data:`MAX_DEPTH` cuts deep (four primitives a mesh).

Every primitive contains the points it was fitted to, so it contains their convex hull,
and the pieces of a cut together contain the mesh: the fitted model never leaves a part
of the robot out (it is larger by the fits' looseness, which the planner sees as a
margin). The result is deterministic: the same URDF and meshes give the same text.
"""

from __future__ import annotations

import hashlib
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dyngrasp.errors import DyngraspError
from dyngrasp.files import atomic_write_text, cache_dir
from dyngrasp.geometry import make_transform, matrix_to_rpy, rpy_to_matrix
from dyngrasp.meshes import read_mesh
from dyngrasp.robots.urdf import Shape, cached_urdf

#: Version of the fitting rules (part of every fitted URDF's cache key).
FIT_VERSION = 2
#: A fit looser than this (its volume over the convex hull's) is split.
LOOSENESS = 1.3
#: Cuts per split: the deepest number of successive cuts of one mesh.
MAX_DEPTH = 2
#: Where a split cuts: these quantiles of the points along the cut axis.
CUT_QUANTILES = (0.2, 0.35, 0.5, 0.65, 0.8)
#: An axis along which the points take at most this many distinct coordinates is also
#: cut at each of them.
FEW_LEVELS = 24
#: Smallest extent (m) given to a fitted primitive (a flat mesh gets this thickness).
MIN_EXTENT_M = 1e-3


#: Fits are compared by volume, a box's counted this many times: the planner's sphere
#: filter covers a box with a grid of spheres that stand out of its faces by up to about
#: 13 mm (a cylinder's by at most 6 mm) and are many more (``planning.spheres``).
BOX_WEIGHT = 1.5


@dataclass(frozen=True)
class Fit:
    """One fitted primitive: ``shape`` (in the mesh frame) and its ``volume`` (m^3)."""

    shape: Shape
    volume: float

    @property
    def cost(self) -> float:
        """What fits are compared by: the volume, a box's weighted by :data:`BOX_WEIGHT`."""
        return self.volume * (BOX_WEIGHT if self.shape.kind == "box" else 1.0)


def _hull_volume(points: np.ndarray) -> float:
    from scipy.spatial import ConvexHull, QhullError

    try:
        return float(ConvexHull(points).volume)
    except (QhullError, ValueError):
        return 0.0


def _circle_through(a, b, c) -> tuple[np.ndarray, float]:
    """The circle through three 2-D points (the widest pair's when they are collinear)."""
    d = 2.0 * (a[0] * (b[1] - c[1]) + b[0] * (c[1] - a[1]) + c[0] * (a[1] - b[1]))
    if abs(d) < 1e-18:
        pairs = [(a, b), (a, c), (b, c)]
        p, q = max(pairs, key=lambda pq: np.linalg.norm(pq[0] - pq[1]))
        return 0.5 * (p + q), 0.5 * float(np.linalg.norm(p - q))
    sa, sb, sc = a @ a, b @ b, c @ c
    ux = (sa * (b[1] - c[1]) + sb * (c[1] - a[1]) + sc * (a[1] - b[1])) / d
    uy = (sa * (c[0] - b[0]) + sb * (a[0] - c[0]) + sc * (b[0] - a[0])) / d
    centre = np.array([ux, uy])
    return centre, float(np.linalg.norm(a - centre))


def smallest_circle(points: np.ndarray) -> tuple[np.ndarray, float]:
    """Centre (2,) and radius of the smallest circle around 2-D ``points`` (N, 2), m
    (Welzl's algorithm over the points' convex hull, in a fixed order)."""
    from scipy.spatial import ConvexHull, QhullError

    pts = np.asarray(points, float)
    try:
        pts = pts[ConvexHull(pts).vertices]
    except (QhullError, ValueError):
        pass
    pts = pts[np.random.default_rng(0).permutation(len(pts))]
    centre, r = pts[0].copy(), 0.0
    tol = 1e-12
    for i in range(1, len(pts)):
        if np.linalg.norm(pts[i] - centre) <= r + tol:
            continue
        centre, r = pts[i].copy(), 0.0
        for j in range(i):
            if np.linalg.norm(pts[j] - centre) <= r + tol:
                continue
            centre, r = 0.5 * (pts[i] + pts[j]), 0.5 * float(np.linalg.norm(pts[i] - pts[j]))
            for k in range(j):
                if np.linalg.norm(pts[k] - centre) > r + tol:
                    centre, r = _circle_through(pts[i], pts[j], pts[k])
    # The radius that covers every point, whatever rounding the construction had.
    return centre, float(np.max(np.linalg.norm(np.asarray(points) - centre, axis=1)))


def _frames(points: np.ndarray) -> list[np.ndarray]:
    """Candidate rotations (3, 3) (columns the axes) for ``points`` (N, 3): the mesh
    frame and that of the points' smallest oriented bounding box."""
    import trimesh

    to_origin, _ = trimesh.bounds.oriented_bounds(points)
    rot = np.asarray(to_origin[:3, :3]).T
    if np.linalg.det(rot) < 0:
        rot[:, 2] *= -1
    return [np.eye(3), rot]


def _box_fit(points: np.ndarray, rot: np.ndarray) -> Fit:
    local = points @ rot
    lo, hi = local.min(axis=0), local.max(axis=0)
    size = np.maximum(hi - lo, MIN_EXTENT_M)
    centre = rot @ (0.5 * (lo + hi))
    shape = Shape("box", tuple(map(float, size)), tuple(map(float, centre)), _rpy(rot))
    return Fit(shape, float(np.prod(size)))


def _cylinder_fit(points: np.ndarray, rot: np.ndarray, axis: int, exact: bool) -> Fit:
    """The cylinder around ``points`` along column ``axis`` of ``rot``; its cross-section
    the smallest circle (``exact``) or the better of the circles about the projections'
    bounding-box centre and mean."""
    # A frame whose z is column ``axis`` of ``rot`` (a cyclic permutation keeps it proper).
    frame = rot[:, [(axis + 1) % 3, (axis + 2) % 3, axis]]
    local = points @ frame
    flat = local[:, :2]
    if exact:
        centre2, radius = smallest_circle(flat)
    else:
        centres = np.stack([0.5 * (flat.min(axis=0) + flat.max(axis=0)), flat.mean(axis=0)])
        radii = np.linalg.norm(flat[None] - centres[:, None], axis=2).max(axis=1)
        centre2, radius = centres[np.argmin(radii)], float(radii.min())
    radius = max(radius, 0.5 * MIN_EXTENT_M)
    lo, hi = local[:, 2].min(), local[:, 2].max()
    length = max(hi - lo, MIN_EXTENT_M)
    centre = frame @ np.array([centre2[0], centre2[1], 0.5 * (lo + hi)])
    shape = Shape(
        "cylinder", (float(radius), float(length)), tuple(map(float, centre)), _rpy(frame)
    )
    return Fit(shape, float(np.pi * radius * radius * length))


def _rpy(rot: np.ndarray) -> tuple[float, float, float]:
    return tuple(float(v) for v in matrix_to_rpy(rot))


def best_primitive(
    points: np.ndarray, frames: list[np.ndarray] | None = None, aligned: bool = False
) -> Fit:
    """The primitive of least :attr:`Fit.cost` among the candidates containing ``points``
    (N, 3): boxes in each of ``frames`` (default :func:`_frames`) and cylinders along their
    axes; ``aligned``, only the box in the mesh frame and the cylinder along its z. Without
    ``frames`` given the chosen cylinder's cross-section is the smallest circle."""
    exact = frames is None
    if aligned:
        frames = [np.eye(3)]
    elif frames is None:
        frames = _frames(points)
    axes = (2,) if aligned else (0, 1, 2)
    fits, where = [], []
    for rot in frames:
        fits.append(_box_fit(points, rot))
        where.append(None)
        for k in axes:
            fits.append(_cylinder_fit(points, rot, k, False))
            where.append((rot, k))
    i = min(range(len(fits)), key=lambda j: fits[j].cost)
    best = fits[i]
    if exact and where[i] is not None:
        best = min(best, _cylinder_fit(points, *where[i], True), key=lambda f: f.cost)
    return best


#: Points this close (m) to a cutting plane count as on it.
ON_PLANE_M = 1e-9


def _cut(vertices: np.ndarray, faces: np.ndarray, normal: np.ndarray, offset: float):
    """The points of each side of the plane ``normal . x = offset``: (below, above), each
    (k, 3). A side has its vertices, the points where the mesh's edges cross the plane, and
    the vertices on the plane of the faces it has a part of; a face lying in the plane
    belongs to the side its solid is on (against its normal). Each face is then inside
    the convex hull of one side's points or, cut, of both: together they contain the mesh."""
    s = vertices @ normal - offset
    side = np.where(np.abs(s) <= ON_PLANE_M, 0, np.sign(s)).astype(np.int8)
    fs = side[faces]
    lower, upper = np.any(fs < 0, axis=1), np.any(fs > 0, axis=1)
    flat = ~lower & ~upper
    if flat.any():
        tri = vertices[faces[flat]]
        facing = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]) @ normal
        lower[np.flatnonzero(flat)[facing >= 0]] = True
        upper[np.flatnonzero(flat)[facing <= 0]] = True
    on = side == 0
    in_lower, in_upper = side < 0, side > 0
    in_lower[np.unique(faces[lower])] |= on[np.unique(faces[lower])]
    in_upper[np.unique(faces[upper])] |= on[np.unique(faces[upper])]
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    a, b = s[edges[:, 0]], s[edges[:, 1]]
    sa, sb = side[edges[:, 0]], side[edges[:, 1]]
    crossing = sa * sb < 0
    t = a[crossing] / (a[crossing] - b[crossing])
    p, q = vertices[edges[crossing, 0]], vertices[edges[crossing, 1]]
    on_plane = p + t[:, None] * (q - p)
    return np.vstack([vertices[in_lower], on_plane]), np.vstack([vertices[in_upper], on_plane])


def _used(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The vertices that faces use (faces renumbered)."""
    keep, inverse = np.unique(faces.reshape(-1), return_inverse=True)
    return vertices[keep], inverse.reshape(faces.shape)


def fit_mesh(
    vertices: np.ndarray, faces: np.ndarray, depth: int = 0, aligned: bool = False
) -> list[Fit]:
    """Primitives (mesh frame) that together contain the triangle mesh ``vertices``
    (N, 3), m, ``faces`` (F, 3): see the module docstring. ``aligned``: boxes along the
    mesh frame's axes and cylinders along its z only (an object's procedural stand-in,
    :class:`dyngrasp.objects.registry.Primitive`), cut across those axes."""
    vertices, faces = _used(np.asarray(vertices, float), np.asarray(faces, np.int64))
    best = best_primitive(vertices, aligned=aligned)
    if depth >= MAX_DEPTH or len(vertices) < 8 or best.cost <= LOOSENESS * _hull_volume(vertices):
        return [best]
    frames = [np.eye(3)] if aligned else _frames(vertices)
    options = []
    for normal in np.hstack(frames).T:
        for offset in _cut_offsets(vertices @ normal):
            sides = _cut(vertices, faces, normal, offset)
            if min(len(side) for side in sides) >= 4:
                total = sum(best_primitive(side, frames, aligned).cost for side in sides)
                options.append((total, sides))
    if not options:
        return [best]
    total, sides = min(options, key=lambda o: o[0])
    if total >= best.cost:
        return [best]
    return [fit for side in sides for fit in _fit_points(side, depth + 1, aligned)]


def _cut_offsets(along: np.ndarray) -> list[float]:
    """Where to try cuts across an axis, given the points' coordinates ``along`` it: at
    :data:`CUT_QUANTILES`, and at every distinct coordinate inside when there are at most
    :data:`FEW_LEVELS` (a mesh of flat faces, such as a bracket, is cut at its steps)."""
    offsets = {float(v) for v in np.quantile(along, CUT_QUANTILES)}
    levels = np.unique(np.round(along, 9))
    if len(levels) <= FEW_LEVELS:
        offsets |= {float(v) for v in levels[1:-1]}
    return sorted(offsets)


def _fit_points(points: np.ndarray, depth: int, aligned: bool) -> list[Fit]:
    """:func:`fit_mesh` of a piece known by its points only (its convex hull's faces)."""
    from scipy.spatial import ConvexHull, QhullError

    try:
        hull = ConvexHull(points)
    except (QhullError, ValueError):
        return [best_primitive(points, aligned=aligned)]
    return fit_mesh(points, hull.simplices, depth, aligned)


def mesh_file(filename: str, urdf_path: Path) -> Path | None:
    """The file a URDF ``<mesh filename>`` names, or None when it cannot be found:
    ``file://`` and absolute paths as they are, relative paths from the URDF's folder,
    ``package://PKG/rest`` as ``rest`` or ``PKG/rest`` in the URDF's folder or one of its
    parents (``package://meshes/x.obj`` beside the URDF is pybullet_data's way)."""
    urdf_dir = Path(urdf_path).resolve().parent
    if filename.startswith("file://"):
        filename = filename[len("file://") :]
    if filename.startswith("package://"):
        rest = filename[len("package://") :]
        pkg, _, tail = rest.partition("/")
        for folder in (urdf_dir, *urdf_dir.parents):
            for candidate in (folder / rest, folder / tail) if tail else (folder / rest,):
                if candidate.is_file():
                    return candidate
            if folder.name == pkg and tail and (folder / tail).is_file():
                return folder / tail
        return None
    path = Path(filename)
    path = path if path.is_absolute() else urdf_dir / path
    return path if path.is_file() else None


def load_mesh(path: Path, what: str | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (N, 3) and faces (F, 3) of the OBJ or STL file ``path`` (its units, its
    vertices as they are); ``what`` names it in errors (default its path)."""
    mesh = read_mesh(path, what or f"mesh {path}", process=False)
    return np.asarray(mesh.vertices, float), np.asarray(mesh.faces, np.int64)


def _origin(el: ET.Element | None) -> np.ndarray:
    """The 4x4 transform of an ``<origin>`` element (identity when absent)."""

    def values(key: str) -> np.ndarray:
        text = el.get(key) if el is not None else None
        return np.array((text or "0 0 0").split(), float)

    return make_transform(rpy_to_matrix(values("rpy")), values("xyz"))


def _fmt(values) -> str:
    return " ".join(f"{float(v):.9g}" for v in np.round(np.atleast_1d(values), 9) + 0.0)


def _collision_element(shape: Shape, origin: np.ndarray, name: str | None) -> ET.Element:
    """A ``<collision>`` of ``shape`` (its frame in the mesh frame) under ``origin``."""
    t = origin @ make_transform(rpy_to_matrix(np.array(shape.rpy)), np.array(shape.xyz))
    col = ET.Element("collision", {"name": name} if name else {})
    ET.SubElement(col, "origin", xyz=_fmt(t[:3, 3]), rpy=_fmt(matrix_to_rpy(t[:3, :3])))
    geom = ET.SubElement(col, "geometry")
    if shape.kind == "box":
        ET.SubElement(geom, "box", size=_fmt(shape.size))
    else:
        ET.SubElement(geom, "cylinder", radius=_fmt(shape.size[0]), length=_fmt(shape.size[1]))
    return col


@dataclass(frozen=True)
class CollisionModel:
    """The fitted URDF's text, and per link the primitives replacing its meshes:
    ``fitted[link] = [(kind, volume m^3), ...]`` and the meshes' hull volumes (m^3)."""

    text: str
    fitted: dict[str, list[tuple[str, float]]]
    hull_volume: dict[str, float]


def needs_fitting(urdf_path: Path) -> bool:
    """Does any ``<collision>`` of the URDF have geometry other than a box or cylinder?"""
    root = ET.parse(urdf_path).getroot()
    for col in root.iter("collision"):
        geom = col.find("geometry")
        if geom is None or geom.find("box") is None and geom.find("cylinder") is None:
            return True
    return False


def fitted_model(urdf_path: Path, box_links: tuple[str, ...] = ()) -> CollisionModel:
    """The URDF at ``urdf_path`` with its collision meshes (and spheres) replaced by
    fitted boxes and cylinders, visual mesh names made absolute. The meshes of
    ``box_links`` (the fingers) get one box each in their own frame instead, so a pad's
    face stays square to the closing axis. DyngraspError naming the link when a mesh is
    missing or unreadable."""
    urdf_path = Path(urdf_path)
    tree = ET.parse(urdf_path)
    root = tree.getroot()
    fitted: dict[str, list[tuple[str, float]]] = {}
    hulls: dict[str, float] = {}
    for link in root.iter("link"):
        lname = link.get("name")
        for mesh in link.iter("mesh"):
            path = mesh_file(mesh.get("filename", ""), urdf_path)
            if path is not None:
                mesh.set("filename", str(path))
        for col in list(link.findall("collision")):
            geom = col.find("geometry")
            kinds = [] if geom is None else [g.tag for g in geom]
            if kinds in (["box"], ["cylinder"]):
                continue
            origin = _origin(col.find("origin"))
            pos = list(link).index(col)
            link.remove(col)
            if kinds == ["sphere"]:
                r = float(geom.find("sphere").get("radius"))
                fits = [Fit(Shape("cylinder", (r, 2 * r)), 2 * np.pi * r**3)]
                hulls[lname] = hulls.get(lname, 0.0) + 4 / 3 * np.pi * r**3
            elif kinds == ["mesh"]:
                el = geom.find("mesh")
                path = Path(el.get("filename", ""))
                if not path.is_file():
                    raise DyngraspError(
                        f"{urdf_path}: link '{lname}' collision mesh {el.get('filename')!r} "
                        "not found: put the mesh files where the URDF names them"
                    )
                vertices, faces = load_mesh(path, f"link {lname!r} collision mesh {path}")
                scale = np.array((el.get("scale") or "1 1 1").split(), float)
                vertices = vertices * scale
                if lname in box_links:
                    fits = [_box_fit(vertices, np.eye(3))]
                else:
                    fits = fit_mesh(vertices, faces)
                hulls[lname] = hulls.get(lname, 0.0) + _hull_volume(vertices)
            else:
                raise DyngraspError(
                    f"{urdf_path}: link '{lname}' has a collision geometry "
                    f"{'/'.join(kinds) or '(empty)'}: give a box, cylinder, sphere or mesh"
                )
            base = col.get("name")
            for k, fit in enumerate(fits):
                name = f"{base}_{k}" if base else None
                link.insert(pos + k, _collision_element(fit.shape, origin, name))
            fitted.setdefault(lname, []).extend((f.shape.kind, f.volume) for f in fits)
    ET.indent(tree, space="  ")
    text = ET.tostring(root, encoding="unicode") + "\n"
    return CollisionModel(text, fitted, hulls)


def fitted_urdf(urdf_path: Path, name: str, box_links: tuple[str, ...] = ()) -> Path:
    """The cached :func:`fitted_model` of ``urdf_path`` (``<cache>/urdf/<name>-<hash>.urdf``),
    fitted again when the URDF's place or content, its meshes, ``box_links`` or
    :data:`FIT_VERSION` changed (the fitted URDF names its meshes by absolute path, so a
    copy of the same URDF elsewhere, as another environment's, has its own)."""
    urdf_path = Path(urdf_path)
    h = hashlib.sha256(f"fit-v{FIT_VERSION} {sorted(box_links)}".encode())
    h.update(str(urdf_path.resolve()).encode())
    h.update(urdf_path.read_bytes())
    for mesh in ET.parse(urdf_path).getroot().iter("mesh"):
        path = mesh_file(mesh.get("filename", ""), urdf_path)
        if path is not None:
            h.update(path.read_bytes())
    marker = cache_dir("urdf") / f"{name}-fit-{h.hexdigest()[:16]}.path"
    if marker.exists():
        path = Path(marker.read_text().strip())
        if path.exists():
            return path
    path = cached_urdf(name, fitted_model(urdf_path, box_links).text)
    atomic_write_text(marker, f"{path}\n")
    return path


__all__ = [
    "CollisionModel",
    "Fit",
    "best_primitive",
    "fit_mesh",
    "fitted_model",
    "fitted_urdf",
    "load_mesh",
    "mesh_file",
    "needs_fitting",
    "smallest_circle",
]

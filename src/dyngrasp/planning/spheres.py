"""Sphere models of a robot, and the filter that decides collision checks with them.

Every collision primitive of the robot's URDF (boxes and cylinders) is *covered* by
spheres: a cylinder by spheres on its axis spaced so each grows its radius by at most
``CYLINDER_INFLATION_M`` (a flat one, shorter than half its radius, by a layer of cells
over its disk), a box by a grid of cells at most ``BOX_CELL_M`` on an edge, each cell
inside the sphere through its corners. Every point of the robot lies in some covering
sphere, so if every covering sphere clears the world and every tested pair is apart,
the robot touches nothing: the configuration is proven free. Spheres *inside* the
shapes (:func:`inscribed`) work the other way: if one penetrates a world primitive, the
floor or another link's inner sphere, so does the robot, and the configuration is
proven in collision. Configurations neither proves get the exact check
(:class:`~dyngrasp.planning.scene.PlanningScene`); the filter never changes an answer.

The test itself is compiled with numba (:mod:`.compiled`): about 2 us per
configuration, against about 30 us for PyBullet's check. numba was chosen over numpy
(measured: 15-25 us per configuration in batches of 20, as slow as the exact check,
from the overhead of many small array operations) and over a C extension of our own
(which a pip install would have to build).

Frames: sphere centres are given in the frame of a link on the base -> TCP chain
(``kinematics.chain(spec).links``); links off the chain (the fingers) are carried to
their chain ancestor through their joints held at fixed values (the open gripper).
World primitives are in the base frame, metres.
"""

from __future__ import annotations

import functools
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np

from dyngrasp.errors import DyngraspError
from dyngrasp.geometry import axis_angle_matrix, make_transform, rpy_to_matrix
from dyngrasp.robots import RobotSpec
from dyngrasp.robots.kinematics import chain, link_frames, parse_joints

#: Largest growth (m) of a cylinder's radius by its covering spheres.
CYLINDER_INFLATION_M = 0.006
#: Largest cell edge (m) of a box's covering grid.
BOX_CELL_M = 0.035
#: Added to every sphere's radius (m): PyBullet's contact queries (GJK/EPA) report
#: penetrations a fraction of a millimetre off the exact geometry, so a sphere that
#: just clears a primitive must not count as proof.
CONTACT_TOLERANCE_M = 0.001


@dataclass(frozen=True)
class RobotSpheres:
    """Spheres covering a robot: ``link[s]`` the URDF link each covers, ``shape[s]`` the
    index of the shape it covers, ``chain_index[s]`` the chain frame it rides on,
    ``centre[s]`` (m) in that frame, ``radius[s]`` (m)."""

    link: tuple[str, ...]
    shape: np.ndarray
    chain_index: np.ndarray
    centre: np.ndarray
    radius: np.ndarray


def cover_cylinder(radius: float, length: float, inflation: float = CYLINDER_INFLATION_M):
    """Centres (n, 3) and radii (n,) of spheres covering a cylinder of ``radius`` and
    ``length`` (m) centred at the origin along z. A long cylinder gets spheres on its axis
    spaced so each grows the radius by at most ``inflation``; a flat one (shorter than half
    its radius), whose axis spheres would stand far out of its faces, gets a single layer
    of cells over its disk."""
    if length < 0.5 * radius:
        cell = max(length, 0.5 * radius)
        k = int(np.ceil(2.0 * radius / cell))
        xy = (np.arange(k) + 0.5) * (2.0 * radius / k) - radius
        gx, gy = np.meshgrid(xy, xy, indexing="ij")
        half = radius / k
        # Keep the cells that reach into the disk (nearest point within the radius).
        near = np.hypot(np.maximum(np.abs(gx) - half, 0.0), np.maximum(np.abs(gy) - half, 0.0))
        keep = near < radius
        centres = np.column_stack([gx[keep], gy[keep], np.zeros(keep.sum())])
        r = float(np.sqrt(2.0 * half**2 + (0.5 * length) ** 2))
        return centres, np.full(len(centres), r)
    slice_max = 2.0 * np.sqrt((radius + inflation) ** 2 - radius**2)
    n = max(1, int(np.ceil(length / slice_max)))
    s = length / n
    z = (np.arange(n) + 0.5) * s - 0.5 * length
    centres = np.column_stack([np.zeros(n), np.zeros(n), z])
    return centres, np.full(n, float(np.hypot(radius, 0.5 * s)))


def cover_box(size, cell: float = BOX_CELL_M):
    """Centres (n, 3) and radii (n,) of spheres covering a box of full extents ``size`` (m)
    centred at the origin: a grid of equal cells at most ``cell`` (m) on an edge."""
    size = np.asarray(size, float)
    counts = np.maximum(1, np.ceil(size / cell - 1e-9)).astype(int)
    step = size / counts
    axes = [
        (np.arange(c) + 0.5) * st - 0.5 * sz for c, st, sz in zip(counts, step, size, strict=True)
    ]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    return grid, np.full(len(grid), float(0.5 * np.linalg.norm(step)))


def inscribed(kind: str, size, per_axis: int = 4):
    """Centres (n, 3) and radii (n,) of spheres inside a shape (``kind`` "box" with full
    extents ``size``, or "cylinder" with ``size`` = (radius, length along z); m, centred
    at the origin): spheres of the largest radius that fits, along the shape's long
    directions, at most ``per_axis`` per axis. Any overlap they have is the shape's."""
    size = np.asarray(size, float)
    if kind == "box":
        half = 0.5 * size
        rho = float(half.min())
    else:
        half = np.array([0.0, 0.0, 0.5 * size[1]])
        rho = float(min(size[0], 0.5 * size[1]))
    axes = []
    for h in half:
        room = max(h - rho, 0.0)
        n = 1 if room <= 0.0 else min(per_axis, int(np.ceil(2.0 * room / rho)) + 1)
        axes.append(np.linspace(-room, room, n) if n > 1 else np.zeros(1))
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    return grid, np.full(len(grid), rho)


def _collision_shapes(urdf_path) -> dict[str, list[tuple[np.ndarray, str, np.ndarray]]]:
    """Per link: (origin 4x4, kind, size) of each collision primitive."""
    root = ET.parse(urdf_path).getroot()
    out: dict[str, list] = {}
    for link in root.iter("link"):
        for col in link.findall("collision"):
            origin = col.find("origin")
            xyz = np.array((origin.get("xyz") if origin is not None else "0 0 0").split(), float)
            rpy = np.array((origin.get("rpy") if origin is not None else "0 0 0").split(), float)
            geom = col.find("geometry")
            box, cyl = geom.find("box"), geom.find("cylinder")
            if box is not None:
                entry = ("box", np.array(box.get("size").split(), float))
            elif cyl is not None:
                entry = ("cylinder", np.array([float(cyl.get("radius")), float(cyl.get("length"))]))
            else:
                raise DyngraspError(
                    f"{urdf_path}: link '{link.get('name')}' has a collision shape that is not "
                    "a box or cylinder; the sphere model covers only those"
                )
            out.setdefault(link.get("name"), []).append(
                (make_transform(rpy_to_matrix(rpy), xyz), *entry)
            )
    return out


@dataclass(frozen=True)
class RobotShape:
    """One collision primitive of a robot: on URDF ``link``, riding chain frame
    ``chain_index`` at ``transform`` (4x4, m) in it; ``kind`` "box" (``size`` full
    extents, m) or "cylinder" (``size`` = radius, length along its z, m)."""

    link: str
    chain_index: int
    transform: np.ndarray
    kind: str
    size: np.ndarray


def robot_shapes(spec: RobotSpec, joint_values: dict[str, float] | None = None):
    """Every collision primitive of ``spec`` as :class:`RobotShape`. Joints off the base ->
    TCP chain are held at ``joint_values`` (by name; default: gripper open, others 0)."""
    values = dict(zip(spec.gripper_joints, map(float, spec.gripper_open), strict=True))
    values.update(joint_values or {})
    by_child = {j.child: j for j in parse_joints(spec.urdf_path).values()}
    on_chain = {name: i for i, name in enumerate(chain(spec).links)}
    out = []
    for link, shapes in _collision_shapes(spec.urdf_path).items():
        # Carry the link to its nearest chain ancestor through fixed joint values.
        to_anchor = np.eye(4)
        anchor = link
        while anchor not in on_chain:
            j = by_child.get(anchor)
            if j is None:
                raise DyngraspError(f"link '{link}' is not connected to '{spec.base_link}'")
            v = values.get(j.name, 0.0)
            motion = np.eye(4)
            if j.kind == "prismatic":
                motion[:3, 3] = j.axis * v
            elif j.kind in ("revolute", "continuous"):
                motion[:3, :3] = axis_angle_matrix(j.axis, v)
            to_anchor = j.origin @ motion @ to_anchor
            anchor = j.parent
        for origin, kind, size in shapes:
            out.append(RobotShape(link, on_chain[anchor], to_anchor @ origin, kind, size))
    return out


def robot_spheres(spec: RobotSpec, shapes: list[RobotShape], inner: bool = False):
    """Spheres covering ``shapes`` (``shape[s]`` indexes this list), or with ``inner``
    spheres inside them (:func:`inscribed`)."""
    names, shape_of, index, centres, radii = [], [], [], [], []
    for k, sh in enumerate(shapes):
        if inner:
            local, r = inscribed(sh.kind, sh.size)
        elif sh.kind == "box":
            local, r = cover_box(sh.size)
        else:
            local, r = cover_cylinder(float(sh.size[0]), float(sh.size[1]))
        t = sh.transform
        names += [sh.link] * len(local)
        shape_of += [k] * len(local)
        index += [sh.chain_index] * len(local)
        centres.append(local @ t[:3, :3].T + t[:3, 3])
        radii.append(r)
    return RobotSpheres(
        tuple(names),
        np.array(shape_of),
        np.array(index),
        np.vstack(centres),
        np.concatenate(radii),
    )


def coaxial_joints(spec: RobotSpec, shapes: list[RobotShape]) -> list[set[int]]:
    """Per shape, the chain joints (indices into ``chain(spec)``) it is a cylinder
    coaxial with: turning that joint turns the cylinder into itself."""
    c = chain(spec)
    frames = link_frames(spec, np.zeros(spec.dof))
    lines = []
    for k, col in enumerate(c.index):
        if col >= 0:
            lines.append((k, frames[k + 1, :3, 3], frames[k + 1, :3, :3] @ c.axes[k]))
    out = []
    for sh in shapes:
        hits = set()
        if sh.kind == "cylinder":
            t = frames[sh.chain_index] @ sh.transform
            centre, axis = t[:3, 3], t[:3, 2]
            for k, point, direction in lines:
                off = centre - point
                if (
                    abs(abs(axis @ direction) - 1.0) < 1e-9
                    and np.linalg.norm(off - (off @ direction) * direction) < 1e-9
                ):
                    hits.add(k)
        out.append(hits)
    return out


def rigid_body_index(spec: RobotSpec) -> np.ndarray:
    """Per chain link (``chain(spec).links``): which rigid body it belongs to, counting
    from 0 at the base and adding one past every moving joint. Links of one body never
    move relative to each other."""
    c = chain(spec)
    return np.concatenate([[0], np.cumsum(c.index >= 0)])


def height_invariant(spec: RobotSpec) -> np.ndarray:
    """Per chain link: is its height (and that of everything on it) the same in every
    configuration? True up to the first moving joint whose axis is not vertical: turning
    about vertical axes keeps every height."""
    c = chain(spec)
    frames = link_frames(spec, np.zeros(spec.dof))
    out = np.ones(len(c.links), bool)
    for k, col in enumerate(c.index):
        if col < 0:
            continue
        axis = frames[k + 1, :3, :3] @ c.axes[k]
        if abs(abs(axis[2]) - 1.0) > 1e-9:
            out[k + 1 :] = False
            break
    return out


class WorldPrimitives:
    """The world as boxes and cylinders (base frame, m), each with a clearance (m) it
    needs and a group label (so a group can be moved, removed or skipped). The floor, the
    plane z = 0, is implicit.

    Packed as the compiled test reads them (:mod:`.compiled`): ``box`` (B, 16) rows of
    centre (3), rotation (9, row-major, its columns the box axes), half extents (3),
    clearance; ``cyl`` (C, 9) rows of centre (3), unit axis (3), radius, half length,
    clearance; ``box_group`` (B,) and ``cyl_group`` (C,) int64. ``structure`` is replaced
    whenever primitives are added or removed; moving a group's primitives rewrites their
    rows in place, so arrays handed out before stay current.
    """

    def __init__(self) -> None:
        self.box = np.zeros((0, 16))
        self.cyl = np.zeros((0, 9))
        self.box_group = np.zeros(0, np.int64)
        self.cyl_group = np.zeros(0, np.int64)
        self.structure = object()

    @staticmethod
    def box_row(centre, rot, half, clear: float) -> np.ndarray:
        """The packed row (16,) of a box: centre, rotation (3, 3), half extents (m)."""
        return np.concatenate(
            [np.asarray(centre, float), np.asarray(rot, float).reshape(9), half, [clear]]
        )

    @staticmethod
    def cylinder_row(centre, axis, radius: float, half: float, clear: float) -> np.ndarray:
        """The packed row (9,) of a cylinder: centre, unit axis, radius, half length (m)."""
        return np.concatenate([np.asarray(centre, float), axis, [radius, half, clear]])

    def add_box(self, centre, rot, half, clear: float, group: int) -> None:
        self.add_rows(group, self.box_row(centre, rot, half, clear)[None], np.zeros((0, 9)))

    def add_cylinder(self, centre, axis, radius: float, half: float, clear: float, group: int):
        row = self.cylinder_row(centre, axis, radius, half, clear)
        self.add_rows(group, np.zeros((0, 16)), row[None])

    def add_rows(self, group: int, boxes: np.ndarray, cyls: np.ndarray) -> None:
        """Packed rows of boxes (k, 16) and cylinders (m, 9) of ``group``."""
        self.box = np.ascontiguousarray(np.vstack([self.box, boxes]))
        self.cyl = np.ascontiguousarray(np.vstack([self.cyl, cyls]))
        self.box_group = np.concatenate([self.box_group, np.full(len(boxes), group, np.int64)])
        self.cyl_group = np.concatenate([self.cyl_group, np.full(len(cyls), group, np.int64)])
        self.structure = object()

    def remove(self, group: int) -> None:
        """Drop every primitive of ``group``."""
        kb, kc = self.box_group != group, self.cyl_group != group
        self.box = np.ascontiguousarray(self.box[kb])
        self.cyl = np.ascontiguousarray(self.cyl[kc])
        self.box_group, self.cyl_group = self.box_group[kb], self.cyl_group[kc]
        self.structure = object()

    def replace_group(self, group: int, boxes: np.ndarray, cyls: np.ndarray) -> None:
        """Make ``group``'s primitives the packed rows ``boxes`` and ``cyls``: in place when
        the group has as many of each already (a move), else by removing and adding."""
        mb, mc = self.box_group == group, self.cyl_group == group
        if mb.sum() == len(boxes) and mc.sum() == len(cyls):
            self.box[mb] = boxes
            self.cyl[mc] = cyls
            return
        self.remove(group)
        self.add_rows(group, boxes, cyls)

    def move_box(self, group: int, centre) -> None:
        """Put the (single, axis-aligned) box of ``group`` at ``centre`` (m)."""
        self.box[self.box_group == group, 0:3] = centre


class SphereFilter:
    """The sphere test of one robot in one world, compiled (:mod:`.compiled`).

    ``shapes`` the robot's moving shapes; ``floor`` (H,) which must clear the floor;
    ``pairs`` (P, 2) shape pairs that must stay apart; ``group_shapes`` {group: (H,)
    flags} for world groups only some shapes are tested against; ``skip_group`` the
    group ``ignore_target`` leaves out (the target). Covering spheres are grown, and
    inner spheres' penetrations discounted, by ``CONTACT_TOLERANCE_M``."""

    def __init__(self, spec, shapes, floor, pairs, world, group_shapes, skip_group):
        from dyngrasp.planning import compiled

        c = chain(spec)
        n_shapes = len(shapes)
        outer = robot_spheres(spec, shapes)
        inner = robot_spheres(spec, shapes, inner=True)
        radius = outer.radius + CONTACT_TOLERANCE_M
        first = np.searchsorted(outer.shape, np.arange(n_shapes + 1)).astype(np.int64)
        bound = np.zeros((n_shapes, 4))
        for h in range(n_shapes):
            sl = slice(first[h], first[h + 1])
            mid = 0.5 * (outer.centre[sl].min(axis=0) + outer.centre[sl].max(axis=0))
            reach = np.linalg.norm(outer.centre[sl] - mid, axis=1) + radius[sl]
            bound[h] = [*mid, reach.max()]
        self._status = compiled.status
        self._status_moving = compiled.status_moving
        self._robot = (
            np.ascontiguousarray(c.terms),
            np.asarray(c.index, np.int64),
            np.asarray(c.prismatic, np.bool_),
            np.asarray(outer.chain_index, np.int64),
            np.ascontiguousarray(outer.centre),
            np.ascontiguousarray(radius),
            np.asarray(floor, np.bool_),
            first,
            bound,
            np.asarray(inner.chain_index, np.int64),
            np.ascontiguousarray(inner.centre),
            np.ascontiguousarray(inner.radius),
            np.searchsorted(inner.shape, np.arange(n_shapes + 1)).astype(np.int64),
        )
        self._pairs = np.ascontiguousarray(np.asarray(pairs, np.int64).reshape(-1, 2))
        self.model = outer
        self.n_shapes = n_shapes
        self.world = world
        self.group_shapes = group_shapes
        self.skip_group = skip_group
        self._packed: dict[bool, tuple] = {}
        self._state = None
        # Compile (or load from numba's cache) now, not inside the first timed plan.
        self.status(np.zeros((1, spec.dof)), False, 0.0)
        nothing = (np.zeros((1, 0, 16)), np.zeros((1, 0, 9)), -1, np.zeros((1, 3)))
        self.status_moving(np.zeros((1, spec.dof)), False, 0.0, -1, *nothing)

    def _pack(self, ignore_target: bool) -> tuple:
        w = self.world
        if self._state is not w.structure:
            self._packed = {}
            self._state = w.structure
        got = self._packed.get(ignore_target)
        if got is not None:
            return got

        def tested(groups):
            t = np.ones((len(groups), self.n_shapes), np.bool_)
            for g, shapes in self.group_shapes.items():
                t[groups == g] = shapes
            if ignore_target:
                t[groups == self.skip_group] = False
            return t

        got = (w.box, tested(w.box_group), w.cyl, tested(w.cyl_group), self._pairs)
        self._packed[ignore_target] = got
        return got

    def status(self, q: np.ndarray, ignore_target: bool, margin_m: float) -> np.ndarray:
        """Per configuration of ``q`` (N, dof): 1 proven free, -1 proven in collision
        (penetrating deeper than ``margin_m``), 0 neither."""
        q = np.ascontiguousarray(np.atleast_2d(q), dtype=float)
        slack = margin_m + CONTACT_TOLERANCE_M
        return self._status(q, *self._robot, *self._pack(ignore_target), slack)

    def status_moving(
        self,
        q: np.ndarray,
        ignore_target: bool,
        margin_m: float,
        group: int,
        boxes: np.ndarray,
        cyls: np.ndarray,
        pad_group: int,
        pads: np.ndarray,
    ) -> np.ndarray:
        """:meth:`status` of configuration k of ``q`` (N, dof) with ``group``'s primitives
        the packed rows ``boxes[k]`` (N, b, 16) and ``cyls[k]`` (N, c, 9) and the box of
        ``pad_group`` centred at ``pads[k]`` (N, 3) m, in one compiled loop. The world
        must hold b boxes and c cylinders of ``group`` already; it is left as at the
        last configuration."""
        q = np.ascontiguousarray(np.atleast_2d(q), dtype=float)
        w = self.world
        world = self._pack(ignore_target)
        return self._status_moving(
            q,
            *self._robot,
            *world,
            margin_m + CONTACT_TOLERANCE_M,
            np.flatnonzero(w.box_group == group),
            np.ascontiguousarray(boxes, dtype=float),
            np.flatnonzero(w.cyl_group == group),
            np.ascontiguousarray(cyls, dtype=float),
            np.flatnonzero(w.box_group == pad_group),
            np.ascontiguousarray(pads, dtype=float),
        )

    def kernel_args(self, ignore_target: bool, margin_m: float) -> tuple:
        """(robot arrays, world arrays, slack) as the compiled edge check and search take
        them (:mod:`.compiled`)."""
        return self._robot, self._pack(ignore_target), margin_m + CONTACT_TOLERANCE_M


@functools.cache
def kernel_args_without_spheres() -> tuple:
    """(robot arrays, world arrays, slack) of the types :meth:`SphereFilter.kernel_args`
    gives, all empty: for the compiled checks of a scene without the filter (whose
    ``spheres_on`` is False, so they are never read)."""
    f8, i8, b1 = np.float64, np.int64, np.bool_
    robot = (
        np.zeros((0, 3, 4, 4), f8),
        np.zeros(0, i8),
        np.zeros(0, b1),
        np.zeros(0, i8),
        np.zeros((0, 3), f8),
        np.zeros(0, f8),
        np.zeros(0, b1),
        np.zeros(1, i8),
        np.zeros((0, 4), f8),
        np.zeros(0, i8),
        np.zeros((0, 3), f8),
        np.zeros(0, f8),
        np.zeros(1, i8),
    )
    world = (
        np.zeros((0, 16), f8),
        np.zeros((0, 0), b1),
        np.zeros((0, 9), f8),
        np.zeros((0, 0), b1),
        np.zeros((0, 2), i8),
    )
    return robot, world, 0.0

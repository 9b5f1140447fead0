"""Antipodal grasp candidates for a parallel-jaw gripper, sampled on an object's mesh.

All poses and points are in the object frame (origin at the centre of mass, z up; see
:mod:`dyngrasp.objects.models`); grasp poses are TCP poses (z approach, y closing, see
:mod:`dyngrasp.grasps.grasp_set`). The steps:

1. Points ``p`` are sampled uniformly on the surface of the canonical mesh (the YCB
   mesh; the cube's primitive boxes and cylinders otherwise), each with its outward face
   normal ``n_p``.
2. A ray from just inside ``p`` along ``-n_p`` finds the opposite surface point ``q``
   (first hit) with its normal ``n_q``. The pair is kept when its width ``|q - p|`` lies
   within ``[MIN_WIDTH_M, stroke - WIDTH_MARGIN_M]`` and ``n_q`` lies within the friction
   cone about the closing line: the angle between ``n_q`` and ``q - p`` is at most
   ``FRICTION_CONE_RAD`` = atan(0.9) = 42 degrees, 0.9 being the object's friction (the
   finger pads' 1.2 would allow more; the object's is the safe bound). At ``p`` the line
   is along the normal by construction.
3. The grasp centre is the pair's midpoint and the closing axis ``y`` runs along the
   pair; ``APPROACH_ROTATIONS`` approach directions ``z`` are spread evenly all around
   ``y`` (perpendicular to it) from a random phase, so approaches come from every side,
   not only from above.
4. The TCP (the pad centre) is put at the midpoint; when the open hand collides there,
   it is backed off along ``-z`` by ``DEPTH_FRACTIONS`` of the pad length, keeping the
   contacts on the pads. A candidate is kept with the first depth at which the open hand
   is farther than ``CLEARANCE_M`` from the object's collision geometry (the simulation
   model's, in a PyBullet client) at the grasp, at the pre-grasp (``backoff_m`` back
   along ``-z``) and at ``APPROACH_CHECKS`` points between them, and its lowest point at
   the grasp and the pre-grasp stays ``FLOOR_CLEARANCE_M`` above the object's bottom
   (lower, the fingers would hit the pad the object stands on).

Sampling is seeded and deterministic: the same robot, object, count and seed give the
same candidates.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dyngrasp.grasps.floating import FloatingGripper
from dyngrasp.grasps.grasp_set import backoff, frame_from_axes
from dyngrasp.jobs import ProgressView, progress_bar
from dyngrasp.objects.models import ObjectModel, canonical_mesh
from dyngrasp.robots import RobotSpec

FRICTION_COEFFICIENT = 0.9
FRICTION_CONE_RAD = float(np.arctan(FRICTION_COEFFICIENT))
#: Opening (m) kept free beyond the object's width, so the open fingers clear it.
WIDTH_MARGIN_M = 0.01
#: Narrower pairs (m) are scan noise or thin shells, not graspable widths.
MIN_WIDTH_M = 0.01
APPROACH_ROTATIONS = 12
#: Back-offs of the TCP from the contact midpoint, as fractions of the pad length.
DEPTH_FRACTIONS = (0.0, 0.2, 0.4)
CLEARANCE_M = 0.002
FLOOR_CLEARANCE_M = 0.005
APPROACH_CHECKS = 3
#: Surface points sampled per round and the most rounds tried.
POINTS_PER_ROUND = 400
MAX_ROUNDS = 60
_RAY_START_M = 1e-4
_RAY_CHUNK = 48


@dataclass(frozen=True)
class Candidates:
    """Grasp candidates of one object for one gripper, in the object frame.

    ``grasps``/``pregrasps`` (N, 4, 4) TCP poses; ``width_m`` (N,) the object's width
    between the contacts; ``contacts`` (N, 2, 3) the contact points ``p``, ``q`` (m);
    ``alignment_rad`` (N,) the angle between ``n_q`` and the closing line;
    ``com_distance_m`` (N,) the distance of the centre of mass from the closing line;
    ``depth_m`` (N,) how far the TCP is backed off from the contact midpoint.
    """

    grasps: np.ndarray
    pregrasps: np.ndarray
    width_m: np.ndarray
    contacts: np.ndarray
    alignment_rad: np.ndarray
    com_distance_m: np.ndarray
    depth_m: np.ndarray

    def __len__(self) -> int:
        return len(self.grasps)

    def subset(self, index: np.ndarray) -> Candidates:
        index = np.asarray(index)
        return Candidates(*(getattr(self, f)[index] for f in self.__dataclass_fields__))


def object_mesh(model: ObjectModel):
    """The object's surface (trimesh) in the object frame: the canonical mesh (YCB's or
    the user's), or the union of the primitive parts' surfaces for an object without one."""
    import trimesh

    if model.spec.has_mesh and model.kind == "mesh":
        return canonical_mesh(model.spec)
    parts = []
    for part in model.spec.parts:
        if part.kind == "box":
            m = trimesh.creation.box(extents=part.size)
        else:
            m = trimesh.creation.cylinder(radius=part.size[0], height=part.size[1], sections=48)
        m.apply_translation(part.offset)
        parts.append(m)
    return trimesh.util.concatenate(parts) if len(parts) > 1 else parts[0]


def first_hits(
    triangles: np.ndarray, origins: np.ndarray, directions: np.ndarray, t_min: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """Nearest ray-triangle intersections (Moller-Trumbore, either face side).

    ``triangles`` (F, 3, 3), ``origins`` and unit ``directions`` (R, 3), all in metres.
    Returns the hit distance (R,) (inf when the ray hits nothing beyond ``t_min``) and the
    hit triangle's index (R,) (-1 for no hit).
    """
    v0 = triangles[:, 0]
    e1 = triangles[:, 1] - v0
    e2 = triangles[:, 2] - v0
    dist = np.full(len(origins), np.inf)
    face = np.full(len(origins), -1, dtype=np.int64)
    for s in range(0, len(origins), _RAY_CHUNK):
        o = origins[s : s + _RAY_CHUNK, None, :]
        d = directions[s : s + _RAY_CHUNK, None, :]
        pvec = np.cross(d, e2[None])
        det = np.einsum("fk,rfk->rf", e1, pvec)
        ok = np.abs(det) > 1e-12
        inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
        tvec = o - v0[None]
        u = np.einsum("rfk,rfk->rf", tvec, pvec) * inv
        qvec = np.cross(tvec, e1[None])
        v = np.einsum("rfk,rfk->rf", np.broadcast_to(d, qvec.shape), qvec) * inv
        t = np.einsum("fk,rfk->rf", e2, qvec) * inv
        hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > t_min)
        t = np.where(hit, t, np.inf)
        k = np.argmin(t, axis=1)
        best = t[np.arange(len(k)), k]
        dist[s : s + len(k)] = best
        face[s : s + len(k)] = np.where(np.isfinite(best), k, -1)
    return dist, face


def antipodal_pairs(mesh, count: int, rng: np.random.Generator, max_width: float) -> tuple:
    """Sample ``count`` surface points and keep the antipodal pairs among them.

    Returns ``p``, ``q`` (K, 3) contact points, the closing direction ``d`` (K, 3) from
    ``p`` to ``q`` and the alignment angle (K,) (rad) between ``n_q`` and ``d``.
    """
    import trimesh

    points, faces = trimesh.sample.sample_surface(mesh, count, seed=rng)
    normals = np.asarray(mesh.face_normals)[faces]
    d = -normals
    origins = points + _RAY_START_M * d
    dist, hit = first_hits(np.asarray(mesh.triangles), origins, d, t_min=0.0)
    found = hit >= 0
    width = np.where(found, dist + _RAY_START_M, np.inf)
    n_q = np.asarray(mesh.face_normals)[np.where(found, hit, 0)]
    cos_q = np.sum(n_q * d, axis=1)
    keep = found & (width >= MIN_WIDTH_M) & (width <= max_width)
    keep &= cos_q >= np.cos(FRICTION_CONE_RAD)
    p = points[keep]
    q = p + width[keep, None] * d[keep]
    return p, q, d[keep], np.arccos(np.clip(cos_q[keep], -1.0, 1.0))


def _perpendicular_basis(y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors (K, 3) completing the unit vectors ``y`` (K, 3) to a frame."""
    helper = np.where(np.abs(y[:, 2:3]) < 0.9, [[0.0, 0.0, 1.0]], [[1.0, 0.0, 0.0]])
    a = np.cross(y, helper)
    a /= np.linalg.norm(a, axis=1, keepdims=True)
    return a, np.cross(y, a)


def sample_candidates(
    robot: RobotSpec,
    model: ObjectModel,
    count: int = 5000,
    seed: int = 0,
    hand: FloatingGripper | None = None,
    progress: bool | ProgressView = False,
) -> Candidates:
    """Up to ``count`` collision-free antipodal grasps of ``model`` for ``robot``'s gripper
    (fewer only when ``MAX_ROUNDS`` rounds of sampling do not find them)."""
    rng = np.random.default_rng(seed)
    mesh = object_mesh(model)
    own = hand is None
    hand = hand or FloatingGripper(robot, model.spec.name, model)
    max_width = robot.stroke_m - WIDTH_MARGIN_M
    floor_z = model.bottom_z + FLOOR_CLEARANCE_M
    pad_length = robot.finger_depth_m
    fields: dict[str, list] = {k: [] for k in Candidates.__dataclass_fields__}
    total = 0
    bar = progress_bar(progress, f"sample {robot.name}/{model.spec.name}", count, unit="grasp")
    try:
        for _ in range(MAX_ROUNDS):
            if total >= count:
                break
            p, q, d, align = antipodal_pairs(mesh, POINTS_PER_ROUND, rng, max_width)
            if len(p) == 0:
                continue
            centre = 0.5 * (p + q)
            width = np.linalg.norm(q - p, axis=1)
            a, b = _perpendicular_basis(d)
            phase = rng.uniform(0.0, 2 * np.pi, len(p))
            com_dist = np.linalg.norm(np.cross(centre, d), axis=1)
            for i in range(len(p)):
                if total >= count:
                    break
                angles = phase[i] + 2 * np.pi * np.arange(APPROACH_ROTATIONS) / APPROACH_ROTATIONS
                approach = np.cos(angles)[:, None] * a[i] + np.sin(angles)[:, None] * b[i]
                for z in approach:
                    found = _place(hand, robot, centre[i], d[i], z, pad_length, floor_z)
                    if found is None:
                        continue
                    grasp, depth = found
                    fields["grasps"].append(grasp)
                    fields["pregrasps"].append(backoff(grasp, robot.backoff_m))
                    fields["width_m"].append(width[i])
                    fields["contacts"].append(np.stack([p[i], q[i]]))
                    fields["alignment_rad"].append(align[i])
                    fields["com_distance_m"].append(com_dist[i])
                    fields["depth_m"].append(depth)
                    total += 1
                    if bar is not None:
                        bar.update(1)
                    if total >= count:
                        break
    finally:
        if bar is not None:
            bar.close()
        if own:
            hand.close()
    if total == 0:
        empty = np.zeros((0, 4, 4))
        return Candidates(
            empty, empty, np.zeros(0), np.zeros((0, 2, 3)), np.zeros(0), np.zeros(0), np.zeros(0)
        )
    return Candidates(**{k: np.asarray(v, float) for k, v in fields.items()})


def _place(
    hand: FloatingGripper,
    robot: RobotSpec,
    centre: np.ndarray,
    closing: np.ndarray,
    approach: np.ndarray,
    pad_length: float,
    floor_z: float,
) -> tuple[np.ndarray, float] | None:
    """The first collision-free TCP pose (and its back-off, m) for one grasp axis and
    approach direction, or None."""
    for frac in DEPTH_FRACTIONS:
        depth = frac * pad_length
        grasp = frame_from_axes(approach, closing, centre - depth * approach)
        steps = np.linspace(0.0, robot.backoff_m, APPROACH_CHECKS + 2)
        path = np.repeat(grasp[None], len(steps), axis=0)
        path[:, :3, 3] -= steps[:, None] * approach
        ends = path[[0, -1]]
        if np.min(hand.hand_lowest_z(ends)) < floor_z:
            continue
        if np.all(hand.hand_clear(path, CLEARANCE_M, stop_at_first=True)):
            return grasp, depth
    return None

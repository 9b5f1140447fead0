"""What a controller cycle looks like: its overlays as line segments in the world frame,
drawn the same way by the browser viewer (:mod:`dyngrasp.viewer`) and PyBullet's window
(:mod:`dyngrasp.sim.gui`).

The overlays (:data:`OVERLAYS`): the predicted path of the object, the ranked ("filtered")
grasps coloured by score, the chosen grasp with its pre-grasp, and the planned TCP path.
A grasp is drawn as an open two-finger hand in its TCP frame (z: the approach axis, y:
the closing axis): a stem along -z and a cross-bar along y with two fingers. Segments are
arrays (S, 2, 3) (m, world frame), colours RGB in [0, 1].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dyngrasp.geometry import quat_to_matrix


@dataclass(frozen=True)
class Overlay:
    """One overlay: its toggle's label and its colour (RGB in [0, 1]; the ranked grasps
    are coloured by score instead)."""

    label: str
    rgb: tuple[float, float, float]


#: The overlays by name, in the order the viewer lists their toggles.
OVERLAYS: dict[str, Overlay] = {
    "predicted": Overlay("predicted path", (0.1, 0.45, 0.95)),
    "grasps": Overlay("filtered grasps (by score)", (0.6, 0.6, 0.6)),
    "chosen": Overlay("chosen grasp", (0.95, 0.1, 0.75)),
    "planned": Overlay("planned path", (0.1, 0.75, 0.3)),
}
#: The pre-grasp of the chosen grasp: the chosen colour, dimmed by this factor.
PREGRASP_DIM = 0.55
#: The hand glyph's size (m): the stem's length, the cross-bar's half width, the fingers'.
STEM_M, HALF_WIDTH_M, FINGER_M = 0.04, 0.03, 0.03

_GLYPH = np.array(
    [
        [[0, 0, -STEM_M - FINGER_M], [0, 0, -FINGER_M]],
        [[0, -HALF_WIDTH_M, -FINGER_M], [0, HALF_WIDTH_M, -FINGER_M]],
        [[0, -HALF_WIDTH_M, -FINGER_M], [0, -HALF_WIDTH_M, 0]],
        [[0, HALF_WIDTH_M, -FINGER_M], [0, HALF_WIDTH_M, 0]],
    ]
)
"""The hand glyph's segments (4, 2, 3) in the TCP frame: the fingertips at z = 0."""


def hand_segments(tcp: np.ndarray) -> np.ndarray:
    """Hand glyphs at TCP poses ``tcp``: pose rows (N, 7) or transforms (N, 4, 4); returns
    segments (N * 4, 2, 3)."""
    tcp = np.asarray(tcp, float)
    if tcp.shape[-1] == 7:
        rot, pos = quat_to_matrix(tcp[:, 3:]), tcp[:, :3]
    else:
        rot, pos = tcp[:, :3, :3], tcp[:, :3, 3]
    pts = np.einsum("nij,skj->nski", rot, _GLYPH) + pos[:, None, None, :]
    return pts.reshape(-1, 2, 3)


def path_segments(points: np.ndarray) -> np.ndarray:
    """A polyline through ``points`` (N, 3) as segments (N - 1, 2, 3); none for N < 2."""
    points = np.asarray(points, float).reshape(-1, 3)
    points = points[np.all(np.isfinite(points), axis=1)]
    if len(points) < 2:
        return np.zeros((0, 2, 3))
    return np.stack([points[:-1], points[1:]], axis=1)


def score_colours(scores: np.ndarray) -> np.ndarray:
    """RGB (N, 3) for ``scores`` (N,): red for the lowest through yellow to green for the
    highest of them; ranked order (best first) where the scores are missing (NaN)."""
    s = np.asarray(scores, float).reshape(-1)
    if s.size == 0:
        return np.zeros((0, 3))
    if not np.all(np.isfinite(s)):
        s = -np.arange(s.size, dtype=float)
    span = s.max() - s.min()
    f = (s - s.min()) / span if span > 0 else np.ones_like(s)
    return np.stack([np.clip(2 - 2 * f, 0, 1), np.clip(2 * f, 0, 1), np.full_like(f, 0.1)], 1)


def grasp_segments(tcp: np.ndarray, scores: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The ranked grasps at TCP pose rows ``tcp`` (N, 7) coloured by ``scores`` (N,):
    (segments (N * 4, 2, 3), RGB per segment (N * 4, 3))."""
    n_seg = len(_GLYPH)
    return hand_segments(tcp), np.repeat(score_colours(scores), n_seg, axis=0)


def chosen_segments(grasp: np.ndarray, pregrasp: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The chosen grasp and its pre-grasp (transforms (4, 4), NaN: none) with the line
    between them: (segments (S, 2, 3), RGB per segment (S, 3))."""
    if not (np.all(np.isfinite(grasp)) and np.all(np.isfinite(pregrasp))):
        return np.zeros((0, 2, 3)), np.zeros((0, 3))
    rgb = np.array(OVERLAYS["chosen"].rgb)
    g, pre = hand_segments(np.asarray(grasp)[None]), hand_segments(np.asarray(pregrasp)[None])
    link = np.array([[pregrasp[:3, 3], grasp[:3, 3]]])
    segs = np.concatenate([g, pre, link])
    colours = np.concatenate(
        [np.tile(rgb, (len(g), 1)), np.tile(PREGRASP_DIM * rgb, (len(pre) + 1, 1))]
    )
    return segs, colours

"""The collision model fitted to a URDF's meshes: every mesh point inside a fitted primitive,
fits not much larger than the meshes, the same text each time, and the Panda's covers the
planner can use."""

import xml.etree.ElementTree as ET
from itertools import combinations
from pathlib import Path

import numpy as np
import pytest

from dyngrasp.geometry import rpy_to_matrix
from dyngrasp.planning.spheres import robot_shapes
from dyngrasp.robots import get_robot
from dyngrasp.robots.collision_model import (
    fit_mesh,
    fitted_model,
    load_mesh,
    needs_fitting,
    smallest_circle,
)
from dyngrasp.robots.registry import panda_urdf_path

PANDA_MESHES = sorted((panda_urdf_path().parent / "meshes" / "collision").glob("*.obj"))


def _inside(shape, pts, tol=1e-9):
    local = (pts - np.array(shape.xyz)) @ rpy_to_matrix(np.array(shape.rpy))
    if shape.kind == "box":
        return np.all(np.abs(local) <= 0.5 * np.array(shape.size) + tol, axis=1)
    r, length = shape.size
    return (np.hypot(local[:, 0], local[:, 1]) <= r + tol) & (
        np.abs(local[:, 2]) <= length / 2 + tol
    )


def test_smallest_circle_is_the_smallest_through_two_or_three_points():
    rng = np.random.default_rng(0)
    for _ in range(5):
        pts = rng.normal(size=(9, 2))
        centre, r = smallest_circle(pts)
        assert np.all(np.linalg.norm(pts - centre, axis=1) <= r + 1e-12)
        # Brute force: the smallest circle over pairs (diameter) and triples that covers all.
        best = np.inf
        for a, b in combinations(pts, 2):
            c = 0.5 * (a + b)
            rr = np.linalg.norm(pts - c, axis=1).max()
            best = min(best, rr)
        for a, b, c in combinations(pts, 3):
            m = np.array([b - a, c - a])
            if abs(np.linalg.det(m)) < 1e-12:
                continue
            rhs = 0.5 * np.array([b @ b - a @ a, c @ c - a @ a])
            o = np.linalg.solve(m, rhs)
            best = min(best, np.linalg.norm(pts - o, axis=1).max())
        assert r == pytest.approx(best, rel=1e-9)


@pytest.mark.parametrize("path", PANDA_MESHES, ids=lambda p: p.stem)
def test_fitted_primitives_contain_every_point_of_the_mesh(path: Path):
    vertices, faces = load_mesh(path)
    fits = fit_mesh(vertices, faces)
    assert 1 <= len(fits) <= 4
    # The vertices and points spread over every triangle.
    rng = np.random.default_rng(1)
    w = rng.dirichlet(np.ones(3), size=(len(faces), 8))
    surface = np.einsum("fkj,fjd->fkd", w, vertices[faces]).reshape(-1, 3)
    pts = np.vstack([vertices, surface])
    covered = np.zeros(len(pts), bool)
    for f in fits:
        covered |= _inside(f.shape, pts)
    assert covered.all()
    from scipy.spatial import ConvexHull

    assert sum(f.volume for f in fits) < 2.0 * ConvexHull(vertices).volume


def test_the_fitted_panda_is_deterministic_and_made_of_primitives():
    a, b = fitted_model(panda_urdf_path()), fitted_model(panda_urdf_path())
    assert a.text == b.text
    collisions = list(ET.fromstring(a.text).iter("collision"))
    assert collisions and not any(c.find("geometry/mesh") is not None for c in collisions)
    assert needs_fitting(panda_urdf_path())
    spec = get_robot("panda")
    assert not needs_fitting(spec.urdf_path)
    shapes = robot_shapes(spec)
    fingers = [s for s in shapes if s.link in ("panda_leftfinger", "panda_rightfinger")]
    assert len(fingers) == 2 and all(s.kind == "box" for s in fingers)
    assert {s.link for s in shapes} >= {f"panda_link{i}" for i in range(8)} | {"panda_hand"}


def test_a_sphere_becomes_the_cylinder_around_it(tmp_path):
    urdf = tmp_path / "ball.urdf"
    urdf.write_text(
        '<robot name="b"><link name="a"><collision><origin xyz="0 0 0.5"/>'
        '<geometry><sphere radius="0.1"/></geometry></collision></link></robot>'
    )
    text = fitted_model(urdf).text
    assert '<cylinder radius="0.1" length="0.2"' in text and 'xyz="0 0 0.5"' in text

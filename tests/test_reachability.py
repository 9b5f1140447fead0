"""Reachability maps: grid coordinates, labels, signed distance, lookup, ranking, build."""

from __future__ import annotations

import json

import numpy as np
import pytest

from dyngrasp.errors import DyngraspError
from dyngrasp.grasps.grasp_set import GraspSet, backoff
from dyngrasp.reachability import (
    MAP_DIR,
    ReachabilityMap,
    ReachGrid,
    bench_reachability,
    build_reachability,
    grasp_reachability,
    label_poses,
    plot_reachability,
    rank_grasps,
)
from dyngrasp.reachability.bench import roc_auc
from dyngrasp.reachability.grid import (
    GRIDS,
    QUICK_GRIDS,
    pose_coordinates,
    poses_from_coordinates,
    ray_poses,
    sample_workspace_poses,
)
from dyngrasp.reachability.label import Labeller, roll_sign
from dyngrasp.reachability.sdf import quantise, signed_distance
from dyngrasp.robots import fk, get_robot, solve_ik


@pytest.fixture(scope="module", autouse=True)
def _cache(tmp_path_factory):
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("DYNGRASP_CACHE", str(tmp_path_factory.mktemp("cache")))
        yield


@pytest.fixture(scope="module")
def quick_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("maps")


@pytest.fixture(scope="module")
def quick_stats(quick_dir):
    return {
        r: build_reachability(r, quick=True, progress=False, out_dir=quick_dir)
        for r in ("ur5", "mico")
    }


@pytest.fixture(scope="module")
def ur5_map(quick_stats, quick_dir):
    return ReachabilityMap.load("ur5", quick_dir)


def _off_pole(grid: ReachGrid, poses: np.ndarray) -> np.ndarray:
    e = pose_coordinates(poses)[4]
    return (e > 1e-6) & (e < np.pi - 1e-6)


# ---------------------------------------------------------------------- coordinates
def test_coordinates_round_trip_and_poles():
    poses = sample_workspace_poses(GRIDS["ur5"], 500, np.random.default_rng(0))
    assert np.allclose(poses_from_coordinates(*pose_coordinates(poses)), poses, atol=1e-12)
    for elevation in (0.0, np.pi):
        t = poses_from_coordinates([0.4, 0.6], 0.2, [0.3, -2.0], [1.0, 3.0], elevation, [0.5, -1])
        c = pose_coordinates(t)
        assert np.allclose(c[5], 0.0)
        assert np.allclose(poses_from_coordinates(*c), t, atol=1e-12)


def test_labels_are_invariant_to_base_rotation_and_match_direct_ik():
    spec = get_robot("ur5")
    poses = sample_workspace_poses(GRIDS["ur5"], 150, np.random.default_rng(1))
    lab = Labeller(spec)
    try:
        ours = lab.poses(poses, 0)
        turn = np.eye(4)
        turn[:2, :2] = [[np.cos(1.1), -np.sin(1.1)], [np.sin(1.1), np.cos(1.1)]]
        assert np.array_equal(lab.poses(turn @ poses, 0), ours)
        direct = np.array([len(s) > 0 and lab.scene.free(s).any() for s in solve_ik(spec, poses)])
        assert np.array_equal(ours, direct)
        assert 0.1 < ours.mean() < 0.9
    finally:
        lab.close()


@pytest.mark.parametrize("robot", ["ur5", "mico"])
def test_pruning_roll_independent_collisions_keeps_labels(robot):
    spec = get_robot(robot)
    g = ReachGrid(0.1, 8, 0.0, 0.05, 4, 12, 7, 12)
    rays = ray_poses(g, np.array([2, 3]), np.array([1, 1])).reshape(-1, 4, 4)
    lab = Labeller(spec)
    try:
        assert lab._fixed_links is not None and -1 in lab._fixed_links
        pruned = lab.rays(rays, g.axis("roll"), 0)
        checks = lab.checks
        lab._fixed_links = None
        lab.checks = 0
        full = lab.rays(rays, g.axis("roll"), 0)
        assert np.array_equal(pruned, full)
        assert checks <= lab.checks
    finally:
        lab.close()


@pytest.mark.parametrize("robot,sign", [("ur5", 1), ("mico", -1)])
def test_roll_turns_the_last_joint(robot, sign):
    """Turning the last joint by ``sign * g`` turns the TCP by ``g`` about its own z (the
    labeller turns the wrist for the roll axis so), the other sign does not."""
    spec = get_robot(robot)
    assert roll_sign(spec) == sign
    rng = np.random.default_rng(11)
    lo = np.where(spec.continuous, -np.pi, spec.lower)
    hi = np.where(spec.continuous, np.pi, spec.upper)
    q = rng.uniform(lo, hi, (20, spec.dof))
    g = rng.uniform(0.2, np.pi - 0.2, 20) * rng.choice([-1, 1], 20)
    turn = np.tile(np.eye(4), (20, 1, 1))
    turn[:, 0, 0], turn[:, 0, 1] = np.cos(g), -np.sin(g)
    turn[:, 1, 0], turn[:, 1, 1] = np.sin(g), np.cos(g)
    for s, holds in ((sign, True), (-sign, False)):
        turned = q.copy()
        turned[:, -1] += s * g
        err = np.abs(fk(spec, turned) - fk(spec, q) @ turn).max(axis=(1, 2))
        assert np.all(err < 1e-9) if holds else np.all(err > 1e-3)


def test_home_pose_is_reachable():
    spec = get_robot("ur5")
    assert label_poses(spec, fk(spec, spec.home)[None])[0]


# ---------------------------------------------------------------------- signed distance
def test_sdf_sign_matches_labels_and_wraps_the_periodic_axes():
    g = ReachGrid(0.1, 4, 0.0, 0.1, 4, 12, 7, 8)
    labels = np.zeros(g.shape, bool)
    labels[1:3, 1:3, 0, 3, 0] = True  # a blob on the azimuth and roll seams
    labels[1:3, 1:3, 0, 3, 1] = True
    sdf = signed_distance(labels, g)
    assert np.array_equal(sdf > 0, labels)
    assert np.all(sdf != 0)
    # Equal distances on both sides of the azimuth seam, and of the roll blob.
    assert np.allclose(sdf[1, 1, 1], sdf[1, 1, -1])
    assert np.allclose(sdf[1, 1, :, :, 2], sdf[1, 1, :, :, -1])
    q, scale = quantise(sdf)
    assert q.dtype == np.int8 and np.array_equal(q > 0, labels)
    assert np.abs(q * scale - np.clip(sdf, -127 * scale, None)).max() <= scale / 2 + 1e-9


def test_sdf_continues_across_the_poles():
    g = ReachGrid(0.1, 3, 0.0, 0.1, 3, 8, 5, 4)
    labels = np.zeros(g.shape, bool)
    labels[1, 1, 0, 1, 0] = True  # just off the pole elevation = 0
    sdf = signed_distance(labels, g)
    # The cell at azimuth + pi, roll + pi, same elevation, is as far through the pole
    # (2 elevation steps) as the cell two steps up the same meridian.
    far_side = sdf[1, 1, 4, 1, 2]
    same_side = sdf[1, 1, 0, 3, 0]
    assert np.isclose(far_side, same_side)


def test_shipped_map_signs_match_labels(ur5_map):
    assert np.array_equal(ur5_map.sdf > 0, ur5_map.labels)


# ---------------------------------------------------------------------- lookup
def test_interpolation_exact_at_grid_points(ur5_map):
    poses = ur5_map.cell_poses()
    v = ur5_map.value(poses)
    want = ur5_map.sdf.reshape(-1) * ur5_map.scale
    off = _off_pole(ur5_map.grid, poses)
    assert np.allclose(v[off], want[off], atol=1e-6)


@pytest.fixture(scope="module")
def random_map():
    """A map with a random field: every interpolation weight shows in the values."""
    g = ReachGrid(0.1, 5, 0.0, 0.1, 4, 8, 5, 6)
    sdf = np.random.default_rng(7).integers(-127, 128, size=g.shape).astype(np.int8)
    return ReachabilityMap("test", g, sdf, 0.01)


def test_interpolation_exact_at_random_grid_points(random_map):
    poses = random_map.cell_poses()
    off = _off_pole(random_map.grid, poses)
    want = random_map.sdf.reshape(-1) * random_map.scale
    assert np.allclose(random_map.value(poses)[off], want[off], atol=1e-6)


@pytest.mark.parametrize("axis", ["azimuth", "roll"])
def test_periodic_angles_wrap_not_clamp(random_map, axis):
    g = random_map.grid
    eps = 1e-7
    r, z = np.meshgrid(g.axis("r")[1:], g.axis("z"), indexing="ij")
    e = g.axis("elevation")[1] + 0.1

    def value(angle: float) -> np.ndarray:
        kw = {"azimuth": 0.3, "roll": 0.2, axis: angle}
        return random_map.value(poses_from_coordinates(r, z, 0.4, kw["azimuth"], e, kw["roll"]))

    assert np.allclose(value(np.pi - eps), value(-np.pi + eps), atol=1e-4)
    step = 2 * np.pi / (g.n_azimuth if axis == "azimuth" else g.n_roll)
    last, first = value(np.pi - step), value(-np.pi)
    assert not np.allclose(last, first)
    # Halfway across the seam: the mean of the last and the first grid value.
    assert np.allclose(value(np.pi - step / 2), 0.5 * (last + first), atol=1e-6)
    assert np.allclose(value(3 * np.pi - step / 2), value(np.pi - step / 2), atol=1e-6)


def test_world_yaw_seam_and_base_rotation(ur5_map):
    poses = sample_workspace_poses(ur5_map.grid, 200, np.random.default_rng(3))
    v = ur5_map.value(poses)
    for angle in (np.pi - 1e-9, -np.pi + 1e-9, 2.0):
        turn = np.eye(4)
        turn[:2, :2] = [[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]]
        assert np.allclose(ur5_map.value(turn @ poses), v, atol=1e-6)


def test_lookup_shapes_and_outside_the_grid(ur5_map):
    poses = sample_workspace_poses(ur5_map.grid, 7, np.random.default_rng(4))
    assert ur5_map.value(poses).shape == (7,)
    assert ur5_map.value(poses[0]).shape == (1,)
    assert ur5_map.value(np.zeros((0, 4, 4))).shape == (0,)
    assert ur5_map.value(poses.reshape(7, 1, 4, 4)).shape == (7,)
    edge = poses_from_coordinates(ur5_map.grid.r_max, 0.3, 0.5, 0.2, 1.0, 0.1)
    far = poses_from_coordinates(ur5_map.grid.r_max + 0.5, 0.3, 0.5, 0.2, 1.0, 0.1)
    assert np.isclose(ur5_map.value(far)[0], ur5_map.value(edge)[0] - 0.5)
    below = poses_from_coordinates(0.4, -0.2, 0.5, 0.2, 1.0, 0.1)
    floor = poses_from_coordinates(0.4, 0.0, 0.5, 0.2, 1.0, 0.1)
    assert np.isclose(ur5_map.value(below)[0], ur5_map.value(floor)[0] - 0.2)


def test_missing_map_names_the_build_command(tmp_path):
    with pytest.raises(DyngraspError, match="dyngrasp build all --robot ur5"):
        ReachabilityMap.load("ur5", tmp_path)


# ---------------------------------------------------------------------- ranking
def test_rank_returns_one_value_per_grasp(ur5_map):
    rng = np.random.default_rng(5)
    n = 12
    g = sample_workspace_poses(ReachGrid(0.03, 3, -0.05, 0.05, 3, 8, 5, 4), n, rng)
    g[:, :3, 3] *= 0.3
    grasps = GraspSet("cube", "ur5", g, backoff(g, 0.075), np.full(n, np.nan), np.zeros(n))
    pose = np.eye(4)
    pose[:3, 3] = [0.5, 0.1, 0.05]
    v = grasp_reachability(ur5_map, grasps, pose)
    assert v.shape == (n,)
    want = np.minimum(ur5_map.value(pose @ g), ur5_map.value(pose @ grasps.pregrasps))
    assert np.allclose(v, want)
    order = rank_grasps(ur5_map, grasps, pose, k=5)
    assert len(order) == 5 and np.all(np.diff(v[order]) <= 0)
    empty = grasps.subset(np.zeros(0, int))
    assert grasp_reachability(ur5_map, empty, pose).shape == (0,)


def test_roc_auc():
    assert roc_auc(np.array([0.1, 0.4, 0.35, 0.8]), np.array([0, 0, 1, 1], bool)) == 0.75
    assert roc_auc(np.array([1.0, 1.0]), np.array([0, 1], bool)) == 0.5


# ---------------------------------------------------------------------- build and bench
def test_quick_build_end_to_end(quick_stats, quick_dir, tmp_path):
    for robot, st in quick_stats.items():
        assert st["cells"] > 0 and 0.05 < st["reachable_fraction"] < 0.95
        meta = json.loads((quick_dir / f"{robot}.json").read_text())
        m = ReachabilityMap.load(robot, quick_dir)
        assert m.grid.shape == m.sdf.shape == m.labels.shape
        # The sidecar records what was built: the coarse grid, the build's seed and IK,
        # and the labels' statistics.
        assert meta["quick"] is True and meta["seed"] == 0 and meta["version"] == 1
        assert ReachGrid.from_dict(meta["grid"]) == m.grid == QUICK_GRIDS[robot] != GRIDS[robot]
        assert meta["cells"] == st["cells"] == m.grid.size
        assert meta["reachable_fraction"] == st["reachable_fraction"] == m.labels.mean()
        assert meta["angle_scale_m"] == 0.15
        want_ik = "analytic" if robot == "ur5" else "damped least squares"
        assert meta["ik"]["method"].startswith(want_ik)
    # Resumed from the checkpoints: no chunk relabelled, identical map.
    again = build_reachability("ur5", quick=True, progress=False, out_dir=tmp_path)
    assert again["chunks_resumed"] == again["chunks"]
    a = ReachabilityMap.load("ur5", tmp_path)
    b = ReachabilityMap.load("ur5", quick_dir)
    assert np.array_equal(a.labels, b.labels) and np.array_equal(a.sdf, b.sdf)


def test_quick_bench_and_plot(ur5_map, tmp_path):
    r = bench_reachability("ur5", n_poses=300, n_object_poses=10, reach_map=ur5_map)
    assert (r["n_poses"], r["n_object_poses"], r["map_cells"]) == (300, 10, ur5_map.grid.size)
    assert r["auc"] > 0.8 and r["auc_conveyor"] > 0.8
    # Ranking by the map picks grasps IK reaches more often than picking at random.
    assert r["top10_ik_rate"] > r["random10_ik_rate"]
    assert r["top10_ik_rate"] >= 0.9
    out = plot_reachability("ur5", tmp_path / "slice.png", z=0.2, reach_map=ur5_map, check=30)
    assert (tmp_path / "slice.png").stat().st_size > 1000
    # The map's sign agrees with collision-free IK at most of the slice's checked points.
    assert out["check_agreement"] >= 0.8
    assert 0 < out["reachable_area_fraction"] < 1
    with pytest.raises(DyngraspError):
        plot_reachability("ur5", tmp_path / "x.png", orientation="sideways", reach_map=ur5_map)


# ---------------------------------------------------------------------- shipped maps
@pytest.mark.parametrize("robot", ["ur5", "mico"])
def test_shipped_maps(robot):
    """The maps ship with the package (data/reachability): a missing one fails here."""
    assert (MAP_DIR / f"{robot}.npz").exists()
    m = ReachabilityMap.load(robot)
    spec = get_robot(robot)
    assert m.grid == GRIDS[robot]
    assert not m.meta["quick"]
    assert m.value(fk(spec, spec.home)[None])[0] > 0
    assert m.value(poses_from_coordinates(3.0, 0.3, 0.0, 0.0, 1.5, 0.0))[0] < 0

import time

import numpy as np
import pytest

from dyngrasp.grasps.geometric import geometric_grasps
from dyngrasp.motions import ConveyorMotion, sample_tasks
from dyngrasp.objects.models import object_model
from dyngrasp.planning.bench import place_target, plan_change, pregrasp_goal, scene_for_task
from dyngrasp.planning.collision import EDGE_STEP_RAD, EdgeChecker, edge_configurations
from dyngrasp.planning.path_retime import retime_path, trajectory_free
from dyngrasp.planning.planner import SeededPlanner
from dyngrasp.planning.shortcut import path_length, shortcut
from dyngrasp.robots import get_robot

UR5 = get_robot("ur5")
#: Penetration (m) tolerated when re-checking 5x finer than the planner's edges: the
#: planner validates its paths on a grid twice as fine as EDGE_STEP_RAD, and contacts
#: missed between those points are grazing ones.
GRAZE_M = 0.002


def dense_free(scene, path, step=EDGE_STEP_RAD / 5, margin=GRAZE_M) -> bool:
    """Every edge re-checked ``step`` apart, tolerating ``margin`` m of penetration."""
    old = scene.margin
    scene.margin = margin
    try:
        for a, b in zip(path[:-1], path[1:], strict=True):
            n = int(np.ceil(np.max(np.abs(b - a)) / step)) + 1
            if not scene.free(a + np.linspace(0, 1, n)[:, None] * (b - a)).all():
                return False
        return True
    finally:
        scene.margin = old


def validation_grid_free(scene, path) -> bool:
    """Strictly free on the grid the planner validates (EDGE_STEP_RAD / 2)."""
    for a, b in zip(path[:-1], path[1:], strict=True):
        q = np.vstack([edge_configurations(a, b, EDGE_STEP_RAD, r) for r in (1, 2)])
        if not scene.free(q).all():
            return False
    return True


@pytest.fixture(scope="module")
def slab_problem():
    """A UR5 slab scene with a pre-grasp goal whose straight edge from home hits the slab."""
    rng = np.random.default_rng(0)
    for task in sample_tasks("ur5", "slab", ["cube", "sugar_box"], 6, 0):
        scene = scene_for_task(task, UR5)
        motion = ConveyorMotion(task)
        pre = geometric_grasps(object_model(task.object, "primitive"), UR5).pregrasps
        for t in np.linspace(0.1, 0.9, 5) * motion.duration:
            pose = place_target(scene, task, motion, float(t))
            goal = pregrasp_goal(scene, UR5, pre, pose, UR5.home, rng)
            if goal is not None and not scene.edge_free(UR5.home, goal):
                yield scene, task, motion, float(t), goal, pre
                scene.close()
                return
        scene.close()
    pytest.fail("no slab-blocked problem found")


def test_slab_blocking_the_straight_line_is_planned_around(slab_problem):
    scene, *_, goal, _ = slab_problem
    res = SeededPlanner(scene, UR5, rng=1).plan(UR5.home, goal)
    assert res.success
    assert res.seeded_used == "none"
    assert res.iters > 0 and res.checks > 0 and res.time_s > 0
    path = res.path
    assert len(path) >= 3
    np.testing.assert_array_equal(path[0], UR5.home)
    np.testing.assert_array_equal(path[-1], goal)
    assert np.all(path >= UR5.lower) and np.all(path <= UR5.upper)
    assert validation_grid_free(scene, path)
    assert dense_free(scene, path)


def test_planning_is_deterministic_given_the_rng_seed(slab_problem):
    scene, *_, goal, _ = slab_problem
    a = SeededPlanner(scene, UR5, rng=7).plan(UR5.home, goal)
    b = SeededPlanner(scene, UR5, rng=7).plan(UR5.home, goal)
    np.testing.assert_array_equal(a.path, b.path)
    assert (a.iters, a.checks) == (b.iters, b.checks)


def test_a_plan_stops_at_its_budget_of_checks_and_says_so(slab_problem):
    scene, *_, goal, _ = slab_problem
    free = SeededPlanner(scene, UR5, rng=7).plan(UR5.home, goal)
    assert free.success and not free.capped
    # a budget the search does not reach changes nothing, draw for draw
    roomy = SeededPlanner(scene, UR5, rng=7, max_checks=free.checks + 1).plan(UR5.home, goal)
    np.testing.assert_array_equal(roomy.path, free.path)
    assert (roomy.iters, roomy.checks) == (free.iters, free.checks)
    # one that binds: the search stops after the iteration reaching it, unsolved
    tight = SeededPlanner(scene, UR5, rng=7, max_checks=5).plan(UR5.home, goal)
    assert tight.path is None and tight.capped
    assert tight.checks < free.checks and tight.iters <= 2


def test_a_plan_stops_at_its_wall_time_cap_and_says_so(slab_problem):
    """A wall-time cap already passed when the search starts (the measured clock's cap on
    a slow machine) ends the plan unsolved and capped; the search needs the tree here."""
    scene, *_, goal, _ = slab_problem
    late = SeededPlanner(scene, UR5, rng=7, max_time_s=0.0).plan(UR5.home, goal)
    assert late.path is None and late.capped


def test_a_plan_stops_at_its_deadline_and_a_later_one_changes_nothing(slab_problem):
    """``deadline`` (a ``perf_counter`` time) ends the search like the wall-time cap; one
    the search does not reach leaves the plan draw for draw as without it."""
    scene, *_, goal, _ = slab_problem
    free = SeededPlanner(scene, UR5, rng=7).plan(UR5.home, goal)
    later = SeededPlanner(scene, UR5, rng=7).plan(UR5.home, goal, deadline=time.perf_counter() + 60)
    np.testing.assert_array_equal(later.path, free.path)
    assert (later.iters, later.checks) == (free.iters, free.checks)
    passed = SeededPlanner(scene, UR5, rng=7).plan(UR5.home, goal, deadline=time.perf_counter())
    assert passed.path is None and passed.capped


def test_start_or_goal_in_collision_fails_fast(slab_problem):
    scene, *_, goal, _ = slab_problem
    bad = UR5.home.copy()
    bad[1] = 0.0  # the upper arm lies on the floor
    assert not scene.free(bad)[0]
    res = SeededPlanner(scene, UR5, rng=0).plan(bad, goal)
    assert res.path is None and res.seeded_used == "none" and res.iters == 0
    assert not res.capped


def _moved_goal(slab_problem, dt):
    scene, task, motion, t, goal, pre = slab_problem
    pose = place_target(scene, task, motion, t + dt)
    moved = pregrasp_goal(scene, UR5, pre, pose, goal, np.random.default_rng(0), True)
    assert moved is not None
    return moved


def _on_polyline(q, poly, tol=1e-6) -> bool:
    a, d = poly[:-1], np.diff(poly, axis=0)
    s = np.clip(np.einsum("ij,ij->i", q - a, d) / np.einsum("ij,ij->i", d, d), 0, 1)
    return float(np.min(np.linalg.norm(a + s[:, None] * d - q, axis=1))) < tol


def test_the_seed_is_used_not_ignored(slab_problem):
    """Mistake 4 of the original code: the seed was silently dropped. The previous path,
    retargeted to the moved goal, must be what the planner returns, without search."""
    scene, task, motion, t, goal, _ = slab_problem
    first = SeededPlanner(scene, UR5, rng=1).plan(UR5.home, goal)
    assert first.success and first.iters > 0
    moved = _moved_goal(slab_problem, 0.3)
    try:
        assert not scene.edge_free(UR5.home, moved)
        seeded = SeededPlanner(scene, UR5, rng=2).plan(UR5.home, moved, first.path)
        assert seeded.success and seeded.seeded_used == "retarget"
        assert seeded.iters == 0
        # Its waypoints lie on the previous path retargeted (last waypoint replaced by the
        # moved goal, or kept with the moved goal appended): shortcuts cut along its edges.
        replaced = np.vstack([first.path[:-1], moved])
        appended = np.vstack([first.path, moved])
        assert all(
            _on_polyline(q, replaced) or _on_polyline(q, appended) for q in seeded.path[1:-1]
        )
        assert validation_grid_free(scene, seeded.path)
        # Without seeding the same call searches from scratch, whatever it is given.
        iters = []
        for r in range(3):
            plain = SeededPlanner(scene, UR5, rng=10 + r, seeding=False)
            res = plain.plan(UR5.home, moved, first.path)
            assert res.success and res.seeded_used == "none" and res.iters > 0
            iters.append(res.iters)
            assert plan_change(first.path, res.path) >= plan_change(first.path, seeded.path)
    finally:
        place_target(scene, task, motion, t)


def test_an_invalidated_seed_initialises_the_trees(slab_problem):
    """A seed with a waypoint now in collision cannot be retargeted; its valid prefix and
    suffix become the trees, which the search bridges."""
    scene, *_, goal, _ = slab_problem
    first = SeededPlanner(scene, UR5, rng=1).plan(UR5.home, goal)
    bad = UR5.home.copy()
    bad[1] = 0.0
    seed = np.vstack([first.path[:-1], bad, first.path[-1:]])
    res = SeededPlanner(scene, UR5, rng=3).plan(UR5.home, goal, seed)
    assert res.success and res.seeded_used == "tree"
    assert validation_grid_free(scene, res.path)
    assert dense_free(scene, res.path)
    unseeded = SeededPlanner(scene, UR5, rng=3, seeding=False).plan(UR5.home, goal, seed)
    assert unseeded.seeded_used == "none"


def test_direct_edge_is_tried_first_and_used_when_free(slab_problem):
    scene, *_, goal, _ = slab_problem
    q = UR5.home + np.array([0.3, 0.0, 0.0, 0.0, 0.0, 0.2])
    assert scene.edge_free(UR5.home, q)
    res = SeededPlanner(scene, UR5, rng=0).plan(UR5.home, q, seed_path=np.stack([goal, q]))
    assert res.success and len(res.path) == 2 and res.seeded_used == "none"


def test_shortcut_never_collides_and_never_lengthens(slab_problem):
    scene, *_, goal, _ = slab_problem
    raw = SeededPlanner(scene, UR5, rng=4, shortcut_iters=0).plan(UR5.home, goal).path
    # A jagged but valid path: every edge split in three, the middle points pushed aside
    # where that stays free.
    rng = np.random.default_rng(0)
    chk = EdgeChecker(scene)
    pts = [raw[0]]
    for a, b in zip(raw[:-1], raw[1:], strict=True):
        for f in (1 / 3, 2 / 3, 1.0):
            q = a + f * (b - a)
            if f < 1.0:
                pushed = q + rng.normal(0, 0.15, UR5.dof)
                if chk.edge_free(pts[-1], pushed):
                    q = pushed
            if not chk.edge_free(pts[-1], q):
                q = a + f * (b - a)
            pts.append(q)
    jagged = np.array(pts)
    assert scene.path_free(jagged)
    for r in range(4):
        out = shortcut(jagged, scene, np.random.default_rng(r), iters=16)
        np.testing.assert_array_equal(out[0], jagged[0])
        np.testing.assert_array_equal(out[-1], jagged[-1])
        assert path_length(out) <= path_length(jagged) + 1e-9
        assert len(out) <= len(jagged)
        assert scene.path_free(out)
    a = shortcut(jagged, scene, np.random.default_rng(5), iters=16)
    b = shortcut(jagged, scene, np.random.default_rng(5), iters=16)
    np.testing.assert_array_equal(a, b)


def test_mico_plans_within_its_joint_limits():
    mico = get_robot("mico")
    task = sample_tasks("mico", "obstacles", ["cube"], 1, 0)[0]
    scene = scene_for_task(task, mico)
    try:
        motion = ConveyorMotion(task)
        pre = geometric_grasps(object_model("cube", "primitive"), mico).pregrasps
        rng = np.random.default_rng(0)
        pose = place_target(scene, task, motion, 0.5 * motion.duration)
        goal = pregrasp_goal(scene, mico, pre, pose, mico.home, rng)
        assert goal is not None
        res = SeededPlanner(scene, mico, rng=0).plan(mico.home, goal)
        assert res.success
        assert np.all(res.path >= mico.lower) and np.all(res.path <= mico.upper)
        assert validation_grid_free(scene, res.path)
    finally:
        scene.close()


def test_retiming_with_the_scene_keeps_the_blend_from_a_moving_arm_free(slab_problem):
    """Leaving the start at 90 % of the speed limits in random directions: the blend onto
    the planned detour may cut into the slab unless the scene checks it."""
    scene, *_, goal, _ = slab_problem
    path = SeededPlanner(scene, UR5, rng=1).plan(UR5.home, goal).path
    rng = np.random.default_rng(0)
    plain_hits = 0
    for _ in range(8):
        d = rng.normal(size=UR5.dof)
        v0 = 0.9 * d / np.max(np.abs(d) / UR5.max_velocity)
        plain_hits += not trajectory_free(scene, retime_path(0.0, path, v0, UR5))
        checked = retime_path(0.0, path, v0, UR5, scene=scene)
        assert trajectory_free(scene, checked)
        np.testing.assert_allclose(checked.velocities[0], v0, atol=1e-12)
        np.testing.assert_allclose(checked.positions[-1], goal, atol=1e-9)
    assert plain_hits >= 1


@pytest.mark.parametrize("robot", ["ur5", "mico"])
def test_obstacles_keep_their_clearance(robot):
    """A box beside the arm at home is a collision closer than the static clearance and
    free beyond it, whatever the arm link and box face involved."""
    from dyngrasp.bullet import pybullet as p
    from dyngrasp.planning.scene import STATIC_CLEARANCE_M, PlanningScene

    spec = get_robot(robot)
    size = np.array([0.05, 0.3, 0.3])
    for gap, free in ((0.6 * STATIC_CLEARANCE_M, False), (1.6 * STATIC_CLEARANCE_M, True)):
        scene = PlanningScene(spec)
        try:
            c = scene.client
            links = range(p.getNumJoints(scene.arm, physicsClientId=c))
            aabbs = [p.getAABB(scene.arm, k, physicsClientId=c) for k in links]
            lo, hi = min(aabbs, key=lambda b: -b[1][0])
            centre = np.array([hi[0] + size[0] / 2, (lo[1] + hi[1]) / 2, (lo[2] + hi[2]) / 2])
            # Place a plain copy of the box at the gap (measured), then swap in the obstacle.
            shape = p.createCollisionShape(
                p.GEOM_BOX, halfExtents=list(size / 2), physicsClientId=c
            )
            probe = p.createMultiBody(0, shape, basePosition=list(centre), physicsClientId=c)
            for _ in range(3):
                cps = p.getClosestPoints(scene.arm, probe, 1.0, physicsClientId=c)
                d = min(cp[8] for cp in cps)
                centre[0] += gap - d
                p.resetBasePositionAndOrientation(
                    probe, list(centre), (0, 0, 0, 1), physicsClientId=c
                )
            d = min(cp[8] for cp in p.getClosestPoints(scene.arm, probe, 1.0, physicsClientId=c))
            p.removeBody(probe, physicsClientId=c)
            assert abs(d - gap) < 1e-3
            scene.add_box(centre, (0, 0, 0, 1), size)
            assert bool(scene.free(spec.home)[0]) is free
        finally:
            scene.close()


def test_the_sphere_filter_leaves_plans_unchanged(slab_problem):
    """The filter only saves time: the same seed plans the same path with it or without."""
    from dyngrasp.planning.scene import PlanningScene

    scene, task, motion, t, goal, _ = slab_problem
    bare = scene_for_task(task, UR5)
    assert isinstance(bare, PlanningScene)
    bare.spheres = None
    try:
        place_target(bare, task, motion, t)
        a = SeededPlanner(scene, UR5, rng=4).plan(UR5.home, goal)
        b = SeededPlanner(bare, UR5, rng=4).plan(UR5.home, goal)
        assert a.success and b.success
        np.testing.assert_array_equal(a.path, b.path)
        assert a.checks == b.checks
    finally:
        bare.close()

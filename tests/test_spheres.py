"""The sphere filter of the planning scene: its covering and inner spheres, and that its
verdicts agree with the exact check wherever it gives one."""

import numpy as np
import pytest

from dyngrasp.geometry import Pose, pose_rows, yaw_quat
from dyngrasp.planning.scene import PlanningScene
from dyngrasp.planning.spheres import cover_box, cover_cylinder, inscribed
from dyngrasp.robots import get_robot


def _points_in(kind, size, n, rng):
    if kind == "box":
        return (rng.random((n, 3)) - 0.5) * np.asarray(size)
    r, length = size
    rho = r * np.sqrt(rng.random(n))
    phi = rng.uniform(0, 2 * np.pi, n)
    z = (rng.random(n) - 0.5) * length
    return np.column_stack([rho * np.cos(phi), rho * np.sin(phi), z])


def _inside(kind, size, pts, tol=1e-12):
    if kind == "box":
        return np.all(np.abs(pts) <= 0.5 * np.asarray(size) + tol, axis=1)
    r, length = size
    return (np.hypot(pts[:, 0], pts[:, 1]) <= r + tol) & (np.abs(pts[:, 2]) <= length / 2 + tol)


SHAPES = [
    ("cylinder", (0.05, 0.5)),
    ("cylinder", (0.04, 0.03)),  # flat: shorter than its radius
    ("cylinder", (0.075, 0.025)),  # flatter than half its radius
    ("box", (0.065, 0.09, 0.093)),
    ("box", (0.022, 0.008, 0.0375)),
]


@pytest.mark.parametrize("kind,size", SHAPES)
def test_covering_spheres_contain_the_shape(kind, size):
    rng = np.random.default_rng(0)
    pts = _points_in(kind, size, 5000, rng)
    centres, radii = cover_box(size) if kind == "box" else cover_cylinder(*size)
    d = np.linalg.norm(pts[:, None, :] - centres[None], axis=2)
    assert np.all(np.any(d <= radii[None], axis=1))


@pytest.mark.parametrize("kind,size", SHAPES)
def test_inner_spheres_lie_inside_the_shape(kind, size):
    rng = np.random.default_rng(1)
    centres, radii = inscribed(kind, size)
    # Points on each sphere's surface must be inside the shape.
    u = rng.normal(size=(400, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    for c, r in zip(centres, radii, strict=True):
        assert np.all(_inside(kind, size, c + r * u))


def _cluttered(spec, **kw):
    scene = PlanningScene(spec, **kw)
    scene.add_static("power_drill", Pose((0.45, 0.3, 0.094), tuple(yaw_quat(0.3))))
    scene.add_static("tomato_soup_can", Pose((0.3, -0.4, 0.051)))
    scene.add_box((0.5, 0.0, 0.5), (0, 0, 0, 1), (0.6, 0.3, 0.02))
    scene.set_target("mustard_bottle", Pose((0.5, -0.1, 0.14), tuple(yaw_quat(1.0))))
    scene.set_pad(np.array([0.5, -0.1, 0.03]))
    return scene


#: The fraction of free configurations the filter proves free, at least. None for the
#: Panda: the spheres covering its fitted link 6 (``robots.collision_model``) stand out
#: of the cylinders' flat ends by up to their radius (5 cm) and reach the hand's, 2-3 cm
#: away in every configuration, so every free Panda configuration goes to the exact check
#: (its collisions are still mostly proven).
PROVEN_FREE = {"ur5": 0.8, "mico": 0.8, "panda": None}


@pytest.mark.parametrize("robot", list(PROVEN_FREE))
@pytest.mark.parametrize("ignore_target", [False, True])
def test_sphere_verdicts_agree_with_the_exact_check(robot, ignore_target):
    """Proven free is free and proven in collision is in collision, exactly; and the
    filter decides many configurations, free and colliding alike."""
    spec = get_robot(robot)
    rng = np.random.default_rng(2)
    n = 3000
    q = np.clip(spec.home + rng.normal(0.0, 0.6, (n, spec.dof)), spec.lower, spec.upper)
    fast, exact = _cluttered(spec), _cluttered(spec, spheres=False)
    try:
        st = fast.status(q, ignore_target)
        free = exact.free(q, ignore_target)
        assert not np.any((st > 0) & ~free)
        assert not np.any((st < 0) & free)
        if PROVEN_FREE[robot] is not None:
            assert np.mean(st[free] > 0) > PROVEN_FREE[robot]
        assert np.mean(st[~free] < 0) > 0.5
        np.testing.assert_array_equal(fast.free(q, ignore_target), free)
    finally:
        fast.close()
        exact.close()


def test_a_tolerated_penetration_is_not_proven_a_collision():
    """With a margin, the inner spheres prove only penetrations deeper than it."""
    spec = get_robot("ur5")
    rng = np.random.default_rng(3)
    q = np.clip(spec.home + rng.normal(0.0, 0.6, (1500, spec.dof)), spec.lower, spec.upper)
    fast = _cluttered(spec, margin_m=0.01)
    exact = _cluttered(spec, spheres=False, margin_m=0.01)
    try:
        st = fast.status(q)
        free = exact.free(q)
        assert not np.any((st < 0) & free)
        assert not np.any((st > 0) & ~free)
    finally:
        fast.close()
        exact.close()


@pytest.mark.parametrize("margin_m", [None, 0.01])
def test_verdicts_when_asked_are_the_batch_verdicts_with_exact_checks_only_when_asked(margin_m):
    """``free_when_asked`` answers each configuration as ``free`` does (at the margin it was
    made with, whatever the scene's margin when asked), and runs the exact check only on
    undecided configurations that are asked for, once each."""
    spec = get_robot("ur5")
    rng = np.random.default_rng(4)
    q = np.clip(spec.home + rng.normal(0.0, 0.6, (400, spec.dof)), spec.lower, spec.upper)
    scene = _cluttered(spec)
    try:
        with scene._at_margin(margin_m):
            undecided = scene.status(q) == 0
        expected = scene.free(q, margin_m=margin_m)
        exact = []
        original = scene._exact_free
        scene._exact_free = lambda x, ignore: exact.append(x) or original(x, ignore)
        lazy = scene.free_when_asked(q, margin_m=margin_m)
        assert len(lazy) == len(q) and not exact
        asked = np.arange(0, len(q), 3)
        with scene._at_margin(0.05):  # the scene's margin when asked does not matter
            got = [lazy[i] for i in asked] + [lazy[i] for i in asked]
        np.testing.assert_array_equal(got, np.tile(expected[asked], 2))
        assert len(exact) == np.count_nonzero(undecided[asked]) > 0
    finally:
        scene.close()


def test_bisection_order_is_coarse_to_fine_permutation():
    from dyngrasp.planning.compiled import bisection_order

    for n in range(1, 70):
        order = bisection_order(n)
        assert sorted(order.tolist()) == list(range(1, n + 1))
        assert order[0] == n
        if n >= 2:
            assert order[1] == n // 2
        # Each index comes after the coarser midpoints that bracket it.
        pos = {int(k): i for i, k in enumerate(order)}
        for k in range(1, n):
            lo, hi = 0, n
            while True:
                mid = (lo + hi) // 2
                if mid == k:
                    break
                assert pos[mid] < pos[k]
                lo, hi = (lo, mid) if k < mid else (mid, hi)


@pytest.mark.parametrize("robot", ["ur5", "mico"])
@pytest.mark.parametrize("spheres", [True, False])
def test_compiled_edge_check_matches_its_configurations(robot, spheres):
    """The compiled edge check says free exactly when every configuration of
    ``edge_configurations`` is, and in collision after checking up to the first that is
    not (bisection order), with or without the sphere filter."""
    from dyngrasp.planning.collision import edge_configurations

    spec = get_robot(robot)
    rng = np.random.default_rng(3)
    scene = _cluttered(spec, spheres=spheres)
    try:
        seen = {True: 0, False: 0}
        for _ in range(150):
            a = np.clip(spec.home + rng.normal(0.0, 0.5, spec.dof), spec.lower, spec.upper)
            b = np.clip(a + rng.normal(0.0, 0.4, spec.dof), spec.lower, spec.upper)
            for refine in (1, 2):
                q = edge_configurations(a, b, refine=refine)
                flags = scene.free(q)
                ok, checked = scene.edge_all_free(a, b, refine=refine)
                assert ok == bool(flags.all())
                assert checked == (len(q) if ok else int(np.argmin(flags)) + 1)
                seen[ok] += 1
        assert min(seen.values()) > 20
    finally:
        scene.close()


@pytest.mark.parametrize("robot", ["ur5", "mico"])
def test_moving_the_target_moves_its_primitives(robot):
    """The filter's copy of the target follows ``set_target`` (moves are written in
    place, a new object replaces the old one's primitives)."""
    from dyngrasp.robots import fk

    spec = get_robot(robot)
    scene = PlanningScene(spec)
    try:
        home = spec.home[None]
        frame = fk(spec, spec.home)
        tcp = frame[:3, 3] - 0.08 * frame[:3, 2]  # behind the TCP: in the hand
        away = Pose((float(tcp[0]), float(tcp[1]), float(tcp[2]) + 1.0))
        for name in ("cube", "mustard_bottle"):
            scene.set_target(name, Pose(tuple(map(float, tcp))))
            assert not scene.free(home)[0] and scene.status(home)[0] < 1
            scene.set_target(name, away)
            assert scene.free(home)[0] and scene.status(home)[0] == 1
            scene.set_target(name, Pose(tuple(map(float, tcp))))
            assert scene.status(home)[0] < 1
    finally:
        scene.close()


def _moving_case(spec, n: int, seed: int):
    """``n`` random configurations near home and target poses (with pad centres under
    them) scattered in front of the robot: (q (n, dof), poses, pads (n, 3))."""
    rng = np.random.default_rng(seed)
    q = spec.home + rng.normal(0.0, 0.6, (n, spec.dof))
    centre = np.array([0.45, 0.0, 0.12]) if spec.name == "ur5" else np.array([0.3, 0.0, 0.1])
    poses = [
        Pose(tuple(centre + rng.normal(0.0, 0.12, 3)), tuple(yaw_quat(rng.uniform(-3, 3))))
        for _ in range(n)
    ]
    pads = np.array([x.position for x in poses]) - [0.0, 0.0, 0.1]
    return q, poses, pads


@pytest.mark.parametrize(("robot", "kind"), [("ur5", "mesh"), ("mico", "primitive")])
def test_free_moving_agrees_with_placing_and_checking_one_at_a_time(robot, kind):
    """The batched check of a moving target and pad gives every configuration the verdict
    of placing them and checking that configuration alone, the sphere filter deciding
    most and the exact check the rest."""
    from dyngrasp.motions import sample_task
    from dyngrasp.planning.scene import scene_for_task

    spec = get_robot(robot)
    scene = scene_for_task(sample_task(robot, "obstacles", "mustard_bottle", 0, 0), spec)
    scene.object_kind = kind
    n = 60
    q, poses, pads = _moving_case(spec, n, 3)
    scene.set_target("mustard_bottle", poses[0])
    for ignore in (False, True):
        batched = scene.free_moving(q, "mustard_bottle", poses, pads, ignore_target=ignore)
        single = []
        for x, pose, pad in zip(q, poses, pads, strict=True):
            scene.set_target("mustard_bottle", pose)
            scene.set_pad(pad)
            single.append(scene.free(x, ignore_target=ignore)[0])
        np.testing.assert_array_equal(batched, single)
        assert 0 < batched.sum() < n  # the case has both verdicts
        rows = pose_rows(poses)  # the poses as rows answer the same
        np.testing.assert_array_equal(
            scene.free_moving(q, "mustard_bottle", rows, pads, ignore_target=ignore), single
        )
    scene.close()


@pytest.mark.parametrize("robot", ["ur5", "mico"])
def test_a_released_scene_answers_the_next_task_as_a_fresh_one(robot):
    """A scene given back after an obstacles task (target placed, pad moved) and taken
    for a slab task gives the same verdicts as a scene built for the slab task, on
    random configurations with the target and pad on the slab's path."""
    from dyngrasp.motions import ConveyorMotion, sample_tasks, slab_pose
    from dyngrasp.planning import scene as scene_mod

    spec = get_robot(robot)
    first = sample_tasks(robot, "obstacles", ["mustard_bottle"], 1, 3)[0]
    second = sample_tasks(robot, "slab", ["sugar_box"], 1, 4)[0]
    used = scene_mod.scene_for_task(first, spec)
    used.set_target("mustard_bottle", Pose((0.4, 0.1, 0.1)))
    used.set_pad(np.array([0.4, 0.1, 0.0]))
    scene_mod.release_scene(used)
    reused = scene_mod.scene_for_task(second, get_robot(robot))
    fresh = scene_mod.PlanningScene(spec)
    try:
        assert reused is used and reused.checks == 0 and len(reused.statics) == 1
        fresh.add_box(*slab_pose(second))
        rng = np.random.default_rng(5)
        q = rng.uniform(spec.lower, spec.upper, size=(300, spec.dof))
        motion = ConveyorMotion(second)
        for t in (0.2, 0.6):
            pad = motion.position(np.array([t * motion.duration]))[0]
            pose = Pose(tuple(pad + [0.0, 0.0, 0.08]), tuple(yaw_quat(0.3)))
            for s in (reused, fresh):
                s.set_target("sugar_box", pose)
                s.set_pad(pad)
            np.testing.assert_array_equal(reused.free(q), fresh.free(q))
            np.testing.assert_array_equal(
                reused.free(q, ignore_target=True), fresh.free(q, ignore_target=True)
            )
    finally:
        fresh.close()
        scene_mod.release_scene(reused)


def test_released_scenes_are_kept_one_per_robot_model(tmp_path):
    from dyngrasp.motions import sample_tasks
    from dyngrasp.planning import scene as scene_mod

    task = sample_tasks("ur5", "linear", ["cube"], 1, 0)[0]
    a = scene_mod.scene_for_task(task, get_robot("ur5"))
    b = scene_mod.scene_for_task(task, get_robot("ur5"))
    assert a is not b
    scene_mod.release_scene(a)
    scene_mod.release_scene(b)  # the second of one model replaces the first, closed
    assert scene_mod.scene_for_task(task, get_robot("ur5")) is b
    assert scene_mod.scene_for_task(task, get_robot("mico")) is not b
    assert len(scene_mod._CLEARED) <= scene_mod.MAX_CLEARED_SCENES


@pytest.mark.parametrize("robot", ["ur5", "mico"])
def test_a_clearance_counts_a_near_miss_of_the_target_as_a_collision(robot):
    """With ``clearance_m`` a configuration is free only that far from the target: the
    sphere filter's verdicts agree with the exact check's (a scene without the filter),
    a clearance never frees a configuration, and some near misses it does block."""
    from dyngrasp.motions import sample_task
    from dyngrasp.planning.scene import scene_for_task

    spec = get_robot(robot)
    task = sample_task(robot, "linear", "mustard_bottle", 0, 0)
    n = 150
    q, poses, pads = _moving_case(spec, n, 5)
    filtered = scene_for_task(task, spec)
    exact = PlanningScene(spec, object_kind=filtered.object_kind, spheres=False)
    try:
        verdicts = {}
        for scene in (filtered, exact):
            scene.set_target("mustard_bottle", poses[0])
            for clearance in (0.0, 0.05):
                verdicts[scene is exact, clearance] = scene.free_moving(
                    q, "mustard_bottle", poses, pads, clearance_m=clearance
                )
            # the final approach's check ignores the target, and so its clearance
            ignoring = scene.free_moving(q, "mustard_bottle", poses, pads, True, 0.05)
            np.testing.assert_array_equal(
                ignoring, scene.free_moving(q, "mustard_bottle", poses, pads, True)
            )
            assert scene.target_clearance == 0.0
        for clearance in (0.0, 0.05):
            np.testing.assert_array_equal(verdicts[False, clearance], verdicts[True, clearance])
        loose, tight = verdicts[True, 0.0], verdicts[True, 0.05]
        assert not np.any(tight & ~loose)
        assert np.sum(loose & ~tight) >= 2 and tight.sum() > 0
    finally:
        exact.close()

"""Robots: generated URDFs, FK against PyBullet, Jacobians, analytic and numeric IK."""

from __future__ import annotations

import json

import numpy as np
import pybullet as p
import pytest

from dyngrasp.errors import DyngraspError
from dyngrasp.geometry import matrix_to_quat, quat_to_matrix, wrap_angle
from dyngrasp.robots import (
    fk,
    get_robot,
    jacobian,
    link_frames,
    nearest_equivalent,
    nearest_solution,
    robot_from_urdf,
    robot_info,
    robot_names,
    solve_ik,
    solve_ik_path,
    write_urdf,
)
from dyngrasp.robots.kinematics import chain
from dyngrasp.robots.mico import mico_urdf
from dyngrasp.robots.registry import panda_urdf_path
from dyngrasp.robots.ur5 import ur5_urdf

ROBOTS = ("ur5", "mico", "panda")


@pytest.fixture(scope="module", autouse=True)
def _cache(tmp_path_factory):
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("DYNGRASP_CACHE", str(tmp_path_factory.mktemp("cache")))
        yield


@pytest.fixture(scope="module")
def specs(_cache):
    return {name: get_robot(name) for name in ROBOTS}


class Bullet:
    """One robot loaded in its own DIRECT PyBullet client, base at the world origin."""

    def __init__(self, spec):
        self.spec = spec
        self.cid = p.connect(p.DIRECT)
        self.body = p.loadURDF(str(spec.urdf_path), useFixedBase=True, physicsClientId=self.cid)
        n = p.getNumJoints(self.body, physicsClientId=self.cid)
        self.info = [p.getJointInfo(self.body, i, physicsClientId=self.cid) for i in range(n)]
        self.joint = {x[1].decode(): x[0] for x in self.info}
        self.link = {x[12].decode(): x[0] for x in self.info}

    def set(self, q, grip=None):
        for name, v in zip(self.spec.arm_joints, q, strict=True):
            p.resetJointState(self.body, self.joint[name], float(v), physicsClientId=self.cid)
        for name, v in zip(
            self.spec.gripper_joints, grip if grip is not None else [], strict=False
        ):
            p.resetJointState(self.body, self.joint[name], float(v), physicsClientId=self.cid)

    def link_pose(self, name):
        s = p.getLinkState(
            self.body, self.link[name], computeForwardKinematics=True, physicsClientId=self.cid
        )
        t = np.eye(4)
        t[:3, :3] = quat_to_matrix(np.array(s[5]))
        t[:3, 3] = s[4]
        return t

    def close(self):
        p.disconnect(self.cid)


@pytest.fixture
def bullet(specs, request):
    b = Bullet(specs[request.param])
    yield b
    b.close()


def rotation_error(a, b):
    """Angle (rad) between rotations, accurate near zero."""
    quat = matrix_to_quat(np.swapaxes(a[..., :3, :3], -1, -2) @ b[..., :3, :3])
    return 2.0 * np.arctan2(np.linalg.norm(quat[..., :3], axis=-1), np.abs(quat[..., 3]))


def random_q(spec, n, seed):
    return np.random.default_rng(seed).uniform(spec.lower, spec.upper, (n, spec.dof))


@pytest.mark.parametrize("bullet", ROBOTS, indirect=True)
def test_fk_matches_pybullet(bullet):
    spec = bullet.spec
    q = random_q(spec, 200, 0)
    ours = fk(spec, q)
    theirs = []
    for qi in q:
        bullet.set(qi)
        theirs.append(bullet.link_pose(spec.tcp_link))
    theirs = np.array(theirs)
    pos = np.abs(ours[:, :3, 3] - theirs[:, :3, 3]).max()
    rot = rotation_error(ours, theirs).max()
    print(f"{spec.name}: FK vs PyBullet over 200 configs: max {pos:.2e} m, {rot:.2e} rad")
    assert pos < 1e-6
    assert rot < 1e-6


@pytest.mark.parametrize("name", ROBOTS)
def test_link_frames_and_single_configuration(specs, name):
    spec = specs[name]
    q = random_q(spec, 5, 1)
    frames = link_frames(spec, q)
    assert frames.shape == (5, len(chain(spec).links), 4, 4)
    np.testing.assert_allclose(frames[:, -1], fk(spec, q), atol=1e-12)
    np.testing.assert_allclose(frames[:, 0], np.broadcast_to(np.eye(4), (5, 4, 4)))
    assert fk(spec, q[0]).shape == (4, 4)
    np.testing.assert_allclose(fk(spec, q[0]), fk(spec, q)[0])
    assert jacobian(spec, q[0]).shape == (6, spec.dof)


@pytest.mark.parametrize("name", ROBOTS)
def test_jacobian_matches_finite_differences(specs, name):
    spec = specs[name]
    q = random_q(spec, 20, 2)
    jac = jacobian(spec, q)
    h = 1e-6
    for k in range(spec.dof):
        dq = np.zeros(spec.dof)
        dq[k] = h
        plus, minus = fk(spec, q + dq), fk(spec, q - dq)
        linear = (plus[:, :3, 3] - minus[:, :3, 3]) / (2 * h)
        r = plus[:, :3, :3] @ np.swapaxes(minus[:, :3, :3], 1, 2)
        angular = (
            0.5
            * np.stack(
                [r[:, 2, 1] - r[:, 1, 2], r[:, 0, 2] - r[:, 2, 0], r[:, 1, 0] - r[:, 0, 1]], axis=1
            )
            / (2 * h)
        )
        np.testing.assert_allclose(jac[:, :3, k], linear, atol=1e-7)
        np.testing.assert_allclose(jac[:, 3:, k], angular, atol=1e-7)


def test_ur5_analytic_ik_round_trip(specs):
    spec = specs["ur5"]
    q = random_q(spec, 200, 3)
    targets = fk(spec, q)
    solutions = solve_ik(spec, targets)
    worst = 0.0
    for qi, target, sols in zip(q, targets, solutions, strict=True):
        assert sols.shape[1] == 6 and 1 <= len(sols) <= 8
        reached = fk(spec, sols)
        worst = max(worst, np.abs(reached[:, :3, 3] - target[:3, 3]).max())
        assert rotation_error(reached, target).max() < 1e-5
        assert np.all((sols >= spec.lower) & (sols <= spec.upper))
        assert np.abs(wrap_angle(sols - qi)).max(axis=1).min() < 1e-6
    assert worst < 1e-5


def test_dls_ik_solves_a_seed_repeated_for_a_target_once(specs, monkeypatch):
    """A target's seed equal to one before it (a warm start that fell back to the common
    seed) reaches the kernel once, and its answer is what solving it alone gives."""
    from dyngrasp.robots import ik_compiled
    from dyngrasp.robots.ik import dls_ik

    spec = specs["mico"]
    targets = fk(spec, random_q(spec, 4, 5))
    common = random_q(spec, 1, 6)[0]
    seeds = np.stack([random_q(spec, 4, 7), np.tile(common, (4, 1))], axis=1)
    seeds[1::2, 0] = common  # targets 1 and 3 repeat the common seed
    solved = []
    real = ik_compiled.solve_batch

    def counting(t, s, *rest):
        solved.append(len(t))
        return real(t, s, *rest)

    monkeypatch.setattr(ik_compiled, "solve_batch", counting)
    q, ok = dls_ik(spec, targets, seeds)
    assert solved == [6]
    for m in range(4):
        for k in range(2):
            q1, ok1 = dls_ik(spec, targets[m : m + 1], seeds[m, k][None])
            np.testing.assert_array_equal(q[m, k], q1[0, 0])
            assert ok[m, k] == ok1[0, 0]
    np.testing.assert_array_equal(q[1, 0], q[1, 1])


def test_ur5_ik_reference_shift_and_order(specs):
    spec = specs["ur5"]
    q = np.array([0.3, -1.2, 1.0, -1.4, -1.57, 5.5])
    sols = solve_ik(spec, fk(spec, q), seeds=q[None])[0]
    np.testing.assert_allclose(sols[0], q, atol=1e-6)
    singular = np.array([0.2, -1.2, 1.1, -0.5, 0.0, 0.7])  # wrist 2 at 0: q4 + q6 only
    sols = solve_ik(spec, fk(spec, singular), seeds=singular)[0]
    np.testing.assert_allclose(sols[0], singular, atol=1e-6)
    wrapped = solve_ik(spec, fk(spec, spec.home)[None])[0]
    assert np.all(np.abs(wrapped) <= np.pi + 1e-9)


def test_ur5_ik_unreachable_is_empty(specs):
    target = np.eye(4)
    target[:3, 3] = [2.0, 0.0, 0.5]
    assert solve_ik(specs["ur5"], target)[0].shape == (0, 6)


def test_nearest_equivalent(specs):
    spec = specs["ur5"]
    q = np.array([3.0, -3.0, 3.0, -0.1, 0.1, 6.0])
    ref = np.array([-3.0, 3.0, -3.0, 6.0, -6.0, -0.2])
    out = nearest_equivalent(spec, q, ref)
    np.testing.assert_allclose(wrap_angle(out - q), 0.0, atol=1e-12)
    np.testing.assert_allclose(
        out[[0, 1, 3, 4, 5]], q[[0, 1, 3, 4, 5]] + np.array([-1, 1, 1, -1, -1]) * 2 * np.pi
    )
    assert out[2] == pytest.approx(3.0)  # the elbow's +-pi range has no other equivalent


@pytest.mark.parametrize("name", ("mico", "panda"))
def test_numeric_ik_round_trip(specs, name):
    spec = specs[name]
    q = random_q(spec, 30, 4)
    targets = fk(spec, q)
    solutions = solve_ik(spec, targets, rng=np.random.default_rng(0))
    assert sum(len(s) > 0 for s in solutions) >= 27
    for target, sols in zip(targets, solutions, strict=True):
        if len(sols) == 0:
            continue
        reached = fk(spec, sols)
        assert np.linalg.norm(reached[:, :3, 3] - target[:3, 3], axis=1).max() < 1e-4
        assert rotation_error(reached, target).max() < 1e-3
        assert np.all((sols >= spec.lower - 1e-12) & (sols <= spec.upper + 1e-12))
    for qi, target in zip(q[:10], targets[:10], strict=True):
        seeded = solve_ik(spec, target, seeds=qi + 0.05, n_random_seeds=0)[0]
        assert len(seeded) == 1
        assert np.abs(seeded[0] - qi).max() < 0.05  # the solution near the seed


def test_numeric_ik_warm_start_and_random_fallback(specs):
    spec = specs["mico"]
    q = random_q(spec, 6, 11)
    targets = fk(spec, q)
    far = np.broadcast_to(spec.home, (1, spec.dof))
    # a warm seed near each target's solution solves it without random seeds
    warm = solve_ik(
        spec, targets, seeds=far, n_random_seeds=0, random_if_unsolved=True, target_seeds=q + 0.03
    )
    for qi, sols in zip(q, warm, strict=True):
        assert len(sols) >= 1 and np.abs(wrap_angle(sols - qi)).max(axis=1).min() < 0.05
    # targets the common seed alone misses: random seeds solve them only where allowed
    q = random_q(spec, 40, 12)
    targets = fk(spec, q)
    alone = solve_ik(spec, targets, seeds=far, n_random_seeds=0)
    missed = targets[[len(a) == 0 for a in alone]]
    assert len(missed) >= 2
    kw = dict(seeds=far, random_if_unsolved=True, target_seeds=np.full((2, 6), np.nan), rng=0)
    allowed = solve_ik(spec, missed[:2], n_random_seeds=16, **kw)
    blocked = solve_ik(spec, missed[:2], random_allowed=np.array([True, False]), **kw)
    assert all(len(a) >= 1 for a in allowed)
    assert len(blocked[1]) == 0


def _path(spec, seed: int, n: int = 12) -> tuple[np.ndarray, np.ndarray]:
    """A smooth joint path (n, dof) from a random configuration and its TCP poses."""
    q0 = random_q(spec, 1, seed)[0]
    step = np.random.default_rng(seed).normal(scale=0.02, size=spec.dof)
    qs = np.clip(q0 + np.arange(1, n + 1)[:, None] * step, spec.lower, spec.upper)
    return q0, qs


@pytest.mark.parametrize("name", ("ur5", "mico"))
def test_ik_path_follows_the_path_it_was_made_from(specs, name):
    """Each waypoint's solution is the one nearest the previous configuration: along a
    smooth joint path, the path itself (numerical IK to its tolerance)."""
    spec = specs[name]
    for seed in range(3):
        q0, qs = _path(spec, seed)
        poses = fk(spec, qs)
        got = solve_ik_path(spec, poses, q0, max_jump_rad=0.5)
        assert got is not None
        reached = fk(spec, got)
        assert np.linalg.norm(reached[:, :3, 3] - poses[:, :3, 3], axis=1).max() < 1e-4
        assert rotation_error(reached, poses).max() < 1e-3
        np.testing.assert_allclose(got, qs, atol=1e-6 if spec.ur_dh is not None else 2e-3)


def test_ik_path_matches_waypoint_by_waypoint_ik(specs):
    """The compiled path equals solving each waypoint alone from the previous solution
    (no random seeds) and shifting it to the equivalent nearest that solution."""
    spec = specs["mico"]
    q0, qs = _path(spec, 4, n=20)
    poses = fk(spec, qs)
    ref, q = [], q0
    for pose in poses:
        (sol,) = solve_ik(spec, pose[None], seeds=q[None], n_random_seeds=0)
        q = nearest_equivalent(spec, sol[0], q)
        ref.append(q)
    np.testing.assert_allclose(solve_ik_path(spec, poses, q0, 0.5), np.array(ref), atol=1e-12)


@pytest.mark.parametrize("name", ("ur5", "mico"))
def test_ik_path_fails_at_an_unreachable_waypoint_or_a_jump(specs, name):
    spec = specs[name]
    q0, qs = _path(spec, 5)
    poses = fk(spec, qs)
    far = poses.copy()
    far[6, :3, 3] *= 5.0  # out of reach
    assert solve_ik_path(spec, far, q0, max_jump_rad=0.5) is None
    biggest = np.linalg.norm(np.diff(np.vstack([q0, qs]), axis=0), axis=1).max()
    assert solve_ik_path(spec, poses, q0, max_jump_rad=0.5 * biggest) is None
    assert solve_ik_path(spec, poses, q0, max_jump_rad=2.0 * biggest) is not None


def test_numeric_ik_is_reproducible(specs):
    spec = specs["mico"]
    targets = fk(spec, random_q(spec, 3, 5))
    a = solve_ik(spec, targets, rng=7)
    b = solve_ik(spec, targets, rng=7)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)


def test_urdf_generation_is_deterministic(specs, tmp_path):
    assert ur5_urdf() == ur5_urdf()
    assert mico_urdf() == mico_urdf()
    for name in ("ur5", "mico"):
        assert get_robot(name).urdf_path == specs[name].urdf_path
        out = write_urdf(name, tmp_path / f"{name}.urdf")
        assert out.read_text() == specs[name].urdf_path.read_text()
    panda = write_urdf("panda", tmp_path / "panda.urdf")
    cid = p.connect(p.DIRECT)
    try:
        body = p.loadURDF(str(panda), useFixedBase=True, physicsClientId=cid)
        n = p.getNumJoints(body, physicsClientId=cid)
        info = [p.getJointInfo(body, i, physicsClientId=cid) for i in range(n)]
        kind = {x[1].decode(): x[2] for x in info}
        spec = specs["panda"]
        assert [kind[j] for j in spec.arm_joints] == [p.JOINT_REVOLUTE] * 7
        assert [kind[j] for j in spec.gripper_joints] == [p.JOINT_PRISMATIC] * 2
        assert spec.tcp_link in {x[12].decode() for x in info}
    finally:
        p.disconnect(cid)


@pytest.mark.parametrize("bullet", ("ur5", "mico"), indirect=True)
def test_gripper_opens_to_stroke_and_closes(bullet):
    spec, cid, body = bullet.spec, bullet.cid, bullet.body
    for name in spec.gripper_joints:
        info = bullet.info[bullet.joint[name]]
        assert info[2] == p.JOINT_PRISMATIC
        assert info[9] == pytest.approx(spec.stroke_m / 2)
    bullet.set(spec.home, spec.gripper_closed)
    p.setGravity(0, 0, -9.8, physicsClientId=cid)
    fingers = [bullet.joint[n] for n in spec.gripper_joints]
    pads = [bullet.info[j][12].decode() for j in fingers]

    def drive(targets):
        p.setJointMotorControlArray(
            body,
            fingers,
            p.POSITION_CONTROL,
            targetPositions=list(targets),
            forces=[spec.gripper_force_n] * 2,
            physicsClientId=cid,
        )
        for _ in range(480):
            p.stepSimulation(physicsClientId=cid)
        return np.array([p.getJointState(body, j, physicsClientId=cid)[0] for j in fingers])

    arm = [bullet.joint[n] for n in spec.arm_joints]
    p.setJointMotorControlArray(
        body,
        arm,
        p.POSITION_CONTROL,
        targetPositions=list(spec.home),
        forces=list(spec.max_effort),
        physicsClientId=cid,
    )
    np.testing.assert_allclose(drive(spec.gripper_open), spec.gripper_open, atol=1e-3)
    gap = p.getClosestPoints(
        body, body, 1.0, linkIndexA=fingers[0], linkIndexB=fingers[1], physicsClientId=cid
    )
    assert min(c[8] for c in gap) == pytest.approx(spec.stroke_m, abs=2e-3)
    np.testing.assert_allclose(drive(spec.gripper_closed), spec.gripper_closed, atol=1e-3)
    gap = p.getClosestPoints(
        body, body, 1.0, linkIndexA=fingers[0], linkIndexB=fingers[1], physicsClientId=cid
    )
    assert min(c[8] for c in gap) < 2e-3
    assert pads == ["left_finger", "right_finger"]


@pytest.mark.parametrize("bullet", ("ur5", "mico"), indirect=True)
def test_tcp_frame_between_the_pads(bullet):
    spec = bullet.spec
    q = random_q(spec, 1, 6)[0]
    bullet.set(q, spec.gripper_open)
    tcp = bullet.link_pose(spec.tcp_link)
    left = bullet.link_pose("left_finger")
    right = bullet.link_pose("right_finger")
    pad_z = tcp[:3, 3] - 0.5 * (left[:3, 3] + right[:3, 3])
    across = left[:3, 3] - right[:3, 3]
    np.testing.assert_allclose(across, spec.stroke_m * tcp[:3, 1], atol=1e-6)
    assert np.dot(pad_z, tcp[:3, 2]) > 0.02
    np.testing.assert_allclose(np.cross(pad_z, tcp[:3, 2]), 0.0, atol=1e-6)
    np.testing.assert_allclose(fk(spec, q), tcp, atol=1e-6)


#: How deep (m) two links that are not neighbours may overlap at home: the Panda's fitted
#: covers (``robots.collision_model``) of links 5 and 7 overlap by 6 mm around the wrist
#: (the planning scene allows pairs touching at home, as MoveIt's default matrix does).
HOME_OVERLAP_M = {"ur5": 1e-3, "mico": 1e-3, "panda": 1e-2}


@pytest.mark.parametrize("bullet", ROBOTS, indirect=True)
def test_home_is_clear_of_floor_and_self(bullet):
    spec, cid, body = bullet.spec, bullet.cid, bullet.body
    bullet.set(spec.home, spec.gripper_open)
    plane = p.createMultiBody(
        0, p.createCollisionShape(p.GEOM_PLANE, physicsClientId=cid), physicsClientId=cid
    )
    assert fk(spec, spec.home)[2, 3] > 0.1
    parent = {x[0]: x[16] for x in bullet.info}
    fixed = {x[0] for x in bullet.info if x[2] == p.JOINT_FIXED}

    def rigid_root(i):
        while i in fixed:
            i = parent[i]
        return i

    for i in range(len(bullet.info)):
        if rigid_root(i) == -1:
            continue
        near = p.getClosestPoints(body, plane, 0.01, linkIndexA=i, physicsClientId=cid)
        assert not near, f"{spec.name} link {i} within 1 cm of the floor at home"

    def adjacent(i, j):
        root_i, root_j = rigid_root(i), rigid_root(j)
        return (root_j != -1 and rigid_root(parent[root_j]) == root_i) or (
            root_i != -1 and rigid_root(parent[root_i]) == root_j
        )

    links = range(-1, len(bullet.info))
    for i in links:
        for j in links:
            if j <= i or rigid_root(i) == rigid_root(j) or adjacent(i, j):
                continue
            hits = p.getClosestPoints(
                body, body, 0.0, linkIndexA=i, linkIndexB=j, physicsClientId=cid
            )
            deepest = min((h[8] for h in hits), default=0.0)
            assert deepest > -HOME_OVERLAP_M[spec.name], f"{spec.name}: links {i}, {j}"


def test_unknown_robot_names_the_choices():
    with pytest.raises(DyngraspError, match="unknown robot 'nope': choose one of ur5, mico, panda"):
        get_robot("nope")
    assert robot_names() == ["ur5", "mico", "panda"]


@pytest.mark.parametrize("name", ROBOTS)
def test_robot_info_is_json(specs, name):
    info = json.loads(json.dumps(robot_info(specs[name])))
    spec = specs[name]
    assert info["joint_names"] == list(spec.arm_joints)
    assert len(info["max_acceleration"]) == spec.dof
    assert info["urdf_path"] == str(spec.urdf_path)
    assert np.all(np.array(info["lower"]) <= info["home"]) and np.all(
        np.array(info["home"]) <= info["upper"]
    )


def test_specs_carry_the_published_numbers(specs):
    ur5, mico, panda = specs["ur5"], specs["mico"], specs["panda"]
    np.testing.assert_allclose(ur5.home, [0, -1.15, 0.9, -0.66, 0, 0])
    assert ur5.backoff_m == 0.075 and ur5.stroke_m == 0.085 and ur5.finger_depth_m == 0.0375
    np.testing.assert_allclose(ur5.max_velocity, [3.15] * 3 + [3.2] * 3)
    assert ur5.upper[2] == pytest.approx(np.pi)
    assert mico.backoff_m == 0.05 and mico.stroke_m > ur5.stroke_m
    np.testing.assert_allclose(mico.lower[1:3], [0.873, 0.611], atol=1e-3)
    np.testing.assert_allclose(mico.max_velocity, np.deg2rad([36] * 3 + [48] * 3))
    assert list(mico.continuous) == [True, False, False, True, True, True]
    assert panda.tcp_link == "panda_grasptarget" and panda.dof == 7
    assert panda.stroke_m == pytest.approx(0.08)
    assert panda.upper[0] == pytest.approx(2.9671)
    assert panda.finger_speed_mps == pytest.approx(0.2)
    assert ur5.finger_speed_mps == pytest.approx(0.075) and mico.finger_speed_mps > 0


def test_robot_from_urdf_reads_limits_and_rejects_bad_joints(tmp_path):
    spec = robot_from_urdf(
        panda_urdf_path(),
        [f"panda_joint{i}" for i in range(1, 8)],
        ["panda_finger_joint1", "panda_finger_joint2"],
        "panda_grasptarget",
        0.05,
    )
    assert spec.base_link == "panda_link0"
    assert spec.lower[3] == pytest.approx(-3.1416)
    np.testing.assert_allclose(spec.max_acceleration, spec.max_velocity / 0.5)
    np.testing.assert_allclose(spec.home, 0.5 * (spec.lower + spec.upper))
    with pytest.raises(DyngraspError, match="no joint named"):
        robot_from_urdf(panda_urdf_path(), ["nope"], [], "panda_hand", 0.05)
    with pytest.raises(DyngraspError, match="not found"):
        robot_from_urdf(tmp_path / "missing.urdf", [], [], "tcp", 0.05)


@pytest.mark.parametrize("angle_deg", [0.0, 1e-9, 30.0, 150.0, 179.0, 180.0])
def test_compiled_ik_rotation_vector_matches_scipy(angle_deg):
    from scipy.spatial.transform import Rotation

    from dyngrasp.robots.ik_compiled import _rotation_vector

    rng = np.random.default_rng(int(angle_deg * 10))
    for _ in range(5):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        rv = np.radians(angle_deg) * axis
        got = _rotation_vector(Rotation.from_rotvec(rv).as_matrix(), np.empty(3))
        if angle_deg == 180.0:  # axis and its opposite are the same rotation
            assert min(np.abs(got - rv).max(), np.abs(got + rv).max()) < 1e-9
        else:
            np.testing.assert_allclose(got, rv, atol=1e-9)


@pytest.mark.parametrize("name", ["ur5", "mico", "panda"])
def test_nearest_solution_is_the_nearest_shifted_equivalent_bit_for_bit(name):
    """The compiled choice equals shifting every solution toward the reference and taking
    the nearest, bit for bit: ties, signed zeros and joints whose range holds no
    equivalent included."""
    spec = get_robot(name)
    rng = np.random.default_rng(7)
    for trial in range(3000):
        sols = rng.uniform(-7.0, 7.0, (int(rng.integers(1, 9)), spec.dof))
        if trial % 3 == 0:
            sols[int(rng.integers(len(sols)))] = sols[0]
        if trial % 5 == 0:
            sols = np.round(sols, 1)  # exact zeros of both signs
        ref = rng.uniform(-4.0, 4.0, spec.dof)
        shifted = nearest_equivalent(spec, sols, ref)
        want = shifted[np.argmin(np.linalg.norm(shifted - ref, axis=-1))]
        got = nearest_solution(spec, sols, ref)
        np.testing.assert_array_equal(got.view(np.int64), want.view(np.int64))

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from dyngrasp.geometry import (
    Pose,
    angle_between_rotations,
    axis_angle_matrix,
    invert_transform,
    matrix_to_quat,
    matrix_to_rpy,
    quat_multiply,
    quat_to_matrix,
    rpy_to_matrix,
    transform_points,
    wrap_angle,
)


def test_quaternion_matrix_round_trip_matches_scipy():
    rng = np.random.default_rng(0)
    q = Rotation.random(500, random_state=1).as_quat()  # xyzw
    m = quat_to_matrix(q)
    np.testing.assert_allclose(m, Rotation.from_quat(q).as_matrix(), atol=1e-12)
    back = matrix_to_quat(m)
    q_pos = np.where(q[:, 3:] < 0, -q, q)
    np.testing.assert_allclose(back, q_pos, atol=1e-9)
    # Half turns (w = 0, trace -1) about random axes: the branches off the trace. Batch
    # dimensions are kept.
    axes = rng.normal(size=(2, 3, 3))
    axes /= np.linalg.norm(axes, axis=-1, keepdims=True)
    half = 2 * axes[..., :, None] * axes[..., None, :] - np.eye(3)
    qh = matrix_to_quat(half)
    assert qh.shape == (2, 3, 4)
    np.testing.assert_allclose(np.abs(np.sum(qh[..., :3] * axes, axis=-1)), 1.0, atol=1e-9)
    np.testing.assert_allclose(qh[..., 3], 0.0, atol=1e-9)
    np.testing.assert_allclose(quat_to_matrix(qh), half, atol=1e-9)


def test_one_rotation_converts_to_the_bits_of_a_batch():
    """A single quaternion or matrix, or a few, take a scalar path; its results are those
    of the batched path exactly, in each of the four cases of the matrix conversion."""
    rng = np.random.default_rng(1)
    quats = np.concatenate([rng.normal(size=(2000, 4)), np.eye(4), -np.eye(4)])
    mats = quat_to_matrix(quats)
    np.testing.assert_array_equal(mats, np.array([quat_to_matrix(q) for q in quats]))
    flips = np.array([np.diag(d) for d in ([1.0, -1, -1], [-1.0, 1, -1], [-1.0, -1, 1])])
    mats = np.concatenate([mats, flips, Rotation.random(2000, random_state=2).as_matrix()])
    back = matrix_to_quat(mats)
    np.testing.assert_array_equal(back, np.array([matrix_to_quat(m) for m in mats]))
    for n in (0, 1, 5, 12, 13, 32, 33):  # small batches, converted one by one
        np.testing.assert_array_equal(quat_to_matrix(quats[:n]), quat_to_matrix(quats)[:n])
        np.testing.assert_array_equal(
            matrix_to_quat(mats[-n:] if n else mats[:0]), back[len(back) - n :]
        )
    cases = np.argmax(
        np.stack([np.trace(mats, axis1=1, axis2=2), *mats[:, [0, 1, 2], [0, 1, 2]].T]), 0
    )
    assert set(cases.tolist()) == {0, 1, 2, 3}


def test_quat_multiply_is_rotation_composition():
    a = Rotation.random(50, random_state=2)
    b = Rotation.random(50, random_state=3)
    prod = quat_multiply(a.as_quat(), b.as_quat())
    np.testing.assert_allclose(quat_to_matrix(prod), (a * b).as_matrix(), atol=1e-12)


def test_rpy_matches_urdf_convention_and_inverts():
    rpy = np.array([[0.3, -0.4, 1.2], [-2.0, 0.1, 3.0]])
    expected = Rotation.from_euler("xyz", rpy).as_matrix()  # extrinsic x, y, z = URDF rpy
    np.testing.assert_allclose(rpy_to_matrix(rpy), expected, atol=1e-12)
    np.testing.assert_allclose(matrix_to_rpy(rpy_to_matrix(rpy)), rpy, atol=1e-12)
    # At pitch +-pi/2 (gimbal lock) the angles found still give the rotation.
    locked = np.array([[0.0, np.pi / 2, 0.7], [0.4, -np.pi / 2, -1.1], [0.0, np.pi / 2, 0.0]])
    m = rpy_to_matrix(locked)
    np.testing.assert_allclose(rpy_to_matrix(matrix_to_rpy(m)), m, atol=1e-12)


def test_wrap_angle_is_periodic_and_half_open():
    a = np.array([-np.pi, np.pi, 3 * np.pi, -7.0, 0.5])
    w = wrap_angle(a)
    assert np.all(w >= -np.pi) and np.all(w < np.pi)
    np.testing.assert_allclose(np.cos(w), np.cos(a), atol=1e-12)
    np.testing.assert_allclose(np.sin(w), np.sin(a), atol=1e-12)


def test_transforms_invert_and_compose():
    r = axis_angle_matrix(np.array([1.0, 2.0, 3.0]), 0.7)
    t = np.eye(4)
    t[:3, :3] = r
    t[:3, 3] = [0.1, -0.2, 0.3]
    np.testing.assert_allclose(invert_transform(t) @ t, np.eye(4), atol=1e-12)
    p = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    np.testing.assert_allclose(transform_points(t, p)[0], [0.1, -0.2, 0.3])
    pose = Pose.from_matrix(t)
    np.testing.assert_allclose((pose @ pose.inverse()).matrix(), np.eye(4), atol=1e-12)
    assert angle_between_rotations(r, r) == pytest.approx(0.0, abs=1e-6)
    assert angle_between_rotations(np.eye(3), r) == pytest.approx(0.7)


def test_pose_from_list_rejects_wrong_length():
    with pytest.raises(ValueError, match="7 numbers"):
        Pose.from_list([0, 0, 0])


def test_quat_slerp_moves_at_constant_angle_along_the_shorter_arc():
    from dyngrasp.geometry import angle_between_rotations, quat_slerp, quat_to_matrix, yaw_quat

    a, b = yaw_quat(0.2), yaw_quat(1.4)
    for s in (0.0, 0.25, 0.5, 1.0):
        q = quat_slerp(a, b, s)
        assert np.isclose(np.linalg.norm(q), 1.0)
        assert np.allclose(quat_to_matrix(q), quat_to_matrix(yaw_quat(0.2 + 1.2 * s)))
    # -b is the same rotation: the path is the 1.2 rad arc, not the long way round.
    mid = quat_to_matrix(quat_slerp(a, -b, 0.5))
    assert np.isclose(angle_between_rotations(mid, quat_to_matrix(a)), 0.6)
    assert np.allclose(quat_slerp(a, a, 0.7), a)

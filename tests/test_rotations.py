import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.spatial.transform import Rotation, Slerp

from kiosk_mocap.motion.rotations import (continuous_euler, continuous_quats, euler_to_matrix,
                                          frame_from, matrix_to_euler, matrix_to_quat,
                                          quat_to_matrix, shortest_arc, slerp)

ORDERS = ["ZXY", "XYZ", "XZY", "YXZ", "YZX", "ZYX"]


def scipy_quat(m):
    xyzw = Rotation.from_matrix(m).as_quat()
    return np.concatenate([xyzw[:, 3:], xyzw[:, :3]], axis=1)


@pytest.mark.parametrize("order", ORDERS)
def test_euler_matches_scipy_and_inverts(order):
    rng = np.random.default_rng(1)
    angles = rng.uniform(-180, 180, (2000, 3))
    angles[:, 1] = rng.uniform(-89.9, 89.9, 2000)
    m = euler_to_matrix(angles, order)
    # Uppercase in scipy is intrinsic: the BVH convention, an independent implementation.
    np.testing.assert_allclose(m, Rotation.from_euler(order, angles, degrees=True).as_matrix(), atol=1e-12)
    back = matrix_to_euler(m, order)
    np.testing.assert_allclose(((back - angles) + 180) % 360 - 180, 0, atol=1e-9)
    other = back + [180, 0, 180]
    other[:, 1] = 180 - back[:, 1]
    np.testing.assert_allclose(euler_to_matrix(other, order), m, atol=1e-12)


@pytest.mark.parametrize("order", ORDERS)
def test_euler_at_gimbal_lock_still_reproduces_the_rotation(order):
    angles = np.array([[30.0, 90.0, 10.0], [-50.0, -90.0, 70.0]])
    m = euler_to_matrix(angles, order)
    np.testing.assert_allclose(euler_to_matrix(matrix_to_euler(m, order), order), m, atol=1e-9)


def test_quaternions_match_scipy():
    m = Rotation.random(5000, random_state=3).as_matrix()
    q = matrix_to_quat(m)
    np.testing.assert_allclose(np.abs(np.sum(q * scipy_quat(m), axis=1)), 1.0, atol=1e-12)
    np.testing.assert_allclose(quat_to_matrix(q), m, atol=1e-12)


def test_slerp_matches_scipy():
    rots = Rotation.random(2, random_state=4)
    fractions = np.linspace(0, 1, 11)
    ref = Slerp([0, 1], rots)(fractions).as_matrix()
    q = scipy_quat(rots.as_matrix())
    ours = quat_to_matrix(slerp(np.repeat(q[:1], 11, 0), np.repeat(-q[1:], 11, 0), fractions))
    np.testing.assert_allclose(ours, ref, atol=1e-12)


def test_shortest_arc_turns_u_onto_v_without_twist():
    rng = np.random.default_rng(5)
    u, v = rng.normal(size=(2, 1000, 3))
    r = shortest_arc(u, v)
    un, vn = (x / np.linalg.norm(x, axis=1, keepdims=True) for x in (u, v))
    np.testing.assert_allclose(np.einsum("nij,nj->ni", r, un), vn, atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(r), 1.0, atol=1e-12)
    # No twist: the axis is perpendicular to both, so their common normal is left in place.
    normal = np.cross(un, vn)
    np.testing.assert_allclose(np.einsum("nij,nj->ni", r, normal), normal, atol=1e-12)


def test_frame_from_is_a_right_handed_frame_along_its_inputs():
    rng = np.random.default_rng(6)
    a, b = rng.normal(size=(2, 500, 3))
    f = frame_from(a, b)
    np.testing.assert_allclose(f @ np.swapaxes(f, 1, 2), np.broadcast_to(np.eye(3), f.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(f), 1.0, atol=1e-12)
    np.testing.assert_allclose(f[:, :, 0], a / np.linalg.norm(a, axis=1, keepdims=True), atol=1e-12)
    assert np.all(np.sum(f[:, :, 1] * b, axis=1) > 0)


def _path_through_gimbal_lock(frames=720):
    """A smooth rotation whose ZXY middle angle sweeps past +-90 and whose first angle spins
    past 180 twice: the primary Euler solution jumps, the rotation does not."""
    t = np.linspace(0, 1, frames)
    angles = np.stack([400 * t, 150 * np.sin(2 * np.pi * t), 60 * np.cos(3 * t)], axis=1)
    return angles, euler_to_matrix(angles, "ZXY")


def test_continuous_euler_removes_branch_switches_and_wraps():
    _, m = _path_through_gimbal_lock()
    raw = matrix_to_euler(m, "ZXY")
    assert np.abs(np.diff(raw, axis=0)).max() > 90       # the raw solution does jump
    smooth = continuous_euler(raw)
    step = np.abs(np.diff(smooth, axis=0)).max()
    # The true path moves under 3.5 degrees per frame on each angle.
    assert step < 5.0, step
    np.testing.assert_allclose(euler_to_matrix(smooth, "ZXY"), m, atol=1e-9)


def test_continuous_euler_in_chunks_equals_whole():
    _, m = _path_through_gimbal_lock()
    raw = matrix_to_euler(m, "ZXY")
    whole = continuous_euler(raw)
    parts, previous = [], None
    for start in range(0, len(raw), 97):
        part = continuous_euler(raw[start:start + 97], previous)
        previous = part[-1]
        parts.append(part)
    np.testing.assert_allclose(np.concatenate(parts), whole, atol=1e-9)


def test_continuous_quats_keeps_neighbours_in_one_hemisphere():
    _, m = _path_through_gimbal_lock()
    q = matrix_to_quat(m)
    flipped = q * np.where(np.arange(len(q)) % 3 == 0, -1.0, 1.0)[:, None]
    out = continuous_quats(flipped)
    assert np.all(np.sum(out[1:] * out[:-1], axis=1) > 0)
    np.testing.assert_allclose(np.abs(np.sum(out * q, axis=1)), 1.0, atol=1e-12)
    tail = continuous_quats(flipped[300:], previous=out[299])
    np.testing.assert_allclose(tail, out[300:], atol=1e-12)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-179, 179), min_size=3, max_size=3), st.sampled_from(ORDERS))
def test_matrix_to_euler_round_trip_property(angles, order):
    m = euler_to_matrix(np.array(angles), order)
    np.testing.assert_allclose(euler_to_matrix(matrix_to_euler(m, order), order), m, atol=1e-9)

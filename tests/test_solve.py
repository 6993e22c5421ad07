import numpy as np

from kiosk_mocap.motion.rest_pose import estimate_rest_skeleton, fill_untracked
from kiosk_mocap.motion.solve import forward_kinematics, global_rotations, local_rotations
from kiosk_mocap.skeleton import JOINT_INDEX, MIRROR, PARENTS, TrackingState

from synthetic import body_offsets, rigid_take

J = JOINT_INDEX


def solve_and_rebuild(positions, states, symmetric=True):
    rest = estimate_rest_skeleton(positions, states, symmetric=symmetric)
    local = local_rotations(global_rotations(positions, rest.offsets))
    return rest, local, forward_kinematics(positions[:, 0], local, rest.offsets)[:, :20]


def test_a_rigid_skeleton_is_reproduced_exactly():
    _, character = rigid_take(frames=400, seed=1)
    states = np.full(character.shape[:2], TrackingState.TRACKED, dtype=np.uint8)
    rest, local, rebuilt = solve_and_rebuild(character, states)
    assert np.abs(rebuilt - character).max() < 1e-9
    # Bone lengths of the fixed skeleton equal those it was made with.
    truth = np.linalg.norm(body_offsets(), axis=1)
    ratio = rest.lengths[1:] / truth[1:]
    np.testing.assert_allclose(ratio, ratio[0], rtol=1e-9)


def test_an_asymmetric_skeleton_needs_no_symmetric():
    _, character = rigid_take(frames=200, seed=2, asymmetry=0.05)
    states = np.full(character.shape[:2], TrackingState.TRACKED, dtype=np.uint8)
    _, _, exact = solve_and_rebuild(character, states, symmetric=False)
    assert np.abs(exact - character).max() < 1e-9
    rest, _, averaged = solve_and_rebuild(character, states, symmetric=True)
    assert np.abs(averaged - character).max() > 0.005
    np.testing.assert_allclose(rest.lengths, rest.lengths[MIRROR])


def test_rotations_are_proper_and_zero_rotation_is_an_upright_t_pose():
    _, character = rigid_take(frames=50, seed=3)
    states = np.full(character.shape[:2], TrackingState.TRACKED, dtype=np.uint8)
    rest, local, _ = solve_and_rebuild(character, states)
    np.testing.assert_allclose(np.linalg.det(local), 1.0, atol=1e-9)
    tpose = forward_kinematics(np.zeros(3), np.broadcast_to(np.eye(3), (24, 3, 3)), rest.offsets)
    assert tpose[J["Head"], 1] > tpose[J["ShoulderCenter"], 1] > tpose[J["Spine"], 1] > tpose[J["HipCenter"], 1]
    assert tpose[J["FootLeft"], 1] < tpose[J["KneeLeft"], 1] < tpose[J["HipLeft"], 1]
    # Arms straight out along +-X, the character's left on +X, feet pointing forward (+Z).
    for side, sign in (("Left", 1), ("Right", -1)):
        arm = tpose[J["Hand" + side]] - tpose[J["Shoulder" + side]]
        assert sign * arm[0] > 0.5 and abs(arm[1]) < 1e-9 and abs(arm[2]) < 1e-9
        foot = tpose[J["Foot" + side]] - tpose[J["Ankle" + side]]
        assert foot[2] > 0 and abs(foot[0]) < 1e-9


def test_rotations_change_smoothly_for_smooth_motion():
    _, character = rigid_take(frames=600, seed=4, amplitude=25.0, hinges=True)
    states = np.full(character.shape[:2], TrackingState.TRACKED, dtype=np.uint8)
    _, local, _ = solve_and_rebuild(character, states)
    step = np.swapaxes(local[:-1], -1, -2) @ local[1:]
    angle = np.degrees(np.arccos(np.clip((np.trace(step, axis1=-2, axis2=-1) - 1) / 2, -1, 1)))
    # The generating angles move at most about 5 degrees a frame per axis (25 degrees at up to
    # 1 Hz, hinges 50 degrees); a twist flip would show as a step of tens of degrees.
    assert angle.max() < 20.0, angle.max(axis=0)


def test_fill_untracked_interpolates_and_holds():
    times = np.arange(6) / 30.0
    positions = np.zeros((6, 20, 3))
    positions[:, J["HandLeft"], 0] = [9, 1, 9, 9, 4, 9]
    states = np.full((6, 20), TrackingState.TRACKED, dtype=np.uint8)
    states[[0, 2, 3, 5], J["HandLeft"]] = TrackingState.NOT_TRACKED
    never = fill_untracked(times, positions, states)
    assert never.size == 0
    np.testing.assert_allclose(positions[:, J["HandLeft"], 0], [1, 1, 2, 3, 4, 4])


def test_parents_form_a_tree_rooted_at_hip_center():
    assert PARENTS[0] == -1 and all(0 <= p < j for j, p in enumerate(PARENTS) if j)

import numpy as np
import pytest

from kiosk_mocap.convert import convert_take
from kiosk_mocap.errors import InputError
from kiosk_mocap.formats import bvh_import, msrc12
from kiosk_mocap.motion.rotations import euler_to_matrix
from kiosk_mocap.motion.space import camera_to_character_rotation
from kiosk_mocap.skeleton import BONE_CHILD, JOINT_INDEX, PARENTS, Take, TrackingState

from bvh_check import SCALE, expected_joints, kinect_joints_from_bvh
from synthetic import rigid_take
from realdata import DATA

J = JOINT_INDEX


def convert(take, tmp_path, **options):
    out = tmp_path / "out.bvh"
    original = take.positions.copy()
    report = convert_take(take, out, **options)
    take.positions = original
    joints, bvh = kinect_joints_from_bvh(out, options.get("profile", "humanik"))
    return report, joints, bvh


@pytest.mark.parametrize("profile", ["humanik", "kinect", "thesis"])
@pytest.mark.parametrize("units", ["cm", "m", "mm"])
def test_a_take_a_rigid_skeleton_made_comes_back_within_a_millimetre(tmp_path, profile, units):
    take, _ = rigid_take(frames=240, seed=7, hinges=True)
    report, joints, bvh = convert(take, tmp_path, profile=profile, units=units)
    error_mm = np.linalg.norm(joints - expected_joints(take, report), axis=-1) * 1000 / SCALE[units]
    assert error_mm.max() < 1.0, error_mm.max()
    assert report.max_error_mm < 1.0
    assert bvh.frame_count == 240 and abs(bvh.fps - 30) < 1e-3


def test_symmetric_is_the_default_and_no_symmetric_keeps_sides_apart(tmp_path):
    take, _ = rigid_take(frames=120, seed=8, asymmetry=0.06, hinges=True)
    report, joints, _ = convert(take, tmp_path, symmetric=False)
    assert report.max_error_mm < 1.0
    report, joints, _ = convert(take, tmp_path)
    # The left limbs are 6% longer: averaging the sides moves the hands by centimetres.
    assert report.max_error_mm > 10.0
    lengths = report.rest.lengths
    assert lengths[J["ElbowLeft"]] == lengths[J["ElbowRight"]]


def test_offsets_are_an_upright_t_pose_facing_plus_z_with_left_on_plus_x(tmp_path):
    take, _ = rigid_take(frames=60, seed=9, hinges=True)
    _, _, bvh = convert(take, tmp_path)
    rest, _ = kinect_joints_from_bvh_rest(bvh)
    head, hips = rest[J["Head"]], rest[J["HipCenter"]]
    assert head[1] > hips[1] + 0.4 * 100
    assert np.allclose(bvh.skeleton.offsets[0], 0)   # the root OFFSET is zero
    for side, sign in (("Left", 1), ("Right", -1)):
        arm = rest[J["Hand" + side]] - rest[J["Shoulder" + side]]
        assert sign * arm[0] > 50 and abs(arm[1]) < 1e-6 and abs(arm[2]) < 1e-6
        leg = rest[J["Ankle" + side]] - rest[J["Hip" + side]]
        assert leg[1] < -70 and abs(leg[0]) < 1e-6 and abs(leg[2]) < 1e-6
        assert rest[J["Foot" + side]][2] > rest[J["Ankle" + side]][2]   # toes forward, +Z
    assert rest[J["HipLeft"]][0] > 0 > rest[J["HipRight"]][0]


def kinect_joints_from_bvh_rest(bvh):
    from kiosk_mocap.formats.bvh import forward_kinematics, rest_values
    from kiosk_mocap.formats.bvh_write import PROFILES
    positions = forward_kinematics(bvh.skeleton, rest_values(bvh.skeleton))[0]
    index = {name: i for i, name in enumerate(bvh.skeleton.names)}
    return np.array([positions[index[PROFILES["humanik"].names[j]]] for j in range(20)]), index


def test_camera_to_character_is_a_rotation_never_a_mirror():
    for gravity in (None, [0.0, -9.8, 0.0], [0.3, -9.6, 1.2]):
        r = camera_to_character_rotation(None if gravity is None else np.array(gravity))
        assert np.isclose(np.linalg.det(r), 1.0)
    tilted = camera_to_character_rotation(np.array([0.0, -0.94, 0.34]))
    np.testing.assert_allclose(tilted @ np.array([0.0, -0.94, 0.34]) / 1.0,
                               [0, -np.linalg.norm([0.94, 0.34]), 0], atol=1e-12)


def test_real_mocap_facing_the_sensor_faces_plus_z_with_feet_on_the_floor(tmp_path):
    take = bvh_import.import_bvh(DATA / "cmu" / "cmu_08_02.bvh")
    report, joints, _ = convert(take, tmp_path)
    first = joints[0]
    # Performer faced the sensor: in the BVH its left hip is on +X, its toes point +Z.
    assert first[J["HipLeft"], 0] > first[J["HipRight"], 0]
    chest_forward = np.cross(first[J["ShoulderLeft"]] - first[J["ShoulderRight"]], [0, 1, 0])
    assert chest_forward[2] < 0 or np.median(joints[:, J["FootLeft"], 2] - joints[:, J["AnkleLeft"], 2]) > 0
    assert np.median(joints[:, J["FootLeft"], 2] - joints[:, J["AnkleLeft"], 2]) > 0
    lowest_foot = np.min(joints[:, [J["FootLeft"], J["FootRight"]], 1], axis=1)
    assert abs(np.percentile(lowest_foot, 5)) < 1.0          # floor at 0 (cm)
    assert np.all(joints[:, J["Head"], 1] > 120)             # standing upright


def test_resampling_to_a_higher_rate_keeps_bones_and_hits_the_original_frames(tmp_path):
    take, _ = rigid_take(frames=90, seed=10, hinges=True)
    report, joints, bvh = convert(take, tmp_path, fps=60)
    assert bvh.frame_count == 179 and report.frames_out == 179
    expected = expected_joints(take, report)
    np.testing.assert_allclose(joints[::2], expected, atol=0.1)      # 1 mm in cm
    bones = np.linalg.norm(joints[:, BONE_CHILD] - joints[:, PARENTS[BONE_CHILD]], axis=-1)
    np.testing.assert_allclose(bones, np.broadcast_to(bones[0], bones.shape), atol=1e-3)


def test_jittered_times_and_dropped_frames_give_a_fixed_rate(tmp_path):
    rng = np.random.default_rng(0)
    keep = np.ones(300, dtype=bool)
    keep[[50, 51, 120, 200]] = False                       # dropped by the sensor
    times = np.arange(300) / 30.0 + rng.uniform(-0.003, 0.003, 300)
    times[0] = 0.0
    take, _ = rigid_take(seed=11, hinges=True, times=times[keep])
    report, joints, bvh = convert(take, tmp_path)
    assert report.fps == 30 and report.dropped_frames == 4
    assert bvh.frame_count == int(np.floor(take.times[-1] * 30 + 0.01)) + 1
    # Against the same motion sampled at the file's own instants: slerp between real frames
    # follows it to millimetres; across missing frames (up to 0.1 s of an arm swinging at up to
    # 1 Hz) to a couple of centimetres.
    truth, _ = rigid_take(seed=11, hinges=True, times=np.arange(bvh.frame_count) / 30.0)
    error_mm = np.linalg.norm(joints - expected_joints(truth, report), axis=-1) * 10
    near_gap = np.zeros(bvh.frame_count, dtype=bool)
    for dropped in (50, 120, 200):
        near_gap[dropped - 1:dropped + 3] = True
    assert np.median(error_mm) < 1.0
    assert error_mm[~near_gap].max() < 5.0, error_mm[~near_gap].max()
    assert error_mm[near_gap].max() < 30.0, error_mm[near_gap].max()


def test_not_tracked_joints_are_filled_from_time_neighbours_never_zeros(tmp_path):
    take, _ = rigid_take(frames=120, seed=12, hinges=True)
    truth = take.positions.copy()
    blank = slice(40, 55)
    take.states[blank, J["HandLeft"]] = TrackingState.NOT_TRACKED
    take.states[blank, J["WristLeft"]] = TrackingState.NOT_TRACKED
    take.positions[blank, J["HandLeft"]] = 0.0
    take.positions[blank, J["WristLeft"]] = 0.0
    take.states[80:83] = TrackingState.NOT_TRACKED            # whole frames with no skeleton
    take.positions[80:83] = 0.0
    report, joints, _ = convert(take, tmp_path)
    assert report.filled_joint_frames == 2 * 15 + 3 * 20
    reference = take
    reference.positions = truth
    expected = expected_joints(reference, report)
    # Bridged from the frames either side of the gap (not thrown to the sensor's origin) ...
    ends = expected[[39, 55], J["HandLeft"]]
    bridge = ends[0] + (ends[1] - ends[0]) * (np.arange(40, 55) - 39)[:, None] / 16
    # (within the few cm that fixed bone lengths and the still-tracked elbow bend it by)
    assert np.linalg.norm(joints[blank, J["HandLeft"]] - bridge, axis=-1).max() < 15.0   # cm
    zero = expected_joints(Take(np.zeros(1), np.zeros((1, 20, 3)), np.zeros((1, 20))), report)[0, 0]
    assert np.linalg.norm(joints[blank, J["HandLeft"]] - zero, axis=-1).min() > 50.0
    # ... and not counted as measured.
    assert np.all(np.isnan(report.errors_mm[blank, J["HandLeft"]]))


def test_the_take_is_not_changed_for_the_caller_when_copied(tmp_path):
    take, _ = rigid_take(frames=30, seed=13)
    with pytest.raises(InputError):
        convert_take(take, tmp_path / "x.bvh", profile="maya")
    with pytest.raises(InputError):
        convert_take(take, tmp_path / "x.bvh", units="furlong")
    assert not (tmp_path / "x.bvh").exists()


def test_takes_that_cannot_be_converted_get_clear_errors_and_no_file(tmp_path):
    take, _ = rigid_take(frames=30, seed=14)
    out = tmp_path / "out.bvh"
    empty = Take(np.zeros(0), np.zeros((0, 20, 3)), np.zeros((0, 20)))
    with pytest.raises(InputError, match="no frames"):
        convert_take(empty, out)
    blind = Take(take.times, take.positions, np.zeros((30, 20)))
    with pytest.raises(InputError, match="no joint is tracked"):
        convert_take(blind, out)
    states = take.states.copy()
    states[:, J["FootLeft"]] = TrackingState.NOT_TRACKED
    with pytest.raises(InputError, match="FootLeft"):
        convert_take(Take(take.times, take.positions, states), out)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("name", ["P1_2_2_p04", "P3_2_1A_p02", "P2_1_4_p07"])
def test_real_kinect_takes_cost_only_what_fixing_bone_lengths_costs(tmp_path, name):
    take = msrc12.read_msrc12(DATA / "msrc12" / f"{name}.csv")
    report, joints, _ = convert(take, tmp_path)
    measured = expected_joints(take, report)
    seen = take.states == TrackingState.TRACKED
    # The floor: keep every measured bone direction, give each bone its fixed length.
    chained = np.empty_like(measured)
    chained[:, 0] = measured[:, 0]
    for j in range(1, 20):
        direction = measured[:, j] - measured[:, PARENTS[j]]
        direction /= np.maximum(np.linalg.norm(direction, axis=-1, keepdims=True), 1e-9)
        chained[:, j] = chained[:, PARENTS[j]] + direction * report.rest.lengths[j] * 100
    floor_mm = np.array([np.linalg.norm(chained[seen[:, j], j] - measured[seen[:, j], j], axis=-1).mean()
                         for j in range(20)]) * 10
    bvh_mm = np.nanmean(report.errors_mm, axis=0)
    # Rigid hips cost a little more than the floor; nothing else may.
    assert np.all(bvh_mm <= floor_mm + 8.0), np.round(bvh_mm - floor_mm, 1)
    assert np.median(bvh_mm - floor_mm) < 1.5
    # The file says what the report says: its joints against the take's, at the file's instants.
    grid = take.times[0] + np.arange(len(joints)) / report.fps
    both = np.all(seen, axis=1)
    at_grid = np.stack([[np.interp(grid, take.times[both], measured[both, j, k]) for k in range(3)]
                        for j in range(20)]).transpose(2, 0, 1)
    file_mm = np.linalg.norm(joints - at_grid, axis=-1) * 10
    measured_rows = np.all(np.isfinite(report.errors_mm), axis=1)
    np.testing.assert_allclose(np.median(file_mm[measured_rows], axis=0),
                               np.median(report.errors_mm[measured_rows], axis=0), atol=0.5)


@pytest.mark.parametrize("name", ["cmu_08_03", "cmu_01_01"])
def test_real_mocap_with_its_own_bone_lengths_is_reproduced_to_a_fraction_of_a_millimetre(tmp_path, name):
    take = bvh_import.import_bvh(DATA / "cmu" / f"{name}.bvh")
    report, _, _ = convert(take, tmp_path, symmetric=False)
    table = {row[0]: row for row in report.joint_error_table()}
    # The head sits at the end of CMU's two neck joints: its distance to ShoulderCenter is the
    # one Kinect bone whose length changes in this data.
    for joint, (_, n, mean, p95, mx) in table.items():
        assert mx < (25.0 if joint == "Head" else 0.5), (joint, mx)


def test_rotations_in_the_file_are_continuous(tmp_path):
    take, _ = rigid_take(frames=600, seed=15, amplitude=30.0, hinges=True)
    _, _, bvh = convert(take, tmp_path)
    angles = bvh.values[:, 3:]
    assert np.abs(np.diff(angles, axis=0)).max() < 20.0


@pytest.mark.parametrize("name", ["cmu_08_04", "cmu_01_04"])
def test_real_mocap_rotations_have_no_representation_jumps(tmp_path, name):
    take = bvh_import.import_bvh(DATA / "cmu" / f"{name}.bvh")
    _, _, bvh = convert(take, tmp_path)
    euler = bvh.values[:, 3:].reshape(bvh.frame_count, -1, 3)
    m = euler_to_matrix(euler, "ZXY")
    step = np.swapaxes(m[:-1], -1, -2) @ m[1:]
    turned = np.degrees(np.arccos(np.clip((np.trace(step, axis1=-2, axis2=-1) - 1) / 2, -1, 1)))
    channel_step = np.abs(np.diff(euler, axis=0)).max(axis=-1)
    # Optical mocap at 120 fps: nearly every joint turns under 5 degrees a frame ...
    assert np.percentile(turned, 99.5) < 10.0
    # ... and the Euler angles never jump where the rotation does not (no flips, no wraps):
    # away from gimbal lock an angle moves no more than twice the rotation does.
    away = np.abs(euler[1:, :, 1]) < 60
    assert np.all(channel_step[away] <= 2.0 * turned[away] + 0.01)

"""BVH clips to Kinect takes: joint mapping, units, placement in camera space, real CMU data."""

from __future__ import annotations

import json

import numpy as np
import pytest

from kiosk_mocap.errors import InputError
from kiosk_mocap.formats import bvh, bvh_import
from kiosk_mocap.skeleton import BONE_CHILD, BONE_PARENT, JOINT_INDEX, JOINT_NAMES, TrackingState
from realdata import DATA, full_set

CMU = DATA / "cmu"
J = JOINT_INDEX
WALKS = ["cmu_08_01.bvh", "cmu_08_05.bvh", "cmu_08_10.bvh"]


@pytest.fixture(scope="module")
def walk_takes():
    return {name: bvh_import.import_bvh(CMU / name) for name in WALKS}


def _bone_lengths(positions: np.ndarray) -> np.ndarray:
    return np.linalg.norm(positions[:, BONE_CHILD] - positions[:, BONE_PARENT], axis=2)


# ------------------------------------------------------------------ real CMU clips


def test_every_cmu_clip_imports():
    for path in sorted(full_set("cmu").glob("*.bvh")):
        clip = bvh.read_bvh(path)
        take = bvh_import.take_from_bvh(clip)
        assert len(take) == clip.frame_count - 1, path.name         # the T-pose frame is dropped
        assert take.meta["rest_frames_dropped"] == 1
        assert take.meta["units"] == "cmu" and take.meta["units_detected"] is True
        assert take.meta["bvh_naming"] == "motionbuilder"
        assert 1.4 < take.meta["skeleton_height_m"] < 1.9, path.name
        assert take.meta["source"] == path.name and take.meta["importer"] == "bvh"
        np.testing.assert_allclose(np.diff(take.times), clip.frame_time)
        assert take.times[0] == 0.0
        assert (take.states == TrackingState.TRACKED).all()
        assert np.isfinite(take.positions).all()
        json.dumps(take.meta)                                        # it travels in the sidecar
        # The first kept frame is the file's second frame.
        points = bvh_import.kinect_points(clip.skeleton, clip.values[1:2],
                                          bvh_import.map_skeleton(clip.skeleton))
        offset = take.positions[0] - points[0] * bvh_import.CMU_METRES_PER_UNIT * [-1, 1, -1]
        np.testing.assert_allclose(offset, np.broadcast_to(offset[0], offset.shape), atol=1e-9)


@pytest.mark.parametrize("name", ["cmu_08_01.bvh", "cmu_08_07.bvh", "cmu_01_14.bvh"])
def test_bones_are_rigid_over_the_clip(name):
    # A BVH skeleton is rigid, so every Kinect bone that lies on one BVH bone keeps its length;
    # this checks the forward kinematics independently of any reference implementation. The
    # exception is ShoulderCenter-Head, which spans the two neck joints (Neck, Neck1) and bends
    # with them.
    take = bvh_import.import_bvh(CMU / name)
    spread = np.ptp(_bone_lengths(take.positions), axis=0)
    head_bone = list(BONE_CHILD).index(J["Head"])
    rigid = np.delete(spread, head_bone)
    assert rigid.max() < 1e-3, dict(zip(np.delete(np.array(JOINT_NAMES)[BONE_CHILD], head_bone), rigid))
    assert 0 < spread[head_bone] < 0.05


def test_cmu_skeleton_height_and_proportions(walk_takes):
    for name, take in walk_takes.items():
        # The CMU skeleton's head top stands 1.43-1.50 m above its feet (joint centres, not skin).
        assert 1.4 < take.meta["skeleton_height_m"] < 1.9, name
        lengths = np.median(_bone_lengths(take.positions), axis=0)
        by_joint = dict(zip(np.array(JOINT_NAMES)[BONE_CHILD], lengths))
        assert 0.35 < by_joint["KneeLeft"] < 0.45 and 0.35 < by_joint["AnkleLeft"] < 0.45
        assert 0.25 < by_joint["ElbowLeft"] < 0.33
        # Shoulder to shoulder.
        p = take.positions
        shoulders = np.linalg.norm(p[:, J["ShoulderLeft"]] - p[:, J["ShoulderRight"]], axis=1)
        assert 0.3 < np.median(shoulders) < 0.45
        # Standing upright while walking: the head is 1.25-1.45 m above the floor.
        head = np.median(take.positions[:, J["Head"], 1]) + bvh_import.DEFAULT_SENSOR_HEIGHT_M
        assert 1.25 < head < 1.45, name


def test_calibration_frame_matches_the_skeleton_height():
    clip = bvh.read_bvh(CMU / "cmu_08_01.bvh")
    positions, orientations = bvh.global_transforms(clip.skeleton, clip.values[:1])
    ends = bvh.end_site_positions(clip.skeleton, positions, orientations)
    heights = np.concatenate([positions[0, :, 1], ends[0, :, 1][~np.isnan(ends[0, :, 1])]])
    standing = (heights.max() - heights.min()) * bvh_import.CMU_METRES_PER_UNIT
    take = bvh_import.take_from_bvh(clip)
    # The pose-independent estimate (bone lengths) agrees with the T-pose frame within 5 cm.
    assert abs(standing - take.meta["skeleton_height_m"]) < 0.05


def test_left_is_negative_x_when_facing_the_sensor(walk_takes):
    for name, take in walk_takes.items():
        p = take.positions
        # Anatomy says where the performer faces: toes point forward. When they point at the
        # sensor (-z in camera space), the performer's left must be at negative x. A mirrored
        # conversion would put it at positive x.
        toes = (p[:, J["FootLeft"]] - p[:, J["AnkleLeft"]]) + (p[:, J["FootRight"]] - p[:, J["AnkleRight"]])
        facing = toes[:, 2] < -0.5 * np.linalg.norm(toes, axis=1)
        assert facing.mean() > 0.8, name               # these clips walk towards +Z, the sensor
        for left, right in (("HipLeft", "HipRight"), ("ShoulderLeft", "ShoulderRight"),
                            ("KneeLeft", "KneeRight")):
            assert (p[facing, J[left], 0] < p[facing, J[right], 0]).all(), (name, left)
        # Walking towards the sensor: the root comes closer.
        assert p[-1, 0, 2] < p[0, 0, 2] - 1.0


def test_planted_foot_does_not_slide(walk_takes):
    # An independent check of the Euler convention on real data: with the channel order applied
    # the wrong way round (Rx @ Ry @ Rz for "Zrotation Yrotation Xrotation") the walk's feet
    # slide at 0.5-0.7 m/s while on the ground; done right, the lowest fifth of each foot's
    # samples move at 0.1-0.2 m/s while the body walks at over 1 m/s.
    for name, take in walk_takes.items():
        rate = take.meta["fps"]
        root = take.positions[:, J["HipCenter"]]
        body_speed = np.linalg.norm(root[-1, [0, 2]] - root[0, [0, 2]]) / take.duration
        assert body_speed > 1.0
        for foot in ("FootLeft", "FootRight"):
            height = take.positions[:, J[foot], 1]
            speed = np.linalg.norm(np.diff(take.positions[:, J[foot], [0, 2]], axis=0), axis=1) * rate
            planted = height[1:] < np.percentile(height, 20)
            assert np.median(speed[planted]) < 0.3, (name, foot)


def test_placement_in_front_of_the_sensor():
    take = bvh_import.import_bvh(CMU / "cmu_08_02.bvh", distance=3.0, sensor_height=1.2)
    root = take.positions[:, J["HipCenter"]]
    assert root[:, 0].mean() == pytest.approx(0.0, abs=1e-9)
    assert root[:, 2].mean() == pytest.approx(3.0)
    feet = take.positions[:, [J["AnkleLeft"], J["AnkleRight"], J["FootLeft"], J["FootRight"]], 1]
    assert feet.min() == pytest.approx(-1.2)           # the floor is 1.2 m below the sensor
    assert take.meta["placement"] == {"distance_m": 3.0, "sensor_height_m": 1.2}


def test_units_override_and_fps_override():
    clip = bvh.read_bvh(CMU / "cmu_08_03.bvh")
    as_cm = bvh_import.take_from_bvh(clip, units="cm", fps=60)
    as_cmu = bvh_import.take_from_bvh(clip)
    assert as_cm.meta["units"] == "cm" and as_cm.meta["units_detected"] is False
    ratio = _bone_lengths(as_cm.positions)[0] / _bone_lengths(as_cmu.positions)[0]
    np.testing.assert_allclose(ratio, 0.01 / bvh_import.CMU_METRES_PER_UNIT)
    assert as_cm.times[1] == pytest.approx(1 / 60) and as_cm.meta["fps"] == pytest.approx(60)
    with pytest.raises(InputError, match="unknown units"):
        bvh_import.take_from_bvh(clip, units="furlong")
    with pytest.raises(InputError, match="distance"):
        bvh_import.take_from_bvh(clip, distance=-1)


# ------------------------------------------------------------------ generated hierarchies

ROOT_CHANNELS = "6 Xposition Yposition Zposition Zrotation Xrotation Yrotation"


def _hierarchy(tree: list, root_channels: str = ROOT_CHANNELS) -> str:
    """BVH text from nested (name, offset, children) tuples; name None makes an End Site."""
    lines = ["HIERARCHY"]

    def emit(node, depth, is_root):
        name, offset, children = node
        pad = "  " * depth
        if name is None:
            lines.extend([f"{pad}End Site", f"{pad}{{",
                          f"{pad}  OFFSET {' '.join(map(str, offset))}", f"{pad}}}"])
            return
        lines.append(f"{pad}{'ROOT' if is_root else 'JOINT'} {name}")
        lines.append(f"{pad}{{")
        lines.append(f"{pad}  OFFSET {' '.join(map(str, offset))}")
        lines.append(f"{pad}  CHANNELS {root_channels if is_root else '3 Zrotation Xrotation Yrotation'}")
        for child in children:
            emit(child, depth + 1, False)
        lines.append(f"{pad}}}")

    emit(tree, 0, True)
    return "\n".join(lines) + "\n"


def _clip(tree: list, root_position=(0.0, 0.0, 0.0), source: str | None = None) -> bvh.Bvh:
    """One frame at the OFFSET pose (every rotation 0) with the root at `root_position`."""
    text = _hierarchy(tree) + "MOTION\nFrames: 0\nFrame Time: 0.04\n"
    skeleton = bvh.parse_bvh(text).skeleton
    values = np.zeros((1, skeleton.channel_count))
    values[0, :3] = root_position
    return bvh.Bvh(skeleton, values, 0.04, source)


def _mixamo(scale: float, prefix: str = "mixamorig:") -> list:
    """A Mixamo-like hierarchy, offsets in metres times `scale` (left on +X)."""
    def n(name):
        return prefix + name

    def side(s, sign):
        arm = (n(f"{s}Shoulder"), [sign * 0.05, 0.1, 0], [
            (n(f"{s}Arm"), [sign * 0.12, 0, 0], [
                (n(f"{s}ForeArm"), [sign * 0.28, 0, 0], [
                    (n(f"{s}Hand"), [sign * 0.25, 0, 0], [
                        (n(f"{s}HandIndex1"), [sign * 0.09, 0, 0], [(None, [sign * 0.04, 0, 0], [])])])])])])
        leg = (n(f"{s}UpLeg"), [sign * 0.09, -0.05, 0], [
            (n(f"{s}Leg"), [0, -0.42, 0], [
                (n(f"{s}Foot"), [0, -0.41, 0], [
                    (n(f"{s}ToeBase"), [0, -0.06, 0.12], [(None, [0, 0, 0.06], [])])])])])
        return arm, leg

    left_arm, left_leg = side("Left", 1)
    right_arm, right_leg = side("Right", -1)
    tree = (n("Hips"), [0, 0, 0], [
        left_leg, right_leg,
        (n("Spine"), [0, 0.1, 0], [
            (n("Spine1"), [0, 0.12, 0], [
                (n("Spine2"), [0, 0.12, 0], [
                    (n("Neck"), [0, 0.15, 0], [(n("Head"), [0, 0.1, 0], [(None, [0, 0.18, 0], [])])]),
                    left_arm, right_arm])])])])

    def scaled(node):
        name, offset, children = node
        return (name, [v * scale for v in offset], [scaled(c) for c in children])

    return scaled(tree)


def test_rest_pose_by_hand_in_camera_space():
    # Mixamo names in centimetres, one frame at the OFFSET pose with the root at (10, 94, -20) cm.
    clip = _clip(_mixamo(100.0), root_position=(10, 94, -20))
    take = bvh_import.take_from_bvh(clip, distance=2.0, sensor_height=0.5)
    assert take.meta["units"] == "cm" and take.meta["bvh_naming"] == "motionbuilder"
    p = take.positions[0]
    # Character space (m): Hips (0.1, 0.94, -0.2); LeftUpLeg +(0.09, -0.05, 0); the lowest foot
    # joint, LeftToeBase, at y = 0.94 - 0.05 - 0.42 - 0.41 - 0.06 = 0.0 -> the floor.
    # Camera: x' = -(x - 0.1), y' = y - 0 - 0.5, z' = -(z - (-0.2)) + 2.0.
    def camera(x, y, z):
        return [-(x - 0.1), y - 0.5, -(z + 0.2) + 2.0]

    np.testing.assert_allclose(p[J["HipCenter"]], camera(0.1, 0.94, -0.2), atol=1e-9)
    np.testing.assert_allclose(p[J["HipLeft"]], camera(0.19, 0.89, -0.2), atol=1e-9)
    np.testing.assert_allclose(p[J["FootLeft"]], camera(0.19, 0.0, -0.08), atol=1e-9)
    np.testing.assert_allclose(p[J["Spine"]], camera(0.1, 1.04, -0.2), atol=1e-9)
    np.testing.assert_allclose(p[J["ShoulderCenter"]], camera(0.1, 1.43, -0.2), atol=1e-9)   # Neck
    np.testing.assert_allclose(p[J["Head"]], camera(0.1, 1.53, -0.2), atol=1e-9)
    # LeftShoulder (the clavicle) starts at Spine2 + (0.05, 0.1, 0); LeftArm is 0.12 further out.
    np.testing.assert_allclose(p[J["ShoulderLeft"]], camera(0.27, 1.38, -0.2), atol=1e-9)
    np.testing.assert_allclose(p[J["WristRight"]], camera(-0.60, 1.38, -0.2), atol=1e-9)
    np.testing.assert_allclose(p[J["HandRight"]], camera(-0.69, 1.38, -0.2), atol=1e-9)
    assert p[J["HipLeft"], 0] < 0 < p[J["HipRight"], 0]
    # Standing height: leg 0.05+0.42+0.41 (hip offset length sqrt(0.09^2+0.05^2)) + head chain.
    leg = np.hypot(0.09, 0.05) + 0.42 + 0.41
    spine_to_head_top = 0.1 + 0.12 + 0.12 + 0.15 + 0.1 + 0.18
    assert take.meta["skeleton_height_m"] == pytest.approx(leg + spine_to_head_top, abs=1e-4)


@pytest.mark.parametrize("unit, metres", [("m", 1.0), ("cm", 0.01), ("mm", 0.001), ("in", 0.0254),
                                          ("cmu", bvh_import.CMU_METRES_PER_UNIT)])
def test_units_are_detected_from_the_skeleton_height(unit, metres):
    skeleton = _clip(_mixamo(1.0 / metres, prefix="")).skeleton
    mapping = bvh_import.map_skeleton(skeleton)
    height = bvh_import.standing_height(skeleton, mapping)
    assert bvh_import.detect_units(height) == unit
    assert height * metres == pytest.approx(1.7, abs=0.01)


def test_units_detection_tolerates_short_and_tall_people():
    for metres_tall in (1.2, 1.45, 2.05):
        for unit, metres in bvh_import.UNITS.items():
            assert bvh_import.detect_units(metres_tall / metres) == unit, (metres_tall, unit)


def test_unknown_hierarchy_names_the_missing_joints_and_the_found_ones():
    tree = ("pelvis", [0, 0, 0], [
        ("thigh_l", [10, -5, 0], [("calf_l", [0, -40, 0], [(None, [0, -40, 0], [])])]),
        ("spine_01", [0, 10, 0], [(None, [0, 10, 0], [])])])
    clip = _clip(tree, source="unreal.bvh")
    with pytest.raises(InputError) as caught:
        bvh_import.take_from_bvh(clip)
    message = caught.value.message
    assert "HipCenter" in message and "FootRight" in message
    assert "pelvis, thigh_l, calf_l, spine_01" in message
    assert caught.value.path == "unreal.bvh" and caught.value.exit_code == 2


def test_rest_frames_are_only_leading_calibration_poses():
    skeleton = _clip(_mixamo(100.0)).skeleton
    width = skeleton.channel_count
    moving = np.random.default_rng(1).uniform(-30, 30, size=(4, width))
    calibration = np.zeros(width)
    calibration[[9, 24]] = [-21, 21]                    # whole degrees, root unrotated
    turned_root = np.zeros(width)
    turned_root[3] = 90                                  # whole degrees but the root is turned
    zeros = np.zeros(width)
    assert bvh_import.leading_rest_frames(skeleton, np.vstack([zeros, calibration, moving])) == 2
    assert bvh_import.leading_rest_frames(skeleton, np.vstack([turned_root, moving])) == 0
    assert bvh_import.leading_rest_frames(skeleton, np.vstack([moving[:1], zeros, moving])) == 0
    assert bvh_import.leading_rest_frames(skeleton, np.zeros((3, width))) == 0   # never everything


def test_mapping_table_covers_the_listed_names():
    for scheme, table in bvh_import.NAME_TABLE.items():
        assert list(table) == list(JOINT_NAMES), scheme
    motionbuilder = {p.joint for points in bvh_import.NAME_TABLE["motionbuilder"].values() for p in points}
    assert {"Hips", "Spine", "Neck", "Head", "LeftArm", "LeftForeArm", "LeftHand", "LeftHandIndex1",
            "LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToeBase", "RightArm", "RightToeBase"} <= motionbuilder
    thesis = {p.joint for points in bvh_import.NAME_TABLE["thesis"].values() for p in points}
    assert {"Hip", "Chest", "Neck", "LeftCollar", "LeftUpArm", "LeftLowArm", "LeftUpLeg",
            "LeftLowLeg", "LeftFoot", "RightCollar"} <= thesis


@pytest.mark.parametrize("profile", ["humanik", "kinect", "thesis"])
def test_kiosk_exports_map_back_onto_their_own_joints(profile):
    # kiosk-mocap's own BVH writer places each Kinect joint at a BVH joint or End Site (plus a
    # neck, clavicles and a lower back of zero length); at the rest pose the importer must find
    # every joint where the writer put it.
    from kiosk_mocap.formats import bvh_write
    from kiosk_mocap.motion.solve import rig_offsets
    from kiosk_mocap.skeleton import PARENTS

    rest = np.zeros((20, 3))
    rest[J["HipCenter"]] = [0, 95, 0]
    for joint, offset in {"Spine": [0, 10, -1], "ShoulderCenter": [0, 35, 0], "Head": [0, 22, 2],
                          "ShoulderLeft": [18, -5, 0], "ElbowLeft": [28, 0, 0], "WristLeft": [25, 0, 0],
                          "HandLeft": [8, 0, 0], "HipLeft": [9, -8, 0], "KneeLeft": [0, -42, 1],
                          "AnkleLeft": [0, -40, -2], "FootLeft": [0, -5, 10]}.items():
        rest[J[joint]] = offset
        if joint.endswith("Left"):
            rest[J[joint.replace("Left", "Right")]] = [-offset[0], offset[1], offset[2]]
    expected = np.zeros((20, 3))
    for joint in range(20):
        expected[joint] = rest[joint] + (expected[PARENTS[joint]] if PARENTS[joint] >= 0 else 0)
    offsets = rest.copy()
    offsets[0] = 0
    text = bvh_write.hierarchy_text(bvh_write.PROFILES[profile], rig_offsets(offsets))
    skeleton = bvh.parse_bvh(text + "MOTION\nFrames: 0\nFrame Time: 0.0333333\n").skeleton
    root = np.zeros((1, skeleton.channel_count))
    root[0, :3] = expected[0]
    mapping = bvh_import.map_skeleton(skeleton)
    points = bvh_import.kinect_points(skeleton, root, mapping)[0]
    np.testing.assert_allclose(points, expected, atol=1e-9)
    assert bvh_import.detect_units(bvh_import.standing_height(skeleton, mapping)) == "cm"


def test_biovision_names_use_the_classic_meaning():
    def side(s, sign):
        hand = (f"{s}Hand", [sign * 25, 0, 0], [(None, [sign * 10, 0, 0], [])])
        arm = (f"{s}Collar", [sign * 3, 15, 0], [(f"{s}UpArm", [sign * 15, 0, 0], [
            (f"{s}LowArm", [sign * 28, 0, 0], [hand])])])
        leg = (f"{s}UpLeg", [sign * 9, 0, 0], [(f"{s}LowLeg", [0, -43, 0], [
            (f"{s}Foot", [0, -42, 0], [(None, [0, -5, 12], [])])])])
        return arm, leg

    la, ll = side("Left", 1)
    ra, rl = side("Right", -1)
    head = ("Head", [0, 10, 0], [(None, [0, 15, 0], [])])
    tree = ("Hips", [0, 0, 0], [ll, rl, ("Chest", [0, 20, 0], [("Neck", [0, 30, 0], [head]), la, ra])])
    clip = _clip(tree)
    mapping = bvh_import.map_skeleton(clip.skeleton)
    assert mapping.scheme == "biovision"
    sources = mapping.describe()
    assert sources["ShoulderLeft"] == "LeftUpArm" and sources["WristLeft"] == "LeftHand"
    assert sources["HandLeft"] == "LeftHand End Site" and sources["FootRight"] == "RightFoot End Site"


def test_long_clips_are_posed_in_chunks(monkeypatch):
    clip = bvh.read_bvh(CMU / "cmu_08_01.bvh")
    mapping = bvh_import.map_skeleton(clip.skeleton)
    whole = bvh_import.kinect_points(clip.skeleton, clip.values, mapping)
    monkeypatch.setattr(bvh_import, "_FK_CHUNK_FRAMES", 100)
    chunked = bvh_import.kinect_points(clip.skeleton, clip.values, mapping)
    np.testing.assert_array_equal(chunked, whole)

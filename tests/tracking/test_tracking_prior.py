"""The last frame's skeleton as a prior on the limb pixels' parts."""

import numpy as np
import pytest

from kiosk_mocap.body.motion import Motion
from kiosk_mocap.body.parts import MIRROR_PART, PART, PART_COUNT, PART_NAMES
from kiosk_mocap.body.stage import StageOptions, build_sequence
from kiosk_mocap.skeleton import JOINT_INDEX, JOINT_NAMES
from kiosk_mocap.tracking.features import pixel_points
from kiosk_mocap.tracking.prior import (BONE_END, BONE_START, FLOOR, LIMB_PARTS, SIGMA_M,
                                        predict, skeleton_prior, squared_bone_distances)
from realdata import DATA

CLASSES = PART_COUNT + 1


def test_squared_distances_match_a_dense_walk_along_each_segment():
    rng = np.random.default_rng(3)
    points = rng.normal(scale=0.4, size=(200, 3)) + [0.1, 0.2, 2.6]
    start = rng.normal(scale=0.3, size=(6, 3)) + [0.0, 0.0, 2.5]
    end = start + rng.normal(scale=0.2, size=(6, 3))
    end[2] = start[2]                                   # a joint's own part: a point
    t = np.linspace(0.0, 1.0, 20001)
    dense = start[:, None, :] + t[None, :, None] * (end - start)[:, None, :]   # (B, T, 3)
    want = np.array([[np.min(np.sum((s - p) ** 2, axis=1)) for s in dense] for p in points])
    got = squared_bone_distances(points, start, end)
    assert got.shape == (200, 6) and got.dtype == np.float32
    np.testing.assert_allclose(np.sqrt(got), np.sqrt(want), atol=2e-5)


def _skeleton():
    """A skeleton whose left forearm runs along x at y = 0 and right forearm at y = 0.2."""
    sk = np.full((20, 3), np.nan)
    sk[JOINT_INDEX["ElbowLeft"]] = [0.0, 0.0, 2.0]
    sk[JOINT_INDEX["WristLeft"]] = [0.3, 0.0, 2.0]
    sk[JOINT_INDEX["ElbowRight"]] = [0.0, 0.2, 2.0]
    sk[JOINT_INDEX["WristRight"]] = [0.3, 0.2, 2.0]
    return sk


def test_a_pixel_on_the_left_forearm_gets_the_left_share_by_hand():
    probs = np.zeros((1, CLASSES), np.float32)
    probs[0, PART["arm_left_lower"]] = 0.3
    probs[0, PART["arm_right_lower"]] = 0.3
    probs[0, PART["torso_left_upper"]] = 0.4
    out = skeleton_prior(np.array([[0.15, 0.0, 2.0]]), probs, _skeleton())
    # on the left bone: exp(0) + 0.05; 0.2 m from the right one: exp(-0.5 * 2^2) + 0.05
    left, right = 1.0 + FLOOR, np.exp(-2.0) + FLOOR
    assert SIGMA_M == 0.1
    assert out[0, PART["arm_left_lower"]] == pytest.approx(0.6 * left / (left + right), abs=1e-6)
    assert out[0, PART["arm_right_lower"]] == pytest.approx(0.6 * right / (left + right), abs=1e-6)
    assert out[0, PART["torso_left_upper"]] == pytest.approx(0.4)          # not a limb part
    assert probs[0, PART["arm_left_lower"]] == pytest.approx(0.3)           # input untouched


def test_parts_of_unknown_bones_keep_the_forests_share_and_mass_is_kept():
    rng = np.random.default_rng(5)
    probs = rng.random((50, CLASSES)).astype(np.float32)
    probs /= probs.sum(axis=1, keepdims=True)
    points = rng.normal(scale=0.2, size=(50, 3)) + [0.1, 0.1, 2.0]
    out = skeleton_prior(points, probs, _skeleton())
    seen = np.isin(LIMB_PARTS, [PART["arm_left_lower"], PART["arm_right_lower"],
                                PART["elbow_left"], PART["elbow_right"],
                                PART["wrist_left"], PART["wrist_right"]])
    others = np.setdiff1d(np.arange(CLASSES), LIMB_PARTS[seen])
    np.testing.assert_array_equal(out[:, others], probs[:, others])
    np.testing.assert_allclose(out[:, LIMB_PARTS[seen]].sum(axis=1),
                               probs[:, LIMB_PARTS[seen]].sum(axis=1), rtol=1e-5)
    assert not np.allclose(out, probs)
    assert skeleton_prior(points, probs, None) is probs
    assert skeleton_prior(points, probs, np.full((20, 3), np.nan)) is probs


def test_bone_table_follows_the_part_names():
    for part, a, b in zip(LIMB_PARTS, BONE_START, BONE_END):
        name = PART_NAMES[part]
        side = "Left" if "left" in name else "Right"
        kind = name.split("_")[0]
        assert side in JOINT_NAMES[a] and side in JOINT_NAMES[b]
        if kind in ("shoulder", "elbow", "wrist", "knee", "ankle"):
            assert a == b and JOINT_NAMES[a] == kind.title() + side
    assert len(LIMB_PARTS) == 22 and len(set(LIMB_PARTS.tolist())) == 22


def test_on_real_motion_the_true_skeleton_tells_a_confused_forest_the_side():
    """Render a real CMU frame; give every limb pixel half its true part and half the other
    side's (the confusion the forest makes most) and the true skeleton as the prior: most
    limb pixels must come out on their own side."""
    motion = Motion.load(DATA / "cmu" / "cmu_01_01.bvh")
    seq = build_sequence(motion, StageOptions(distance=2.5, yaw_deg=30, body=4, noise=False,
                                              seed=9, width=320))
    frame = seq.frame(630)                # walking towards the sensor, 2.2 m away
    rows, cols = np.nonzero(np.isin(frame.part, LIMB_PARTS))
    part = frame.part[rows, cols].astype(np.int64)
    points = pixel_points(frame.mm, rows, cols, seq.camera.intrinsics)
    probs = np.zeros((len(part), CLASSES), np.float32)
    probs[np.arange(len(part)), part] = 0.5
    probs[np.arange(len(part)), np.asarray(MIRROR_PART)[part]] += 0.5
    out = skeleton_prior(points, probs, frame.joints[0])
    own = out[np.arange(len(part)), part]
    assert len(part) > 300
    assert np.mean(own > 0.5) > 0.85


def test_the_prior_skeleton_is_half_a_step_ahead():
    previous = np.zeros((20, 3))
    earlier = np.zeros((20, 3))
    earlier[3] = [0.1, -0.2, 0.04]                     # moved on by (-0.1, 0.2, -0.04)
    earlier[5] = np.nan                                # not seen then: stays put
    previous[6] = np.nan                               # not seen now: none
    got = predict(previous, earlier)
    np.testing.assert_allclose(got[3], [-0.05, 0.1, -0.02])
    np.testing.assert_array_equal(got[5], [0.0, 0.0, 0.0])
    assert np.isnan(got[6]).all()
    assert predict(previous, None) is previous and predict(None, earlier) is None

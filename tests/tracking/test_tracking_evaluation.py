"""The evaluation's tally, against a hand count."""

import numpy as np
import pytest

from kiosk_mocap.skeleton import JOINT_COUNT, JOINT_INDEX, TrackingState
from kiosk_mocap.tracking.evaluation import Tally, in_view
from kiosk_mocap.body.camera import kinect_intrinsics

HEAD, HIP = JOINT_INDEX["Head"], JOINT_INDEX["HipCenter"]


def _frame(hip_error_m, head_in_view, others_error_m=0.02):
    truth = np.zeros((JOINT_COUNT, 3))
    positions = np.zeros((JOINT_COUNT, 3))
    positions[:, 0] = others_error_m
    positions[HIP, 0] = hip_error_m
    view = np.ones(JOINT_COUNT, bool)
    view[HEAD] = head_in_view
    return truth, positions, positions, np.full(JOINT_COUNT, TrackingState.TRACKED, np.uint8), view


def test_frames_with_the_head_out_of_view_are_counted_apart():
    t = Tally()
    # three frames with the head in view (HipCenter 5, 5 and 20 cm off), two without it
    # (HipCenter 20 and 30 cm off, and every other joint 15 cm off in the second)
    for args in ((0.05, True), (0.05, True), (0.20, True), (0.20, False), (0.30, False, 0.15)):
        t.add(*_frame(*args))
    other = Tally()
    other.add(*_frame(0.05, False))
    t.merge(other)
    r = t.report()
    out, whole = r["head_out_of_view"], r["head_in_view"]
    assert (out["frames"], whole["frames"], r["frames"]) == (3, 3, 6)
    # by hand: head in view, 20 joints a frame, misses: HipCenter once
    assert whole["all_within_10cm"] == pytest.approx(round(59 / 60, 4))
    assert whole["HipCenter_within_10cm"] == pytest.approx(round(2 / 3, 4))
    # head out: 19 joints a frame scored; frame 1 misses HipCenter, frame 2 all 19, frame 3 none
    assert out["all_within_10cm"] == pytest.approx(round((18 + 0 + 19) / 57, 4))
    assert out["HipCenter_within_10cm"] == pytest.approx(round(1 / 3, 4))
    assert out["Spine_within_10cm"] == pytest.approx(round(2 / 3, 4))
    assert r["all_within_10cm"] == pytest.approx(round((59 + 37) / 117, 4))


def test_in_view_by_projection():
    intr = kinect_intrinsics(320)
    joints = np.array([[0.0, 0.0, 2.0], [0.0, 5.0, 2.0], [0.0, 0.0, 6.0], [np.nan, 0, 2]])
    assert in_view(joints, intr).tolist() == [True, False, False, False]

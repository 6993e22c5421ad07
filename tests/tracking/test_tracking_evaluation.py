"""The evaluation's tally, against a hand count."""

import numpy as np
import pytest

from kiosk_mocap.body.camera import kinect_intrinsics
from kiosk_mocap.skeleton import JOINT_COUNT, JOINT_INDEX, TrackingState
from kiosk_mocap.tracking.evaluation import Tally, in_view

HIP = JOINT_INDEX["HipCenter"]


def _frame(hip_error_m, others_error_m=0.02):
    truth = np.zeros((JOINT_COUNT, 3))
    positions = np.zeros((JOINT_COUNT, 3))
    positions[:, 0] = others_error_m
    positions[HIP, 0] = hip_error_m
    states = np.full(JOINT_COUNT, TrackingState.TRACKED, np.uint8)
    return truth, positions, positions, states, np.ones(JOINT_COUNT, bool)


def test_frames_cut_off_at_the_top_are_counted_apart():
    t = Tally()
    # three whole frames (HipCenter 5, 5 and 20 cm off), two cut off at the top (HipCenter
    # 20 and 30 cm off, and every other joint 15 cm off in the second)
    for hip, others, cut in ((0.05, 0.02, False), (0.05, 0.02, False), (0.20, 0.02, False),
                             (0.20, 0.02, True), (0.30, 0.15, True)):
        t.add(*_frame(hip, others), cut_at_top=cut)
    other = Tally()
    other.add(*_frame(0.05), cut_at_top=True)
    t.merge(other)
    r = t.report()
    cut, whole = r["cut_at_top"], r["not_cut_at_top"]
    assert (cut["frames"], whole["frames"], r["frames"]) == (3, 3, 6)
    # by hand, 20 joints a frame: whole, HipCenter misses once
    assert whole["all_within_10cm"] == pytest.approx(round(59 / 60, 4))
    assert whole["HipCenter_within_10cm"] == pytest.approx(round(2 / 3, 4))
    # cut: the first misses HipCenter, the second every joint, the third none
    assert cut["all_within_10cm"] == pytest.approx(round((19 + 0 + 20) / 60, 4))
    assert cut["HipCenter_within_10cm"] == pytest.approx(round(1 / 3, 4))
    assert cut["Spine_within_10cm"] == pytest.approx(round(2 / 3, 4))
    assert r["all_within_10cm"] == pytest.approx(round((59 + 39) / 120, 4))


def test_in_view_by_projection():
    intr = kinect_intrinsics(320)
    joints = np.array([[0.0, 0.0, 2.0], [0.0, 5.0, 2.0], [0.0, 0.0, 6.0], [np.nan, 0, 2]])
    assert in_view(joints, intr).tolist() == [True, False, False, False]


def test_frames_seen_by_a_busy_tracker_come_one_to_max_periods_apart():
    from kiosk_mocap.tracking.evaluation import frames_seen
    assert frames_seen(5, 1, 0) == [0, 1, 2, 3, 4]
    seen = frames_seen(300, 3, 7)
    gaps = np.diff(seen)
    assert seen[0] == 0 and seen[-1] >= 297 and set(gaps) == {1, 2, 3}
    assert frames_seen(300, 3, 7) == seen                          # the case's seed, the same

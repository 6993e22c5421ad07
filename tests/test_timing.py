"""Frame rate, dropped frames and the common rate to export at, by hand and on real Kinect data."""

import numpy as np
import pytest

from kiosk_mocap.motion.timing import (
    dropped_frames, measured_frame_rate, median_frame_interval, nearest_common_rate)
from realdata import DATA

MSRC12 = DATA / "msrc12"


def msrc12_times(name: str) -> np.ndarray:
    """Seconds: the first column of an MSRC-12 recording is microseconds."""
    return np.loadtxt(MSRC12 / name, usecols=(0,)) / 1e6


def test_rate_is_one_over_the_median_interval():
    assert measured_frame_rate([0.0, 0.1, 0.2, 0.3]) == pytest.approx(10.0)
    # One long gap and jitter do not move the median: intervals .1 .1 .3 .12 .08 -> median .1
    assert measured_frame_rate([0.0, 0.1, 0.2, 0.5, 0.62, 0.7]) == pytest.approx(10.0)
    assert median_frame_interval([0.0, 0.04, 0.07, 0.1]) == pytest.approx(0.03)


def test_repeated_time_stamps_say_nothing_about_the_rate():
    assert measured_frame_rate([0.0, 0.0, 0.1, 0.2, 0.2, 0.3]) == pytest.approx(10.0)


@pytest.mark.parametrize("times, problem", [
    ([], "at least two frames"),
    ([1.0], "at least two frames"),
    ([2.0, 2.0, 2.0], "at least two frames"),
    ([0.0, 0.2, 0.1], "backwards"),
    ([0.0, float("nan")], "finite"),
    ([[0.0, 1.0]], "1-D"),
])
def test_rate_needs_increasing_times(times, problem):
    with pytest.raises(ValueError, match=problem):
        measured_frame_rate(times)


def test_dropped_frames_count_the_missing_intervals():
    # Interval 1: gaps of 2 and 3 intervals miss 1 and 2 frames.
    assert dropped_frames([0, 1, 2, 4, 5, 8]) == 3
    # Jitter under half an interval is not a drop; 1.6 intervals rounds to 2 (one drop).
    assert dropped_frames([0.0, 1.0, 2.4, 3.0, 4.6, 5.6]) == 1
    assert dropped_frames([0.0, 1.0, 2.0]) == 0
    assert dropped_frames([]) == 0
    assert dropped_frames([5.0]) == 0
    assert dropped_frames([1.0, 1.0, 1.0]) == 0          # no interval to measure, nothing missing


def test_dropped_frames_against_a_nominal_rate():
    times = np.array([0, 2, 4, 6, 8]) / 30.0               # a 15 Hz stream from a 30 Hz sensor
    assert dropped_frames(times) == 0                      # its own median says it is complete
    assert dropped_frames(times, frame_rate=30.0) == 4     # every other frame is missing
    with pytest.raises(ValueError, match="positive"):
        dropped_frames(times, frame_rate=0)
    with pytest.raises(ValueError, match="backwards"):
        dropped_frames([0.0, 2.0, 1.0])


@pytest.mark.parametrize("fps, common", [
    (29.97, 30), (30.26, 30), (33.0, 30), (59.94, 60), (23.976, 24), (25.1, 25), (27.0, 25),
    (119.0, 120), (240.0, 240), (47.0, 48), (93.0, 90), (96.0, 100), (14.0, 15),
])
def test_nearest_common_rate(fps, common):
    assert nearest_common_rate(fps) == common


@pytest.mark.parametrize("fps", [0.0, -30.0, float("nan"), float("inf")])
def test_nearest_common_rate_needs_a_rate(fps):
    with pytest.raises(ValueError, match="positive"):
        nearest_common_rate(fps)


def test_real_kinect_recordings_run_at_30_hz():
    for path in sorted(MSRC12.glob("*.csv")):
        times = msrc12_times(path.name)
        fps = measured_frame_rate(times)
        assert 29.5 < fps < 30.5, path.name
        assert nearest_common_rate(fps) == 30, path.name
        assert 0 <= dropped_frames(times) < len(times) // 10, path.name


def test_real_recording_drops_counted_from_its_gaps():
    # P1_1_3A_p06: the longest interval is 45 ms, under 1.5 frames at 33 ms: nothing dropped.
    steady = msrc12_times("P1_1_3A_p06.csv")
    assert np.diff(steady).max() == pytest.approx(0.045048)
    assert dropped_frames(steady) == 0
    # P1_2_10_p16: a single interval is longer than 1.5 frames (62.2 ms, 1.87 frames): one drop.
    gappy = msrc12_times("P1_2_10_p16.csv")
    interval = median_frame_interval(gappy)
    long_gaps = np.diff(gappy)[np.diff(gappy) > 1.5 * interval]
    assert long_gaps == pytest.approx([0.062161])
    assert dropped_frames(gappy) == 1
    assert dropped_frames(gappy, frame_rate=30.0) == 1

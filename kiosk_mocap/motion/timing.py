"""Frame timing of a take: its real frame rate, dropped frames, the rate to export at.

A Kinect v1 delivers skeletons at a nominal 30 Hz, but the frame times a recorder sees jitter by
several milliseconds and frames go missing when the host is busy. The median interval ignores
both the jitter and the occasional long gap, where a mean would be pulled towards the gaps.
"""

from __future__ import annotations

import numpy as np

# Frame rates that animation packages, video and mocap systems offer.
COMMON_RATES: tuple[int, ...] = (12, 15, 24, 25, 30, 48, 50, 60, 72, 90, 100, 120, 144, 180, 200,
                                 240, 250, 300, 360, 480, 500, 960, 1000)


def _intervals(times) -> np.ndarray:
    times = np.asarray(times, dtype=np.float64)
    if times.ndim != 1:
        raise ValueError(f"times must be 1-D, got shape {times.shape}")
    if not np.isfinite(times).all():
        raise ValueError("times must be finite")
    return np.diff(times)


def median_frame_interval(times) -> float:
    """The median of the positive intervals between frames, in the unit of `times`.

    Intervals of zero (two frames with the same time stamp) say nothing about the rate and are
    left out; ValueError when no positive interval remains.
    """
    intervals = _intervals(times)
    if (intervals < 0).any():
        raise ValueError("times go backwards")
    positive = intervals[intervals > 0]
    if positive.size == 0:
        raise ValueError("need at least two frames with increasing times to measure a frame rate")
    return float(np.median(positive))


def measured_frame_rate(times) -> float:
    """Frames per second, from the median frame interval (times in seconds)."""
    return 1.0 / median_frame_interval(times)


def dropped_frames(times, frame_rate: float | None = None) -> int:
    """How many frames are missing: a gap of k frame intervals counts k - 1.

    The interval is the nominal one (1 / frame_rate) when given, else the median interval. A gap
    is rounded to whole intervals, so jitter below half an interval never counts as a drop.
    Fewer than two frames drop nothing.
    """
    intervals = _intervals(times)
    if intervals.size == 0:
        return 0
    if (intervals < 0).any():
        raise ValueError("times go backwards")
    if frame_rate is None:
        if not (intervals > 0).any():
            return 0
        interval = median_frame_interval(times)
    else:
        if not np.isfinite(frame_rate) or frame_rate <= 0:
            raise ValueError(f"frame_rate must be a positive number, got {frame_rate!r}")
        interval = 1.0 / frame_rate
    steps = np.rint(intervals / interval)
    return int(np.maximum(steps - 1, 0).sum())


def nearest_common_rate(fps: float) -> int:
    """The common frame rate closest to `fps` by ratio (29.97 -> 30, 59.94 -> 60, 33 -> 30)."""
    if not np.isfinite(fps) or fps <= 0:
        raise ValueError(f"a frame rate must be a positive number, got {fps!r}")
    distances = np.abs(np.log(np.asarray(COMMON_RATES, dtype=np.float64) / fps))
    return COMMON_RATES[int(np.argmin(distances))]

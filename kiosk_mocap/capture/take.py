"""Depth frames from a Kinect (real or virtual) tracked into a take: the capture loop.

One depth stream in, one take out: every frame read from the stream goes through the skeleton
tracker; the take's times are the device's frame times (so frames the USB bus or the host lost
show as gaps in time, as in a recording), its positions the smoothed skeleton in camera space
(metres, the tracker's joint filter applied) and its states the tracker's. Frames without a skeleton are all NotTracked. The
sensor's model, serial and calibration, its gravity vector when the accelerometer can be read,
and the stream's frame and packet counts go into the take's metadata, hence the sidecar.
"""

from __future__ import annotations

import numpy as np

from ..sensor.kinect import Kinect
from ..sensor.motor import MotorUnavailable
from ..sensor.transport import UsbError
from ..skeleton import JOINT_COUNT, Take, TrackingState
from ..tracking.tracker import Tracker

FRAME_TIMEOUT_S = 2.0


def sensor_meta(kinect: Kinect) -> dict:
    """What the take's sidecar should say about the sensor."""
    cal = kinect.calibration
    return {"model": kinect.model, "serial": kinect.serial,
            "calibration": {"source": cal.source, "const_shift": int(cal.const_shift),
                            **{k: float(v) for k, v in vars(cal.zero_plane).items()}}}


def capture_take(kinect: Kinect, tracker: Tracker, frames: int, when_full: str = "drop",
                 timeout_s: float = FRAME_TIMEOUT_S) -> Take:
    """Read `frames` depth frames from `kinect` and track them into a take. `when_full`: what
    the stream does with a frame that arrives while the tracker is still busy with earlier
    ones, as `Kinect.start_depth` takes it ("drop" keeps up with a live sensor; "wait" tracks
    every frame of a virtual one that is not paced by the clock)."""
    times = np.zeros(frames)
    smoothed = np.zeros((frames, JOINT_COUNT, 3))
    states = np.zeros((frames, JOINT_COUNT), np.uint8)
    with kinect.start_depth(when_full=when_full) as stream:
        for k in range(frames):
            frame = stream.read(timeout=timeout_s)
            tracked = tracker.update(frame.mm, frame.time_s)
            times[k] = frame.time_s
            seen = tracked.states != TrackingState.NOT_TRACKED
            smoothed[k][seen] = tracked.smoothed[seen]
            states[k] = tracked.states
        counts = stream.snapshot()
    meta = {"sensor": sensor_meta(kinect),
            "stream": {"frames": counts.frames, "dropped_frames": counts.dropped_frames,
                       "partial_frames": counts.partial_frames,
                       "lost_packets": counts.lost_packets}}
    if kinect.motor_available:
        try:
            meta["gravity"] = [float(g) for g in kinect.gravity()]
        except (MotorUnavailable, UsbError):
            pass                    # the take is still good without it; the sidecar says null
    return Take(times, smoothed, states, meta)

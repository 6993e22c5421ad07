"""The tracker told when each frame was taken: at the sensor's rate it is the tracker told
nothing; with frames skipped, what the last frames predict looks as far ahead."""

import numpy as np
import pytest

from kiosk_mocap.body.motion import Motion
from kiosk_mocap.body.noise import sense
from kiosk_mocap.body.scene import render_people
from kiosk_mocap.body.stage import StageOptions, build_sequence
from kiosk_mocap.skeleton import TrackingState
from kiosk_mocap.tracking.tracker import FRAME_S, Tracker
from realdata import DATA


@pytest.fixture(scope="module")
def walk():
    """The intrinsics and 10 frames of the empty room, then 60 of a validation walk."""
    seq = build_sequence(Motion.load(DATA / "cmu" / "cmu_08_02.bvh"),
                         StageOptions(distance=2.5, body=3, seed=1, width=640))
    empty = render_people(seq.background, [])
    lead = [sense(empty.depth, empty.cos, seq.camera, seq.model, seq.noise, seq.rng).mm
            for _ in range(10)]
    return seq.camera.intrinsics, lead + [seq.frame(k).mm for k in range(60)]


def _track(intrinsics, frames, times):
    tracker = Tracker(intrinsics)
    return [tracker.update(f, t) for f, t in zip(frames, times)]


def test_frame_times_at_the_sensors_rate_change_nothing(walk):
    intrinsics, frames = walk
    untimed = _track(intrinsics, frames, [None] * len(frames))
    timed = _track(intrinsics, frames, [100.0 + k * FRAME_S for k in range(len(frames))])
    assert sum(int((f.states > 0).sum()) for f in untimed[10:]) > 300   # a skeleton to compare
    for a, b in zip(untimed, timed):
        np.testing.assert_array_equal(a.states, b.states)
        np.testing.assert_allclose(a.positions, b.positions, atol=1e-9)


def test_a_busy_service_told_the_frame_times_keeps_the_torso_tracked(walk):
    """A service that falls behind tracks frames 1, 3 or 2 periods apart. Told when each was
    taken, the torso of a walking person (steady, well seen) is reported Tracked in every
    frame once the skeleton has settled; taken as consecutive, the reporting window looks in
    the wrong place whenever the gap changes, and the torso is reported Inferred in some."""
    intrinsics, frames = walk
    picked, k, gaps = list(range(10)), 10, [1, 3, 2, 1, 3, 1, 1, 3, 2, 3]
    while k < len(frames):
        picked.append(k)
        k += gaps[(len(picked) - 11) % len(gaps)]
    torso = [0, 1, 2]                                   # HipCenter, Spine, ShoulderCenter
    settled = slice(10 + 7, None)                       # a skeleton from the 7th frame on
    told = _track(intrinsics, [frames[k] for k in picked], [k * FRAME_S for k in picked])
    assert all((f.states[torso] == TrackingState.TRACKED).all() for f in told[settled])
    untold = _track(intrinsics, [frames[k] for k in picked], [None] * len(picked))
    assert not all((f.states[torso] == TrackingState.TRACKED).all() for f in untold[settled])

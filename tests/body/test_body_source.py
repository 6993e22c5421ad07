"""The performer source for the virtual Kinect: raw frames through the real driver."""

import numpy as np

from kiosk_mocap.body.source import DEMO_MOTION, performer_source
from kiosk_mocap.sensor import protocol as P
from kiosk_mocap.sensor.depth import raw_to_mm_table
from kiosk_mocap.sensor.kinect import Kinect
from kiosk_mocap.sensor.sources import RAW11, FrameSource
from kiosk_mocap.sensor.virtual import VirtualKinect, VirtualTransport
from realdata import DATA



def test_demo_source_frames_and_timing():
    src = performer_source(None, lead_in_s=0.1)
    assert isinstance(src, FrameSource) and DEMO_MOTION.exists()
    it = src.frames()
    frames = [next(it) for _ in range(8)]
    assert all(f.units == RAW11 and f.depth.shape == (480, 640) for f in frames)
    assert [f.time_s for f in frames] == [k / 30 for k in range(8)]
    table = raw_to_mm_table(src.calibration)
    assert all(int(f.depth.max()) <= 2047 for f in frames)
    # the lead-in is the empty room; the performer is nearer than the wall afterwards
    assert frames[0].depth.min() > 0


def test_motion_source_streams_through_the_driver():
    src = performer_source(DATA / "cmu" / "cmu_08_01.bvh", distance=2.0, loop=False,
                           lead_in_s=0.0)
    expect = next(src.frames())
    vk = VirtualKinect(source=performer_source(DATA / "cmu" / "cmu_08_01.bvh", distance=2.0,
                                               loop=False, lead_in_s=0.0))
    with Kinect.open(VirtualTransport(vk)) as k:
        with k.start_depth(max_queue=4) as stream:
            frame = stream.read(timeout=10)
    assert vk.calibration == src.calibration
    assert np.array_equal(frame.raw, expect.depth)
    assert np.array_equal(frame.mm, raw_to_mm_table(src.calibration)[expect.depth])

"""The capture loop (virtual Kinect -> tracker -> take) and the demo that runs it."""

import json
import math

import numpy as np
import pytest

from kiosk_mocap.body.source import performer_source
from kiosk_mocap.capture import capture_take
from kiosk_mocap.cli import main
from kiosk_mocap.formats.bvh import read_bvh
from kiosk_mocap.formats.kinect_xml import read_take, write_take
from kiosk_mocap.motion.space import levelling_rotation
from kiosk_mocap.sensor.kinect import Kinect
from kiosk_mocap.sensor.virtual import VirtualKinect, VirtualTransport
from kiosk_mocap.skeleton import JOINT_INDEX, TrackingState
from kiosk_mocap.tracking.tracker import Tracker
from realdata import DATA



def test_a_capture_is_a_take_with_device_times_sensor_and_gravity(tmp_path):
    # A real CMU walk (validation subject, never trained on) facing a sensor on a stand pitched
    # 10 degrees down.
    performer = performer_source(DATA / "cmu" / "cmu_08_03.bvh", loop=False, lead_in_s=0.5,
                                 tilt_deg=-10.0, sensor_height=1.2)
    vk = VirtualKinect(source=performer)
    vk.base_pitch_deg = -10.0
    frames = performer.lead_in + 45
    with Kinect.open(VirtualTransport(vk)) as kinect:
        take = capture_take(kinect, Tracker(kinect.intrinsics), frames, when_full="wait")
    assert len(take) == frames
    # Device frame times: whole 30 Hz steps (nothing lost on a virtual bus not paced by a clock).
    np.testing.assert_allclose(np.diff(take.times), 1 / 30, atol=1e-4)
    assert take.meta["stream"]["frames"] == frames and take.meta["stream"]["dropped_frames"] == 0
    assert take.meta["sensor"]["model"] == "1414" and take.meta["sensor"]["serial"] == vk.camera_serial
    assert take.meta["sensor"]["calibration"]["source"] == "device"
    # Gravity is the way things fall, by hand for a sensor pitched down by 10 degrees: the
    # floor is ahead of it and below, (0, -cos 10, +sin 10) g.
    g = np.array(take.meta["gravity"])
    pitch = math.radians(-10.0)
    np.testing.assert_allclose(g / np.linalg.norm(g), [0, -math.cos(pitch), -math.sin(pitch)],
                               atol=2e-3)
    assert g[2] > 0
    # ... and levels the sensor: camera +Y turned by 10 degrees toward +Z becomes straight up.
    up = levelling_rotation(g) @ np.array([0.0, math.cos(pitch), math.sin(pitch)])
    np.testing.assert_allclose(up, [0, 1, 0], atol=2e-3)
    # The empty room first: nobody tracked; then a skeleton, picked up within half a second of
    # the performer stepping in and kept.
    assert (take.states[:performer.lead_in] == TrackingState.NOT_TRACKED).all()
    found = (take.states[performer.lead_in:] != TrackingState.NOT_TRACKED).any(axis=1)
    assert found[15:].all()
    # Its hip centre is where the performer's is (about 2.5 m out), in camera space.
    walk = performer.sequences[0]
    hip = JOINT_INDEX["HipCenter"]
    truth = np.stack([walk.joints(i)[0, hip] for i in range(45)])
    err = np.linalg.norm(take.positions[performer.lead_in:, hip] - truth, axis=-1)[found]
    assert np.median(err) < 0.15
    # It is a take like any other: written, read back, the sidecar keeps sensor and gravity.
    write_take(take, tmp_path / "t.xml")
    back = read_take(tmp_path / "t.xml")
    np.testing.assert_array_equal(back.states, take.states)
    assert back.meta["sensor"]["serial"] == vk.camera_serial
    np.testing.assert_allclose(back.gravity(), g)


def test_the_demo_runs_sensor_to_bvh(tmp_path, capsys):
    out = tmp_path / "demo"
    assert main(["demo", "-o", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "virtual Kinect" in printed and "within 10 cm" in printed
    for stem in ("virtual-kinect", "cmu-walk", "kinect-gesture"):
        take = read_take(out / f"{stem}.xml")
        assert len(take) > 30
        for profile in ("humanik", "kinect", "thesis"):
            bvh = read_bvh(out / f"{stem}.{profile}.bvh")
            assert bvh.frame_count >= len(take) - 1
    sidecar = json.loads((out / "virtual-kinect.json").read_text())
    assert sidecar["sensor"]["model"] == "1414" and sidecar["gravity"][1] == pytest.approx(-9.80665)

"""The virtual Kinect watching a rendered performer (`--sensor virtual[:MOTION]`), end to end
through the driver; and unplugging at a given time."""

import itertools
import time

import numpy as np
import pytest

from kiosk_mocap import cli
from kiosk_mocap.body.source import performer_source
from kiosk_mocap.errors import InputError
from kiosk_mocap.formats.fakenect import FakenectReader
from kiosk_mocap.sensor.kinect import Kinect
from kiosk_mocap.sensor.protocol import RAW_NO_READING
from kiosk_mocap.sensor.select import SensorSpec, choose_sensor, parse_sensor_spec
from kiosk_mocap.sensor.sources import RenderedAhead, TestPattern
from kiosk_mocap.sensor.transport import DeviceGone
from kiosk_mocap.sensor.virtual import VirtualKinect, VirtualTransport
from realdata import DATA



def test_sensor_specs():
    assert parse_sensor_spec("virtual") == SensorSpec("virtual")
    assert parse_sensor_spec("virtual:pattern") == SensorSpec("virtual", "pattern")
    assert parse_sensor_spec("virtual:walk.bvh") == SensorSpec("virtual", "walk.bvh")
    assert str(SensorSpec("replay", "rec")) == "replay:rec"


def test_record_depth_from_the_virtual_performer_is_the_renderers_own_output(tmp_path):
    out = tmp_path / "rec"
    assert cli.main(["record-depth", "--frames", "40", "-o", str(out), "--sensor", "virtual"]) == 0
    recorded = [raw for _, raw in FakenectReader(out).depth_frames()]
    # Each recorded frame is one the renderer made, bit for bit, in order: the driver skips
    # frames when the recorder falls behind, as on a busy machine, and marks the rows of lost
    # packets invalid (all 2047), but never reorders or mixes frames. The renderer is followed
    # only as far as needed, at most 10 s of frames.
    rendered = (f.depth for f in itertools.islice(performer_source(None).frames(), 300))
    for raw in recorded:
        rows = ~(raw == RAW_NO_READING).all(axis=1)
        assert rows.mean() > 0.9
        assert any(np.array_equal(raw[rows], made[rows]) for made in rendered), \
            "a recorded frame that the renderer did not make (in this order)"
    # After the half-second lead-in of an empty room the walker comes into view (about frame 30).
    room, later = recorded[0].astype(int), recorded[-1].astype(int)
    nearer = (later < room - 40) & (later < RAW_NO_READING) & (room < RAW_NO_READING)
    assert nearer.sum() > 2000


def test_a_motion_that_cannot_be_used_exits_2_before_anything_opens(tmp_path, capsys):
    bad = tmp_path / "not-a-motion.bvh"
    bad.write_text("this is not a BVH file\n")
    out = tmp_path / "rec"
    assert cli.main(["record-depth", "--frames", "2", "-o", str(out), "--sensor", f"virtual:{bad}"]) == 2
    assert "not-a-motion.bvh" in capsys.readouterr().err
    assert not out.exists()
    with pytest.raises(InputError):
        choose_sensor(SensorSpec("virtual", str(tmp_path / "missing.bvh")))


def test_a_given_motion_and_the_test_pattern_stream(tmp_path):
    choice = choose_sensor(SensorSpec("virtual", str(DATA / "cmu" / "cmu_08_05.bvh")), realtime=False)
    assert "cmu_08_05.bvh" in choice.description
    with choice.open() as kinect:
        frame = kinect.start_depth(when_full="wait").read(timeout=5)
        assert frame.mm.shape == (480, 640) and frame.complete
    choice.close()
    pattern = choose_sensor(SensorSpec("virtual", "pattern"), realtime=False)
    assert "test pattern" in pattern.description
    pattern.close()


def test_rendered_ahead_passes_frames_through_and_errors_on():
    frames = list(itertools.islice(RenderedAhead(TestPattern(count=5), ahead=2).frames(), 10))
    expected = list(TestPattern(count=5).frames())
    assert len(frames) == 5 and all(np.array_equal(a.depth, b.depth) for a, b in zip(frames, expected))

    class Broken:
        name, calibration = "broken", None

        def frames(self):
            yield from TestPattern(count=1).frames()
            raise RuntimeError("renderer failed")

    with pytest.raises(RuntimeError, match="renderer failed"):
        list(RenderedAhead(Broken()).frames())


def test_unplug_at_a_time_ends_the_stream_within_a_second():
    vk = VirtualKinect(source=TestPattern(), realtime=True)
    transport = VirtualTransport(vk)
    kinect = Kinect.open(transport, command_timeout_ms=200)
    stream = kinect.start_depth()
    stream.read(timeout=2)
    start = time.monotonic()
    vk.unplug_at(0.4)
    with pytest.raises(DeviceGone):
        while time.monotonic() - start < 5:
            stream.read(timeout=2)
    assert 0.3 < time.monotonic() - start < 1.4
    closing = time.monotonic()
    kinect.close()
    assert time.monotonic() - closing < 1.5
    assert transport.list_devices() == []
    vk.close()

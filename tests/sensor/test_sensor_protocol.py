"""The camera command protocol against the virtual Kinect: framing, tags, reply checks,
calibration, retries and errors that come in bounded time."""

import struct
import time

import pytest

from kiosk_mocap.sensor import protocol as P
from kiosk_mocap.sensor.camera import CameraCommandError, CameraCommands
from kiosk_mocap.sensor.kinect import Kinect
from kiosk_mocap.sensor.transport import DeviceGone
from kiosk_mocap.sensor.virtual import (REALISTIC_CALIBRATION, Faults, VirtualKinect,
                                        VirtualTransport)


def _camera(model=P.MODEL_1414, **kw):
    vk = VirtualKinect(model, **kw)
    t = VirtualTransport(vk)
    cam = next(i for i in t.list_devices() if i.product_id in P.CAMERA_PIDS)
    h = t.open(cam)
    h.claim_interface(0)
    return vk, h


def test_command_and_reply_bytes():
    vk, h = _camera()
    cmd = P.pack_command(P.OP_WRITE_REGISTER, 7, P.words(0x12, 3))
    assert cmd == bytes.fromhex("474d 0200 0300 0700 1200 0300".replace(" ", ""))
    h.control_out(0x40, 0, 0, 0, cmd, 100)
    assert h.control_in(0xC0, 0, 0, 0, 0x200, 100) == b""      # not ready on the first poll
    reply = h.control_in(0xC0, 0, 0, 0, 0x200, 100)
    assert reply == b"RB" + struct.pack("<HHH", 1, 3, 7) + b"\x00\x00"
    assert vk.camera.registers[0x12] == 3


def test_tags_advance_and_registers_read_back():
    vk, h = _camera()
    c = CameraCommands(h, timeout_ms=200)
    c.write_register(P.REG_IR_BRIGHTNESS, 25)
    assert c.read_register(P.REG_IR_BRIGHTNESS) == 25
    assert c.tag == 2


def test_calibration_read_as_libfreenect_does():
    for model, size in ((P.MODEL_1414, 322), (P.MODEL_1473, 334)):
        vk, h = _camera(model)
        c = CameraCommands(h, timeout_ms=200)
        assert len(c.send(P.OP_FIXED_PARAMS, P.words(0, 0, 0, 0, 0))) == size
        cal = c.read_calibration(model)
        zp = cal.zero_plane
        assert zp.reference_pixel_size == pytest.approx(0.1042)
        assert zp.reference_distance == 120 and zp.dcmos_emitter_dist == 7.5
        assert zp.dcmos_rcmos_dist == 2.4       # libfreenect's override of the reported 2.3
        assert cal.const_shift == 200
        assert cal.reg_info == REALISTIC_CALIBRATION.reg_info


@pytest.mark.parametrize("kind", ["tag", "magic", "length", "cmd"])
def test_malformed_reply_is_retried_then_reported(kind):
    vk, h = _camera(faults=Faults(malformed_replies=1, malformed_kind=kind))
    c = CameraCommands(h, timeout_ms=100, retries=2)
    c.write_register(P.REG_IR_BRIGHTNESS, 9)         # one bad reply, then a good one
    assert vk.camera.registers[P.REG_IR_BRIGHTNESS] == 9
    vk.faults.malformed_replies = 10
    t0 = time.monotonic()
    with pytest.raises(CameraCommandError) as e:
        c.write_register(P.REG_IR_BRIGHTNESS, 10)
    assert time.monotonic() - t0 < 2
    msg = str(e.value)
    assert "write register" in msg and "3 tries" in msg and e.value.hint
    assert {"tag": "tag", "magic": "magic", "length": "payload bytes", "cmd": "opcode"}[kind] \
        in msg


def test_no_reply_times_out_in_bounded_time_with_a_clear_error():
    vk, h = _camera(faults=Faults(drop_replies=100))
    c = CameraCommands(h, timeout_ms=100, retries=1)
    t0 = time.monotonic()
    with pytest.raises(CameraCommandError, match="no reply within 100 ms"):
        c.read_register(P.REG_DEPTH_FORMAT)
    assert 0.15 < time.monotonic() - t0 < 1.5
    assert c.tag == 0                  # a failed command does not consume a tag


def test_stalled_control_endpoint_is_retried():
    vk, h = _camera(faults=Faults(stall_control=1))
    c = CameraCommands(h, timeout_ms=100)
    c.write_register(P.REG_DEPTH_MIRROR, 0)
    vk.faults.stall_control = 10
    with pytest.raises(CameraCommandError, match="stalled"):
        c.write_register(P.REG_DEPTH_MIRROR, 0)


def test_device_answers_malformed_commands_like_a_device():
    vk, h = _camera()
    # bad magic / mismatched length: ignored, so the host sees nothing at all
    for bad in (b"XX\x01\x00\x02\x00\x00\x00\x12\x00",
                b"GM\x05\x00\x02\x00\x00\x00\x12\x00"):
        h.control_out(0x40, 0, 0, 0, bad, 100)
        assert [h.control_in(0xC0, 0, 0, 0, 0x200, 100) for _ in range(3)] == [b""] * 3
    c = CameraCommands(h, timeout_ms=100)
    # a well-framed command the firmware does not know gets a failure status
    assert c.send(0x7E, P.words(1)) == P.words(1)
    with pytest.raises(CameraCommandError, match="refused to set register 0x0013"):
        c.write_register(P.REG_DEPTH_RESOLUTION, 2)
    # unknown vendor request: STALL
    from kiosk_mocap.sensor.transport import UsbPipeError
    with pytest.raises(UsbPipeError):
        h.control_in(0xC0, 0x77, 0, 0, 8, 100)


def test_unplugged_camera_raises_device_gone_not_a_timeout():
    vk, h = _camera()
    c = CameraCommands(h, timeout_ms=100)
    vk.unplug()
    with pytest.raises(DeviceGone):
        c.write_register(P.REG_DEPTH_CONTROL, 0)


def test_calibration_failure_falls_back_to_documented_constants():
    vk = VirtualKinect(faults=Faults(drop_replies=3))
    with Kinect.open(VirtualTransport(vk), command_timeout_ms=50, command_retries=0) as k:
        assert k.calibration.source == "fallback"
        assert k.calibration.zero_plane.reference_pixel_size == 0.1052
        assert any("calibration" in w for w in k.warnings)

"""Models, serials, kernel driver, alternate setting, motor / LED / accelerometer paths."""

import time

import pytest

from kiosk_mocap.commands.devices import GSPCA_FIX, UDEV_FIX, survey
from kiosk_mocap.sensor import protocol as P
from kiosk_mocap.sensor.kinect import Kinect, find_kinects
from kiosk_mocap.sensor.motor import MotorUnavailable
from kiosk_mocap.sensor.transport import UsbAccessDenied, UsbPipeError
from kiosk_mocap.sensor.virtual import VirtualKinect, VirtualTransport


@pytest.mark.parametrize("model,pid", [(P.MODEL_1414, 0x02AE), (P.MODEL_1473, 0x02AE),
                                       (P.MODEL_K4W, 0x02BF)])
def test_models_are_told_apart_from_ids(model, pid):
    t = VirtualTransport(VirtualKinect(model))
    (unit,) = find_kinects(t)
    assert unit.camera.product_id == pid and unit.model == model
    assert (unit.motor is not None) == (model == P.MODEL_1414)


def test_two_kinects_pair_with_their_own_siblings():
    a, b = VirtualKinect(hub_port=1, serial="A1"), VirtualKinect(P.MODEL_1473, hub_port=2,
                                                                  serial="B2")
    t = VirtualTransport(a, b)
    units = find_kinects(t)
    assert [u.model for u in units] == [P.MODEL_1414, P.MODEL_1473]
    assert units[0].audio.port_numbers[0] == 1 and units[1].audio.port_numbers[0] == 2
    with Kinect.open(t, serial="B2") as k:
        assert k.model == P.MODEL_1473


def test_1473_zero_serial_uses_the_audio_serial_and_says_no_firmware():
    vk = VirtualKinect(P.MODEL_1473, serial="B00367207512045B")
    with Kinect.open(VirtualTransport(vk)) as k:
        assert vk.camera_serial == P.ZERO_SERIAL
        assert k.serial == "B00367207512045B"
        assert vk.keepalive_seen                 # the keep-alive LED went out
        assert not k.motor_available and "audio firmware" in k.motor_problem
        with pytest.raises(MotorUnavailable, match="audios.bin"):
            k.set_tilt(5)
        frame = k.start_depth(when_full="wait").read(timeout=5)   # depth still works
        assert frame.complete


def test_1473_with_firmware_tilts_through_the_audio_bulk_protocol():
    vk = VirtualKinect(P.MODEL_1473, audio_firmware=True)
    with Kinect.open(VirtualTransport(vk)) as k:
        assert k.motor_available
        assert k.set_tilt(-50) == -31
        vk._tilt_rate = 1e6
        time.sleep(0.01)
        state = k.tilt_state()
        assert state.tilt_degrees == -31
        gx, gy, gz = state.gravity
        assert (gx ** 2 + gy ** 2 + gz ** 2) ** 0.5 == pytest.approx(9.81, abs=0.05)
        k.set_led("red")
        assert vk.led_audio == 4


def test_k4w_needs_and_gets_alternate_setting_1():
    vk = VirtualKinect(P.MODEL_K4W)
    t = VirtualTransport(vk)
    with Kinect.open(t) as k:
        assert vk.camera.alt[0] == 1
        assert k.start_depth(when_full="wait").read(timeout=5).complete
    # without it the endpoint has no bandwidth: the virtual device refuses like the real one
    cam = next(i for i in t.list_devices() if i.product_id == P.PID_K4W_CAMERA)
    h = t.open(cam)
    try:
        h.claim_interface(0)
        h.set_alt_setting(0, 0)
        with pytest.raises(UsbPipeError, match="alternate"):
            h.start_iso(P.EP_DEPTH, 1920, 4, 16, lambda p: None, lambda e: None)
    finally:
        h.close()


def test_gspca_kernel_driver_is_detached_and_reattached():
    vk = VirtualKinect(gspca_bound=True)
    t = VirtualTransport(vk)
    assert any(p["fix"] == GSPCA_FIX for p in survey(t)["kinects"][0]["problems"])
    with Kinect.open(t) as k:
        assert not vk.camera.kernel_driver_bound
        k.start_depth(when_full="wait").read(timeout=5)
    assert vk.camera.kernel_driver_bound


def test_1414_motor_led_and_accelerometer():
    vk = VirtualKinect()
    vk.base_pitch_deg = 0
    with Kinect.open(VirtualTransport(vk)) as k:
        assert k.set_tilt(45) == 31
        assert k.tilt_state().status == P.TILT_STATUS_MOVING
        vk._tilt_rate = 1e6
        vk._set_tilt_target(10)
        time.sleep(0.01)
        s = k.tilt_state()
        assert s.tilt_degrees == 10 and s.status == P.TILT_STATUS_STOPPED
        assert s.pitch_from_gravity_deg == pytest.approx(10, abs=0.2)
        for colour, code in (("off", 0), ("green", 1), ("blink-red-yellow", 6)):
            k.set_led(colour)
            assert vk.led == code


def test_no_permission_is_reported_with_the_udev_fix():
    vk = VirtualKinect(access_denied=True)
    t = VirtualTransport(vk)
    report = survey(t)
    assert any(p["fix"] == UDEV_FIX for p in report["kinects"][0]["problems"])
    with pytest.raises(UsbAccessDenied) as e:
        Kinect.open(t)
    assert "udev" in e.value.hint


def test_survey_describes_model_serial_and_firmware():
    t = VirtualTransport(VirtualKinect(P.MODEL_1473, serial="B1"))
    (k,) = survey(t)["kinects"]
    assert k["model"] == "1473" and k["serial"] == "B1" and k["camera_serial"] == P.ZERO_SERIAL
    assert k["firmware"] == "no audio firmware"
    assert any("audios.bin" in p["problem"] for p in k["problems"])


def test_udev_rules_cover_every_kinect_v1_product_id():
    import pathlib
    import re
    root = pathlib.Path(__file__).resolve().parents[2] / "systemd"
    rules = (root / "60-kinect.rules").read_text()
    rows = [l for l in rules.splitlines() if l.startswith("SUBSYSTEM")]
    pids = {int(m, 16) for m in re.findall(r'idProduct}=="([0-9a-f]{4})"', rules)}
    assert pids == set(P.ALL_KINECT_V1_PIDS)
    assert all('TAG+="uaccess"' in r and 'GROUP="' in r and 'idVendor}=="045e"' in r
               for r in rows)
    assert "blacklist gspca_kinect" in (root / "blacklist-gspca-kinect.conf").read_text()

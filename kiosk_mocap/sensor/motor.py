"""Tilt, LED and accelerometer: the 1414's motor device, or the newer models' audio device."""

from __future__ import annotations

import struct

from . import protocol as P
from .state import TiltState
from .transport import DeviceHandle
from ..errors import InputError, KioskError

TILT_TIMEOUT_MS = 250        # libfreenect's figures
LED_TIMEOUT_MS = 100
STATUS_TIMEOUT_MS = 100


class MotorUnavailable(KioskError):
    """This Kinect cannot tilt or report its accelerometer here, and why."""


def clamp_tilt(degrees: float) -> float:
    if degrees != degrees:
        raise InputError("the tilt angle is not a number", hint="give degrees, e.g. 10 or -5")
    return max(-P.TILT_LIMIT_DEG, min(P.TILT_LIMIT_DEG, float(degrees)))


def led_code(colour: str, model: str) -> int:
    try:
        codes = P.LED_COLOURS[colour]
    except KeyError:
        raise InputError(f"unknown LED colour {colour!r}",
                         hint="choose one of: " + ", ".join(P.LED_COLOURS)) from None
    return codes[0] if model == P.MODEL_1414 else codes[1]


class MotorControl:
    """Common interface of the two paths."""

    def set_tilt(self, degrees: float) -> None: ...
    def set_led(self, code: int) -> None: ...
    def state(self) -> TiltState: ...


class MotorDevice(MotorControl):
    """1414: vendor control transfers on the motor device (PID 0x02B0)."""

    def __init__(self, handle: DeviceHandle):
        self.handle = handle

    def set_tilt(self, degrees: float) -> None:
        half = int(round(clamp_tilt(degrees) * 2))
        self.handle.control_out(P.REQ_TYPE_OUT, P.MOTOR_SET_TILT, half & 0xFFFF, 0, b"",
                                TILT_TIMEOUT_MS)

    def set_led(self, code: int) -> None:
        self.handle.control_out(P.REQ_TYPE_OUT, P.MOTOR_SET_LED, code, 0, b"", LED_TIMEOUT_MS)

    def state(self) -> TiltState:
        data = self.handle.control_in(P.REQ_TYPE_IN, P.MOTOR_READ_STATE, 0, 0,
                                      P.MOTOR_STATE_BYTES, TILT_TIMEOUT_MS)
        if len(data) != P.MOTOR_STATE_BYTES:
            raise KioskError(f"the Kinect motor sent a {len(data)}-byte state, expected 10",
                             hint="unplug and replug the Kinect")
        x, y, z = struct.unpack_from(">hhh", data, 2)
        tilt = struct.unpack_from("b", data, 8)[0]
        return TiltState(x, y, z, tilt, data[9])


class AudioBulkMotor(MotorControl):
    """1473 / K4W: the motor protocol over the audio device's bulk endpoints. Needs the audio
    firmware running; the caller checks that before building one (except for the LED, which
    the boot loader accepts too)."""

    def __init__(self, handle: DeviceHandle):
        self.handle = handle
        self.tag = 0

    def _command(self, cmd: int, arg1: int, arg2: int | None, read: int = 0,
                 timeout_ms: int = TILT_TIMEOUT_MS) -> bytes:
        fields = [P.AUDIO_CMD_MAGIC, self.tag, arg1, cmd] + ([] if arg2 is None else
                                                             [arg2 & 0xFFFFFFFF])
        tag = self.tag
        self.tag = (self.tag + 1) & 0xFFFFFFFF
        self.handle.bulk_out(P.AUDIO_EP_OUT, struct.pack(f"<{len(fields)}I", *fields),
                             timeout_ms)
        data = b""
        if read:
            data = self.handle.bulk_in(P.AUDIO_EP_IN, 256, timeout_ms)
            if len(data) < read:
                raise KioskError(f"the Kinect audio device sent {len(data)} state bytes, "
                                 f"expected {read}")
        status = self.handle.bulk_in(P.AUDIO_EP_IN, 12, STATUS_TIMEOUT_MS)
        if len(status) != 12:
            raise KioskError(f"the Kinect audio device sent a {len(status)}-byte status")
        magic, rtag, code = struct.unpack("<III", status)
        if magic != P.AUDIO_REPLY_MAGIC or rtag != tag:
            raise KioskError(f"the Kinect audio device sent a malformed status "
                             f"(magic 0x{magic:08x}, tag {rtag}, expected {tag})")
        if code != 0:
            raise KioskError(f"the Kinect audio device refused command 0x{cmd:04x} "
                             f"(status {code})")
        return data

    def set_tilt(self, degrees: float) -> None:
        self._command(P.AUDIO_CMD_TILT, 0, int(round(clamp_tilt(degrees))))

    def set_led(self, code: int) -> None:
        self._command(P.AUDIO_CMD_LED, 0, code, timeout_ms=LED_TIMEOUT_MS)

    def state(self) -> TiltState:
        data = self._command(P.AUDIO_CMD_STATE, 0x68, None, read=P.AUDIO_STATE_BYTES)
        x, y, z, tilt = struct.unpack_from("<4i", data, 16)
        # libfreenect doubles the tilt to the 1414's half-degree units; the accelerometer
        # units on this path are unverified, taken as the 1414's 819 counts per g.
        return TiltState(x, y, z, tilt * 2, 0)

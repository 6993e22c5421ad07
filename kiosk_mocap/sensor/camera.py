"""The camera command protocol on endpoint 0: framing, tags, reply checks, retries."""

from __future__ import annotations

import struct
import time

from . import protocol as P
from .depth import DepthCalibration, PadInfo, RCMOS_DIST_OVERRIDE, REG_INFO_FIELDS, ZeroPlane
from .transport import DeviceGone, DeviceHandle, UsbPipeError, UsbTimeout
from ..errors import KioskError

OPCODE_NAMES = {P.OP_READ_REGISTER: "read register", P.OP_WRITE_REGISTER: "write register",
                P.OP_FIXED_PARAMS: "read zero plane", P.OP_ALGORITHM_PARAMS: "read parameters",
                P.OP_CMOS_REGISTER: "colour sensor register"}


class CameraCommandError(KioskError):
    """The camera refused a command, sent a malformed reply or never answered."""


class CameraCommands:
    """Send camera commands and check their replies.

    Each attempt has its own deadline (libfreenect waits forever; the kernel driver gives up
    after 500 ms): a command that gets no good reply is sent again, with the same tag, up to
    `retries` more times, then fails with a message naming the command. The tag only advances
    on success, as libfreenect does, so a late reply to a failed attempt can never be taken for
    the reply to the next command.
    """

    def __init__(self, handle: DeviceHandle, timeout_ms: int = 500, retries: int = 2,
                 poll_interval_s: float = 0.001):
        self.handle = handle
        self.timeout_ms = timeout_ms
        self.retries = retries
        self.poll_interval_s = poll_interval_s
        self.tag = 0

    def send(self, opcode: int, payload: bytes) -> bytes:
        name = OPCODE_NAMES.get(opcode, f"opcode 0x{opcode:02x}")
        command = P.pack_command(opcode, self.tag, payload)
        problems = []
        for _attempt in range(self.retries + 1):
            try:
                reply = self._exchange(command)
            except DeviceGone:
                raise
            except UsbTimeout:
                problems.append(f"no reply within {self.timeout_ms} ms")
                continue
            except UsbPipeError as exc:
                problems.append(f"the camera stalled the request ({exc.message})")
                continue
            if reply is None:
                problems.append(f"no reply within {self.timeout_ms} ms")
                continue
            problem = self._check_reply(reply, opcode)
            if problem is None:
                self.tag = (self.tag + 1) & 0xFFFF
                return bytes(reply[8:])
            problems.append(problem)
        raise CameraCommandError(
            f"the Kinect camera did not answer the '{name}' command (tag {self.tag}) after "
            f"{self.retries + 1} tries: " + "; ".join(dict.fromkeys(problems)),
            hint="unplug the Kinect (USB and power), plug it back in and try again; if it "
                 "keeps happening, try another USB port (the camera needs a USB 2.0 "
                 "high-speed port of its own)")

    def _exchange(self, command: bytes) -> bytes | None:
        h = self.handle
        h.control_out(P.REQ_TYPE_OUT, P.CMD_REQUEST, 0, 0, command, self.timeout_ms)
        deadline = time.monotonic() + self.timeout_ms / 1000.0
        while True:
            remaining = int((deadline - time.monotonic()) * 1000)
            if remaining <= 0:
                return None
            reply = h.control_in(P.REQ_TYPE_IN, P.CMD_REQUEST, 0, 0, P.REPLY_READ_SIZE,
                                 max(1, remaining))
            # libfreenect also treats a full 0x200-byte read as "not yet": no real reply is
            # that long, a buffer-sized read is stale data.
            if len(reply) not in (0, P.REPLY_READ_SIZE):
                return reply
            time.sleep(self.poll_interval_s)

    def _check_reply(self, reply: bytes, opcode: int) -> str | None:
        if len(reply) < 8:
            return f"a reply of only {len(reply)} bytes"
        magic = bytes(reply[:2])
        length, cmd, tag = struct.unpack_from("<HHH", reply, 2)
        if magic != P.REPLY_MAGIC:
            return f"a reply with magic {magic!r} instead of b'RB'"
        if cmd != opcode:
            return f"a reply to opcode 0x{cmd:02x} instead of 0x{opcode:02x}"
        if tag != self.tag:
            return f"a reply with tag {tag} instead of {self.tag}"
        if length * 2 != len(reply) - 8:
            return f"a reply claiming {length * 2} payload bytes but carrying {len(reply) - 8}"
        return None

    # -- the commands the driver uses -------------------------------------------------------
    def write_register(self, reg: int, value: int) -> None:
        reply = self.send(P.OP_WRITE_REGISTER, P.words(reg, value))
        if len(reply) != 2 or reply != b"\x00\x00":
            raise CameraCommandError(
                f"the Kinect camera refused to set register 0x{reg:04x} to 0x{value:04x} "
                f"(status {reply.hex() or 'empty'})",
                hint="this firmware may not support the mode; unplug and replug the Kinect")

    def read_register(self, reg: int) -> int:
        reply = self.send(P.OP_READ_REGISTER, P.words(reg))
        if len(reply) != 4:
            raise CameraCommandError(
                f"reading register 0x{reg:04x}: expected 4 reply bytes, got {len(reply)}")
        return struct.unpack_from("<H", reply, 2)[0]

    def _params(self, param_id: int, expect: int) -> bytes:
        reply = self.send(P.OP_ALGORITHM_PARAMS,
                          P.words(param_id, 0, P.RESOLUTION_640x480, P.FPS_30, 0))
        if len(reply) < expect:
            raise CameraCommandError(
                f"calibration parameter 0x{param_id:02x}: expected {expect} bytes, got "
                f"{len(reply)}")
        return reply

    def read_calibration(self, model: str) -> DepthCalibration:
        """Pad info, zero plane, reg info, const shift, in libfreenect's order."""
        pad = self._params(P.PARAM_PAD_INFO, 8)
        start, end, crop = struct.unpack_from("<hhh", pad, 2)
        size = P.ZERO_PLANE_REPLY_1414 if model == P.MODEL_1414 else P.ZERO_PLANE_REPLY_NEW
        zp_reply = self.send(P.OP_FIXED_PARAMS, P.words(0, 0, 0, 0, 0))
        if len(zp_reply) < P.ZERO_PLANE_OFFSET + 16:
            raise CameraCommandError(
                f"the zero-plane reply has {len(zp_reply)} bytes, expected {size}")
        emitter, rcmos, zpd, zpps = struct.unpack_from("<4f", zp_reply, P.ZERO_PLANE_OFFSET)
        reg = self._params(P.PARAM_REG_INFO, 2 + 29 * 4)
        reg_info = dict(zip(REG_INFO_FIELDS, struct.unpack_from("<29i", reg, 2)))
        shift = struct.unpack_from("<H", self._params(P.PARAM_CONST_SHIFT, 4), 2)[0]
        values = (emitter, zpd, zpps)
        if not all(v == v and 0 < v < 1e4 for v in values) or not 0 < shift < 2048:
            raise CameraCommandError(
                f"the Kinect reported an impossible depth calibration (emitter {emitter} cm, "
                f"ZPD {zpd} mm, ZPPS {zpps} mm, shift {shift})",
                hint="unplug and replug it; run with --sensor virtual to carry on without it")
        return DepthCalibration(
            zero_plane=ZeroPlane(float(emitter), RCMOS_DIST_OVERRIDE, float(zpd), float(zpps)),
            const_shift=int(shift), pad_info=PadInfo(start, end, crop), reg_info=reg_info,
            source="device")

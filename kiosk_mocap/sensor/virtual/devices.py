"""The virtual Kinect's USB devices: the camera (command protocol, registers, calibration
replies), the motor (LED, tilt, accelerometer) and the audio device (firmware upload replies).

Modelled where the protocol notes do not pin the behaviour down:
- a command with broken framing (bad magic, odd or mismatched length) is ignored: no reply
  ever comes, so the host times out, as it would with a device that did not parse it;
- an unknown opcode, register or parameter is answered with a one-word non-zero status;
- an unknown control request on any device STALLs, as USB devices do.
"""

from __future__ import annotations

import struct
import time
from collections import deque
from typing import TYPE_CHECKING

from .. import protocol as P
from ..depth import REG_INFO_FIELDS
from ..transport import UsbDeviceInfo, UsbPipeError, UsbTimeout

if TYPE_CHECKING:
    from .kinect import VirtualKinect

ISO_STATUS_ERROR = 1          # LIBUSB_TRANSFER_ERROR, per packet
STATUS_FAIL = 0x0001          # modelled: the device's "no" to a well-framed command
class _VirtualDevice:
    def __init__(self, kinect: VirtualKinect, product_id: int, bcd: int, port: int,
                 interfaces: int):
        self.kinect = kinect
        self.product_id = product_id
        self.bcd = bcd
        self.port = port
        self.interfaces = interfaces
        self.address = 0
        self.claimed: dict[int, object] = {}
        self.alt = {0: 0}

    @property
    def info(self) -> UsbDeviceInfo:
        k = self.kinect
        return UsbDeviceInfo(P.VENDOR_MICROSOFT, self.product_id, self.bcd, k.bus, self.address,
                             (k.hub_port, self.port), self.interfaces)

    def serial(self) -> str | None:
        return None

    def control(self, handle, request_type, request, value, index, data, length, timeout_ms):
        raise UsbPipeError(f"request 0x{request:02x} is not supported by this device")

    def bulk_out(self, endpoint, data, timeout_ms):
        raise UsbPipeError(f"endpoint 0x{endpoint:02x} does not exist on this device")

    def bulk_in(self, endpoint, length, timeout_ms):
        raise UsbPipeError(f"endpoint 0x{endpoint:02x} does not exist on this device")


class _Camera(_VirtualDevice):
    """The camera device: command protocol on endpoint 0, depth on isochronous 0x82."""

    KNOWN_REGISTERS = {P.REG_PROJECTOR_CYCLE, P.REG_DEPTH_CONTROL, P.REG_DEPTH_FORMAT,
                       P.REG_DEPTH_RESOLUTION, P.REG_DEPTH_FPS, P.REG_DEPTH_MIRROR,
                       P.REG_VIDEO_CONTROL, P.REG_IR_BRIGHTNESS, 0x000C, 0x000D, 0x000E,
                       0x0019, 0x001A, 0x001B, 0x0047, 0x0048, 0x02EF}

    def __init__(self, kinect, product_id, bcd, port):
        super().__init__(kinect, product_id, bcd, port, interfaces=1)
        self.registers = {r: 0 for r in self.KNOWN_REGISTERS}
        self.registers[P.REG_DEPTH_FORMAT] = P.DEPTH_FORMAT_11BIT
        self.registers[P.REG_DEPTH_RESOLUTION] = P.RESOLUTION_640x480
        self.registers[P.REG_DEPTH_FPS] = P.FPS_30
        self.cmos: dict[int, int] = {}
        self.pending_reply: bytes | None = None
        self.reply_wait_polls = 0
        self.kernel_driver_bound = kinect.gspca_bound

    def serial(self) -> str:
        return self.kinect.camera_serial

    # -- endpoint 0 ------------------------------------------------------------------------
    def control(self, handle, request_type, request, value, index, data, length, timeout_ms):
        if request_type == P.REQ_TYPE_OUT and request == P.CMD_REQUEST:
            self._command(bytes(data))
            return len(data)
        if request_type == P.REQ_TYPE_IN and request == P.CMD_REQUEST:
            if self.pending_reply is None:
                return b""
            if self.reply_wait_polls > 0:        # the firmware needs a moment: poll again
                self.reply_wait_polls -= 1
                return b""
            reply, self.pending_reply = self.pending_reply, None
            return reply[:length]
        return super().control(handle, request_type, request, value, index, data, length,
                               timeout_ms)

    def _command(self, data: bytes) -> None:
        k = self.kinect
        if len(data) < 8 or data[:2] != P.COMMAND_MAGIC or len(data) % 2:
            return
        words_len, opcode, tag = struct.unpack_from("<HHH", data, 2)
        if words_len * 2 != len(data) - 8:
            return
        payload = data[8:]
        k.stats.commands += 1
        args = struct.unpack(f"<{len(payload) // 2}H", payload)
        k.stats.command_log.append((opcode, args))
        if k.faults.drop_replies > 0:
            k.faults.drop_replies -= 1
            return
        reply_payload = self._execute(opcode, args)
        reply = P.pack_reply(opcode, tag, reply_payload)
        if k.faults.malformed_replies > 0:
            k.faults.malformed_replies -= 1
            reply = _damage_reply(reply, k.faults.malformed_kind)
        self.pending_reply = reply
        self.reply_wait_polls = 1

    def _execute(self, opcode: int, args: tuple[int, ...]) -> bytes:
        k = self.kinect
        if opcode == P.OP_READ_REGISTER and len(args) == 1:
            if args[0] not in self.registers:
                return P.words(STATUS_FAIL)
            return P.words(0, self.registers[args[0]])
        if opcode == P.OP_WRITE_REGISTER and len(args) == 2:
            return P.words(self._write_register(*args))
        if opcode == P.OP_FIXED_PARAMS and len(args) == 5:
            size = P.ZERO_PLANE_REPLY_1414 if k.model == P.MODEL_1414 else P.ZERO_PLANE_REPLY_NEW
            body = bytearray(size)
            zp = k.calibration.zero_plane
            struct.pack_into("<4f", body, P.ZERO_PLANE_OFFSET, zp.dcmos_emitter_dist,
                             zp.dcmos_rcmos_dist, zp.reference_distance,
                             zp.reference_pixel_size)
            return bytes(body)
        if opcode == P.OP_ALGORITHM_PARAMS and len(args) == 5:
            param, _zero, resolution, fps, _ = args
            if resolution not in (1, 2) or fps not in (P.FPS_30, 0x0F):
                return P.words(STATUS_FAIL)
            cal = k.calibration
            if param == P.PARAM_CONST_SHIFT:
                return P.words(0, cal.const_shift)
            if param == P.PARAM_REG_INFO:
                values = [int(cal.reg_info.get(name, 0)) for name in REG_INFO_FIELDS]
                return P.words(0) + struct.pack("<29i", *values)
            if param == P.PARAM_PAD_INFO:
                pad = cal.pad_info
                return P.words(0, pad.start_lines, pad.end_lines, pad.cropping_lines)
            return P.words(STATUS_FAIL)
        if opcode == P.OP_CMOS_REGISTER and len(args) == 3 and args[0] == 1:
            reg = args[1] & 0x7FFF
            if args[1] & 0x8000:
                self.cmos[reg] = args[2]
            return P.words(0, 0, self.cmos.get(reg, 0))
        return P.words(STATUS_FAIL)

    def _write_register(self, reg: int, value: int) -> int:
        if reg not in self.registers:
            return STATUS_FAIL
        if reg == P.REG_DEPTH_FORMAT and value not in (P.DEPTH_FORMAT_10BIT, P.DEPTH_FORMAT_11BIT):
            return STATUS_FAIL
        if reg == P.REG_DEPTH_RESOLUTION and value != P.RESOLUTION_640x480:
            return STATUS_FAIL
        if reg == P.REG_DEPTH_FPS and value != P.FPS_30:
            return STATUS_FAIL
        self.registers[reg] = value
        if reg == P.REG_DEPTH_CONTROL:
            self.kinect._depth_control(value)
        return 0

    @property
    def iso_endpoints_alt(self) -> int:
        return 1 if self.kinect.model == P.MODEL_K4W else 0


def _damage_reply(reply: bytes, kind: str) -> bytes:
    b = bytearray(reply)
    if kind == "magic":
        b[0:2] = b"XB"
    elif kind == "tag":
        struct.pack_into("<H", b, 6, (struct.unpack_from("<H", b, 6)[0] + 1) & 0xFFFF)
    elif kind == "cmd":
        struct.pack_into("<H", b, 4, struct.unpack_from("<H", b, 4)[0] ^ 0x40)
    elif kind == "length":
        struct.pack_into("<H", b, 2, struct.unpack_from("<H", b, 2)[0] + 3)
    else:
        raise ValueError(f"unknown malformed_kind {kind!r}")
    return bytes(b)


class _Motor(_VirtualDevice):
    """The 1414's motor device: tilt, LED and accelerometer by control transfers."""

    def control(self, handle, request_type, request, value, index, data, length, timeout_ms):
        k = self.kinect
        if request_type == P.REQ_TYPE_OUT and request == P.MOTOR_SET_TILT:
            half = value - 0x10000 if value & 0x8000 else value
            k._set_tilt_target(half / 2.0)
            return 0
        if request_type == P.REQ_TYPE_OUT and request == P.MOTOR_SET_LED:
            if value > 6:
                raise UsbPipeError(f"LED code {value} is not one the motor knows")
            k.led = value
            return 0
        if request_type == P.REQ_TYPE_IN and request == P.MOTOR_READ_STATE:
            x, y, z = k.accelerometer_counts()
            angle, status = k.tilt_now()
            state = struct.pack(">hhhh", 0, x, y, z)[0:8] + struct.pack(
                "bB", int(round(angle * 2)), status)
            return state[:length]
        return super().control(handle, request_type, request, value, index, data, length,
                               timeout_ms)


class _Audio(_VirtualDevice):
    """The audio device. On a 1473 / K4W its bulk endpoints carry tilt, LED and accelerometer,
    but only once firmware has been uploaded (then it shows two interfaces)."""

    def __init__(self, kinect, product_id, bcd, port):
        super().__init__(kinect, product_id, bcd, port,
                         interfaces=P.AUDIO_FIRMWARE_INTERFACES if kinect.audio_firmware else 1)
        self.replies: deque[bytes] = deque()

    def serial(self) -> str:
        return self.kinect.audio_serial

    def bulk_out(self, endpoint, data, timeout_ms):
        k = self.kinect
        if endpoint != P.AUDIO_EP_OUT:
            return super().bulk_out(endpoint, data, timeout_ms)
        data = bytes(data)
        if len(data) < 16 or len(data) % 4:
            return len(data)
        fields = struct.unpack(f"<{len(data) // 4}I", data)
        magic, tag, arg1, cmd = fields[:4]
        if magic != P.AUDIO_CMD_MAGIC:
            return len(data)
        ok = struct.pack("<III", P.AUDIO_REPLY_MAGIC, tag, 0)
        if cmd == P.AUDIO_CMD_LED and len(fields) >= 5:
            # The keep-alive LED works even without firmware (libfreenect PR #361).
            k.led_audio = fields[4]
            k.keepalive_seen = True
            self.replies.append(ok)
        elif not k.audio_firmware:
            pass                                   # the boot loader does not know the rest
        elif cmd == P.AUDIO_CMD_TILT and len(fields) >= 5:
            deg = struct.unpack("<i", struct.pack("<I", fields[4]))[0]
            k._set_tilt_target(float(deg))
            self.replies.append(ok)
        elif cmd == P.AUDIO_CMD_STATE:
            x, y, z = k.accelerometer_counts()
            angle, _ = k.tilt_now()
            body = bytearray(P.AUDIO_STATE_BYTES)
            struct.pack_into("<4i", body, 16, x, y, z, int(round(angle)))
            self.replies.append(bytes(body))
            self.replies.append(ok)
        else:
            self.replies.append(struct.pack("<III", P.AUDIO_REPLY_MAGIC, tag, 1))
        return len(data)

    def bulk_in(self, endpoint, length, timeout_ms):
        if endpoint != P.AUDIO_EP_IN:
            return super().bulk_in(endpoint, length, timeout_ms)
        if not self.replies:
            time.sleep(timeout_ms / 1000.0)
            raise UsbTimeout(f"bulk read from endpoint 0x{endpoint:02x} timed out after "
                             f"{timeout_ms} ms")
        return self.replies.popleft()[:length]

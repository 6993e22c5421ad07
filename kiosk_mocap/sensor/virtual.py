"""A virtual Kinect v1 behind the USB transport seam.

It enumerates as the real sensor's USB devices (camera, motor on a 1414, audio), answers the
camera command protocol byte for byte (framing, tags, register writes and reads, calibration
replies), streams depth as isochronous packets with the real headers, flags, sequence numbers
and 60 MHz timestamps, keeps motor / LED / accelerometer state, and injects faults on demand.

Behaviour the protocol notes do not pin down is modelled, and marked so here:
- a command with broken framing (bad magic, odd or mismatched length) is ignored: no reply
  ever comes, so the host times out, as it would with a device that did not parse it;
- an unknown opcode, register or parameter is answered with a one-word non-zero status;
- an unknown control request on any device STALLs, as USB devices do;
- every packet of a frame carries the frame's timestamp, taken at its first microframe;
- a lost packet shows up as a packet with error status and no data; the device still counted
  it, so the next sequence number skips it.

Timing: each microframe (125 us) carries at most one depth packet, 242 per 11-bit frame at
30 Hz, the rest idle (zero-length). In `realtime` mode microframes follow the wall clock and a
packet is lost when no transfer is queued at its microframe, as on a real bus. Otherwise the
bus runs exactly as fast as the host keeps transfers queued ("as fast as the reader takes them").
"""

from __future__ import annotations

import itertools
import random
import struct
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from . import protocol as P
from .depth import (DepthCalibration, PadInfo, ZeroPlane, REG_INFO_FIELDS, mm_to_raw,
                    pack_11bit, pack_bits, raw_to_mm_table)
from .sources import MM, FrameSource, TestPattern
from .transport import (ISO_OK, DeviceGone, DeviceHandle, ErrorCallback, IsoPacket, IsoStream,
                        PacketCallback, Transport, UsbAccessDenied, UsbBusy, UsbDeviceInfo,
                        UsbError, UsbPipeError, UsbTimeout)

ISO_STATUS_ERROR = 1          # LIBUSB_TRANSFER_ERROR, per packet
STATUS_FAIL = 0x0001          # modelled: the device's "no" to a well-framed command

# Device values: ZPD 120 mm, emitter 7.5 cm, RGB-IR 2.3 cm (the notes say devices report about
# 2.3), shift 200, as in the protocol notes; ZPPS is set 1% off the notes' 0.1052 mm fallback so
# that tests can tell a calibration read from the device from the fallback. reg_info has the
# right form and sizes; nothing in kiosk-mocap computes RGB registration from it.
REALISTIC_CALIBRATION = DepthCalibration(
    zero_plane=ZeroPlane(dcmos_emitter_dist=7.5, dcmos_rcmos_dist=2.3, reference_distance=120.0,
                         reference_pixel_size=0.1042),
    const_shift=200, pad_info=PadInfo(start_lines=0, end_lines=0, cropping_lines=0),
    reg_info=dict(zip(REG_INFO_FIELDS, (
        1, 1183, -1016, 56, -2296, 2592, 1058, 1120, 21, -412, 3424, 8964, 14240, 0, 0,
        -16, -29, 2088, -28, 15, 1968, 8, 18, 7, -71, 0, 8, 0, 18))),
    source="device")

_bus_addresses = itertools.count(10)
_bus_addresses_lock = threading.Lock()


def _next_address() -> int:
    with _bus_addresses_lock:
        return 1 + next(_bus_addresses) % 126


@dataclass
class Faults:
    """Faults on demand. Rates are per depth packet; counts are consumed as they fire."""
    packet_loss: float = 0.0
    corrupt_headers: float = 0.0
    seed: int = 1
    drop_replies: int = 0            # the next N well-formed commands get no reply
    malformed_replies: int = 0       # the next N replies are damaged ...
    malformed_kind: str = "tag"      # ... in this field: "tag", "magic", "length" or "cmd"
    stall_control: int = 0           # the next N control transfers STALL
    unplug_after_frames: int | None = None


@dataclass
class VirtualStats:
    frames_sent: int = 0
    packets_sent: int = 0            # data packets the device produced (seq numbers used)
    packets_lost: int = 0            # of those, lost on the bus (fault)
    packets_corrupted: int = 0
    packets_unqueued: int = 0        # produced while no transfer was queued (realtime mode)
    commands: int = 0
    command_log: list = field(default_factory=list)   # (opcode, payload words)


class _VirtualDevice:
    def __init__(self, kinect: "VirtualKinect", product_id: int, bcd: int, port: int,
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


class VirtualKinect:
    """One virtual sensor. Thread-safe: control calls, the stream thread and fault triggers
    may come from different threads."""

    def __init__(self, model: str = P.MODEL_1414, source: FrameSource | None = None, *,
                 serial: str | None = None, realtime: bool = False,
                 calibration: DepthCalibration | None = None, audio_firmware: bool = False,
                 gspca_bound: bool = False, access_denied: bool = False,
                 faults: Faults | None = None, hub_port: int = 1, bus: int = 1):
        if model not in P.MODEL_NAMES:
            raise ValueError(f"unknown Kinect model {model!r}")
        self.model = model
        self.source = source if source is not None else TestPattern()
        self.realtime = realtime
        self.calibration = calibration or getattr(self.source, "calibration", None) \
            or REALISTIC_CALIBRATION
        self.audio_firmware = audio_firmware
        self.gspca_bound = gspca_bound
        self.access_denied = access_denied
        self.faults = faults or Faults()
        self.stats = VirtualStats()
        self.bus = bus
        self.hub_port = hub_port
        serial = serial or f"A00{hub_port:02d}3A1170004{hub_port:1d}A"[:16]
        self.audio_serial = serial
        self.camera_serial = serial if model == P.MODEL_1414 else P.ZERO_SERIAL
        self.lock = threading.RLock()
        self.connected = True
        self.generation = 0
        self.unplug_listeners: list[Callable[[], None]] = []
        self._timers: list[threading.Timer] = []
        # motor state
        self.led = 0
        self.led_audio = 0
        self.keepalive_seen = False
        self.base_pitch_deg = 0.0
        self._tilt_from = 0.0
        self._tilt_to = 0.0
        self._tilt_t0 = time.monotonic()
        self._tilt_rate = 20.0          # deg/s; the motor is slow on purpose
        # depth stream state (device side)
        self.depth_running = False
        self._seq = 0
        self._frames = None
        self._table = raw_to_mm_table(self.calibration)
        self._stall_until = 0.0
        self._rng = random.Random(self.faults.seed)
        if model == P.MODEL_1414:
            bcd, cam_pid, audio_pid = P.BCD_MODEL_1414, P.PID_CAMERA, P.PID_AUDIO
        elif model == P.MODEL_1473:
            bcd, cam_pid, audio_pid = 0x010C, P.PID_CAMERA, P.PID_AUDIO
        else:
            bcd, cam_pid, audio_pid = 0x010C, P.PID_K4W_CAMERA, \
                (P.PID_K4W_AUDIO_SDK if audio_firmware else P.PID_K4W_AUDIO)
        self.camera = _Camera(self, cam_pid, bcd, port=3)
        self.audio = _Audio(self, audio_pid, bcd, port=2)
        self.motor = _Motor(self, P.PID_MOTOR, bcd, 1, 1) if model == P.MODEL_1414 else None
        self.devices = [d for d in (self.motor, self.audio, self.camera) if d is not None]
        if model != P.MODEL_1414:
            # present on the newer sensors, never used (libfreenect never opens it either)
            self.devices.append(_VirtualDevice(self, P.PID_NUI_MOTOR_NEW, bcd, 4, 1))
        self._assign_addresses()

    def _assign_addresses(self) -> None:
        for d in self.devices:
            d.address = _next_address()

    # -- plug / unplug -------------------------------------------------------------------
    def unplug(self) -> None:
        with self.lock:
            if not self.connected:
                return
            self.connected = False
            self.depth_running = False
            for d in self.devices:
                d.claimed.clear()
            listeners = list(self.unplug_listeners)
        for fn in listeners:
            fn()

    def replug(self) -> None:
        """Back on the bus with fresh addresses and power-on state (firmware, registers)."""
        with self.lock:
            if self.connected:
                return
            self.generation += 1
            fresh = _Camera(self, self.camera.product_id, self.camera.bcd, self.camera.port)
            fresh.address = self.camera.address
            self.devices[self.devices.index(self.camera)] = fresh
            self.camera = fresh
            self.audio.replies.clear()
            self._assign_addresses()
            self._seq = 0
            self.connected = True

    def unplug_at(self, seconds: float) -> None:
        t = threading.Timer(seconds, self.unplug)
        t.daemon = True
        self._timers.append(t)
        t.start()

    def stall(self, seconds: float) -> None:
        """The depth stream stops delivering for `seconds` of wall time, then resumes."""
        with self.lock:
            self._stall_until = time.monotonic() + seconds

    def close(self) -> None:
        for t in self._timers:
            t.cancel()

    # -- motor model ---------------------------------------------------------------------
    def _set_tilt_target(self, degrees: float) -> None:
        with self.lock:
            now_angle, _ = self.tilt_now()
            self._tilt_from = now_angle
            self._tilt_to = max(-P.TILT_LIMIT_DEG, min(P.TILT_LIMIT_DEG, degrees))
            self._limit_hit = abs(degrees) > P.TILT_LIMIT_DEG
            self._tilt_t0 = time.monotonic()

    def tilt_now(self) -> tuple[float, int]:
        with self.lock:
            span = self._tilt_to - self._tilt_from
            done = abs(span) / self._tilt_rate
            t = time.monotonic() - self._tilt_t0
            if t >= done:
                status = P.TILT_STATUS_LIMIT if getattr(self, "_limit_hit", False) \
                    else P.TILT_STATUS_STOPPED
                return self._tilt_to, status
            return self._tilt_from + span * (t / done), P.TILT_STATUS_MOVING

    def accelerometer_counts(self) -> tuple[int, int, int]:
        """Modelled: gravity seen by a sensor pitched up by tilt + stand angle, 819 counts/g,
        +Y up and +Z out of the lens when level."""
        import math
        angle, _ = self.tilt_now()
        pitch = math.radians(angle + self.base_pitch_deg)
        g = P.COUNTS_PER_G
        return 0, int(round(g * math.cos(pitch))), int(round(g * math.sin(pitch)))

    # -- depth stream (device side) ------------------------------------------------------
    def _depth_control(self, value: int) -> None:
        if value == P.DEPTH_START and not self.depth_running:
            self.depth_running = True
            self._frame_start_mf = None
        elif value == P.DEPTH_STOP:
            self.depth_running = False

    def _next_frame_bytes(self) -> bytes | None:
        if self._frames is None:
            self._frames = iter(self.source.frames())
        try:
            frame = next(self._frames)
        except StopIteration:
            return None
        raw = frame.depth
        if frame.units == MM:
            raw = mm_to_raw(raw, self._table)
        if self.camera.registers[P.REG_DEPTH_FORMAT] == P.DEPTH_FORMAT_10BIT:
            return pack_bits(np.minimum(raw, 1023), 10)
        return pack_11bit(raw)

    def _microframe(self, mf: int, state: dict) -> IsoPacket:
        """What the depth endpoint sends in microframe `mf`."""
        if not self.depth_running or time.monotonic() < self._stall_until:
            # a stopped or stalled camera abandons the frame it was sending; when it comes
            # back it starts a fresh frame schedule
            state["frame"] = None
            state.pop("mf0", None)
            return IsoPacket(ISO_OK, b"")
        frame = state.get("frame")
        if frame is None:
            if "mf0" in state:
                due = state["mf0"] + (state["scheduled"] * P.MICROFRAMES_PER_SECOND) \
                    // P.FRAME_RATE
                if mf < due:
                    return IsoPacket(ISO_OK, b"")
            else:
                state["mf0"], state["scheduled"] = mf, 0
            state["scheduled"] += 1
            data = self._next_frame_bytes()
            if data is None:
                return IsoPacket(ISO_OK, b"")          # source ended: the camera idles
            ticks = P.TIMESTAMP_HZ // P.MICROFRAMES_PER_SECOND
            frame = state["frame"] = {"data": data, "k": 0,
                                      "n": P.packets_per_frame(len(data)),
                                      "ts": (state["ts0"] + mf * ticks) & 0xFFFFFFFF}
        k, n = frame["k"], frame["n"]
        flag = P.DEPTH_FLAG | (P.FLAG_START if k == 0 else P.FLAG_END if k == n - 1
                               else P.FLAG_MIDDLE)
        payload = frame["data"][k * P.DEPTH_PAYLOAD:(k + 1) * P.DEPTH_PAYLOAD]
        header = bytearray(P.PacketHeader(flag, self._seq, frame["ts"]).pack())
        self._seq = (self._seq + 1) & 0xFF
        self.stats.packets_sent += 1
        frame["k"] = k + 1
        if k == n - 1:
            state["frame"] = None
            self.stats.frames_sent += 1
            limit = self.faults.unplug_after_frames
            if limit is not None and self.stats.frames_sent >= limit:
                state["unplug"] = True
        rng = self._rng
        if self.faults.packet_loss and rng.random() < self.faults.packet_loss:
            self.stats.packets_lost += 1
            return IsoPacket(ISO_STATUS_ERROR, b"")
        if self.faults.corrupt_headers and rng.random() < self.faults.corrupt_headers:
            self.stats.packets_corrupted += 1
            where = rng.choice((0, 1, 3, 5))
            header[where] ^= 1 << rng.randrange(8)
        return IsoPacket(ISO_OK, bytes(header) + payload)


class _Transfer:
    __slots__ = ("packets", "size", "ready_mf")

    def __init__(self, size: int):
        self.size = size
        self.packets: list[IsoPacket] = []
        self.ready_mf = 0            # the first microframe it can take (after resubmission)


class _VirtualIsoStream(IsoStream):
    """The host controller's view: queued transfers filled microframe by microframe."""

    def __init__(self, kinect: VirtualKinect, transfers: int, packets_per_transfer: int,
                 packet_size: int, on_packets: PacketCallback, on_error: ErrorCallback):
        self.k = kinect
        self.packet_size = packet_size
        self.on_packets = on_packets
        self.on_error = on_error
        self.queued: deque[_Transfer] = deque(_Transfer(packets_per_transfer)
                                              for _ in range(transfers))
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="virtual-kinect-iso", daemon=True)
        self._state = {"ts0": kinect._rng.randrange(1 << 32)}
        self._thread.start()

    @property
    def running(self) -> bool:
        return self._thread.is_alive()

    def stop(self, timeout_s: float = 1.0) -> None:
        self._stop.set()
        if threading.current_thread() is not self._thread:
            self._thread.join(timeout_s)

    def _run(self) -> None:
        k = self.k
        mf = 0
        t0 = time.monotonic()
        per_loop = sum(t.size for t in self.queued)
        while not self._stop.is_set():
            completed: list[_Transfer] = []
            with k.lock:
                if not k.connected:
                    break
                target = int((time.monotonic() - t0) * P.MICROFRAMES_PER_SECOND) \
                    if k.realtime else mf + per_loop
                stalled = time.monotonic() < k._stall_until
                while mf < target and not stalled:
                    pkt = k._microframe(mf, self._state)
                    mf += 1
                    if self.queued and self.queued[0].ready_mf < mf:
                        t = self.queued[0]
                        if len(pkt.data) > self.packet_size:     # babble: the slot overflows
                            pkt = IsoPacket(ISO_STATUS_ERROR, b"")
                        t.packets.append(pkt)
                        if len(t.packets) == t.size:
                            # Handed to the host at once, as libusb calls back per transfer:
                            # a slow frame source that keeps the clock ahead of us must not
                            # hold completed transfers back (and starve the host) meanwhile.
                            completed.append(self.queued.popleft())
                            break
                    elif pkt.data:
                        k.stats.packets_unqueued += 1
                    if self._state.pop("unplug", False):
                        break
                unplug_now = "unplug" in self._state or (
                    k.faults.unplug_after_frames is not None
                    and k.stats.frames_sent >= k.faults.unplug_after_frames)
                if stalled and not k.realtime:
                    t0 = time.monotonic() - mf / P.MICROFRAMES_PER_SECOND
                idle = stalled or (k.realtime and mf >= target)
            for t in completed:
                if self._stop.is_set():
                    break
                handed = time.monotonic()
                try:
                    self.on_packets(t.packets)
                finally:
                    t.packets = []
                    # Resubmitted once the host is done with it: in real time the microframes
                    # of the host's work find no room in this transfer (the next queued one
                    # takes them, if there is one), as on a real bus.
                    if k.realtime:
                        t.ready_mf = mf + int((time.monotonic() - handed) * P.MICROFRAMES_PER_SECOND)
                    self.queued.append(t)
            if unplug_now:
                k.faults.unplug_after_frames = None
                k.unplug()
            if idle:                               # nothing due yet
                time.sleep(0.001)
        if not k.connected and not self._stop.is_set():
            self.on_error(DeviceGone("the Kinect was unplugged while streaming depth",
                                     hint="plug it back in; the stream restarts when it "
                                          "reappears"))


class VirtualHandle(DeviceHandle):
    def __init__(self, device: _VirtualDevice):
        self.device = device
        self.kinect = device.kinect
        self.generation = device.kinect.generation
        self.info = device.info
        self.closed = False
        self.streams: list[_VirtualIsoStream] = []

    def _check(self) -> None:
        k = self.kinect
        if self.closed:
            raise UsbError("the USB device handle is already closed")
        if not k.connected or k.generation != self.generation:
            raise DeviceGone(f"the Kinect at {self.info.location} is gone (unplugged)",
                             hint="plug it back in and run the command again")

    def serial_number(self) -> str | None:
        self._check()
        return self.device.serial()

    def kernel_driver_active(self, interface: int) -> bool:
        self._check()
        return isinstance(self.device, _Camera) and interface == 0 and \
            self.device.kernel_driver_bound

    def detach_kernel_driver(self, interface: int) -> None:
        self._check()
        if isinstance(self.device, _Camera) and interface == 0:
            self.device.kernel_driver_bound = False

    def attach_kernel_driver(self, interface: int) -> None:
        self._check()
        if isinstance(self.device, _Camera) and interface == 0 and self.kinect.gspca_bound:
            self.device.kernel_driver_bound = True

    def claim_interface(self, interface: int) -> None:
        self._check()
        d = self.device
        if interface >= d.interfaces:
            raise UsbError(f"interface {interface} does not exist on {self.info.location}")
        if isinstance(d, _Camera) and d.kernel_driver_bound:
            raise UsbBusy(f"the camera at {self.info.location} is busy: the gspca_kinect kernel "
                          "driver holds interface 0",
                          hint="run `sudo modprobe -r gspca_kinect` or install "
                               "systemd/blacklist-gspca-kinect.conf")
        owner = d.claimed.get(interface)
        if owner is not None and owner is not self:
            raise UsbBusy(f"interface {interface} of {self.info.location} is claimed by "
                          "another program", hint="close the other program using the Kinect")
        d.claimed[interface] = self

    def release_interface(self, interface: int) -> None:
        if self.device.claimed.get(interface) is self:
            del self.device.claimed[interface]

    def set_alt_setting(self, interface: int, alt: int) -> None:
        self._check()
        if self.device.claimed.get(interface) is not self:
            raise UsbError(f"interface {interface} must be claimed before choosing its "
                           "alternate setting")
        max_alt = 1 if isinstance(self.device, _Camera) and self.kinect.model == P.MODEL_K4W \
            else 0
        if alt > max_alt:
            raise UsbPipeError(f"alternate setting {alt} does not exist")
        self.device.alt[interface] = alt

    def control_out(self, request_type, request, value, index, data, timeout_ms) -> int:
        return self._control(request_type, request, value, index, bytes(data), 0, timeout_ms)

    def control_in(self, request_type, request, value, index, length, timeout_ms) -> bytes:
        return bytes(self._control(request_type, request, value, index, b"", length,
                                   timeout_ms))

    def _control(self, request_type, request, value, index, data, length, timeout_ms):
        if not timeout_ms or timeout_ms <= 0:
            raise ValueError("control transfers need a finite timeout")
        with self.kinect.lock:
            self._check()
            if self.kinect.faults.stall_control > 0:
                self.kinect.faults.stall_control -= 1
                raise UsbPipeError(f"control request 0x{request:02x} to {self.info.location} "
                                   "stalled")
            return self.device.control(self, request_type, request, value, index, data, length,
                                       timeout_ms)

    def bulk_out(self, endpoint, data, timeout_ms) -> int:
        with self.kinect.lock:
            self._check()
            return self.device.bulk_out(endpoint, data, timeout_ms)

    def bulk_in(self, endpoint, length, timeout_ms) -> bytes:
        self._check()
        return self.device.bulk_in(endpoint, length, timeout_ms)

    def max_iso_packet_size(self, endpoint: int) -> int:
        self._check()
        return P.ISO_PACKET_SIZE_FALLBACK if isinstance(self.device, _Camera) and \
            endpoint in (P.EP_DEPTH, P.EP_VIDEO) else 0

    def start_iso(self, endpoint, packet_size, transfers, packets_per_transfer, on_packets,
                  on_error) -> IsoStream:
        self._check()
        d = self.device
        if not isinstance(d, _Camera) or endpoint != P.EP_DEPTH:
            raise UsbError(f"endpoint 0x{endpoint:02x} is not a depth endpoint this virtual "
                           "device streams")
        if d.claimed.get(0) is not self:
            raise UsbError("interface 0 must be claimed before streaming")
        if d.alt.get(0, 0) != d.iso_endpoints_alt:
            raise UsbPipeError(f"endpoint 0x{endpoint:02x} has no bandwidth in alternate "
                               f"setting {d.alt.get(0, 0)} (Kinect for Windows needs 1)")
        if packet_size < 1760:
            raise UsbError(f"isochronous packets of {packet_size} bytes cannot hold the "
                           "1760-byte depth packets")
        stream = _VirtualIsoStream(self.kinect, transfers, packets_per_transfer, packet_size,
                                   on_packets, on_error)
        self.streams.append(stream)
        return stream

    def close(self) -> None:
        if self.closed:
            return
        for s in self.streams:
            s.stop()
        for iface in list(self.device.claimed):
            self.release_interface(iface)
        self.closed = True


class VirtualTransport(Transport):
    name = "virtual"

    def __init__(self, *kinects: VirtualKinect):
        self.kinects = list(kinects)

    def list_devices(self, vendor_id: int | None = None) -> list[UsbDeviceInfo]:
        infos = []
        for k in self.kinects:
            with k.lock:
                if k.connected:
                    infos.extend(d.info for d in k.devices)
        return [i for i in infos if vendor_id is None or i.vendor_id == vendor_id]

    def open(self, info: UsbDeviceInfo) -> DeviceHandle:
        for k in self.kinects:
            with k.lock:
                if not k.connected:
                    continue
                for d in k.devices:
                    if d.address == info.address and k.bus == info.bus:
                        if k.access_denied:
                            raise UsbAccessDenied(
                                f"no permission to open the Kinect at {info.location}",
                                hint="install the udev rule: sudo cp systemd/60-kinect.rules "
                                     "/etc/udev/rules.d/ && sudo udevadm control "
                                     "--reload-rules && sudo udevadm trigger, then replug")
                        return VirtualHandle(d)
        raise DeviceGone(f"no device at {info.location} any more (unplugged?)",
                         hint="plug the Kinect back in and try again")

    def close(self) -> None:
        for k in self.kinects:
            k.close()

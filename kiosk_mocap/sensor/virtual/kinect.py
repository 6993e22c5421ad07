"""One virtual sensor: its devices, motor and depth state, faults on demand, and what its depth
endpoint sends in each microframe.

Timing: each microframe (125 us) carries at most one depth packet, 242 per 11-bit frame at
30 Hz, the rest idle (zero-length). Every packet of a frame carries the frame's timestamp,
taken at its first microframe; a lost packet shows up as a packet with error status and no
data (the device still counted it, so the next sequence number skips it).
"""

from __future__ import annotations

import itertools
import random
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .. import protocol as P
from ..depth import (DepthCalibration, PadInfo, ZeroPlane, REG_INFO_FIELDS, mm_to_raw,
                     pack_11bit, pack_bits, raw_to_mm_table)
from ..sources import MM, FrameSource, TestPattern
from ..transport import ISO_OK, IsoPacket
from .devices import ISO_STATUS_ERROR, _Audio, _Camera, _Motor, _VirtualDevice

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

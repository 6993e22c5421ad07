"""Depth frames from isochronous packets: reassembly, loss accounting, delivery.

Policy for lost packets: a frame that lost a few packets (at most MAX_GAP in a row) is still
delivered, with the rows those packets covered marked invalid in `valid_rows` and set to "no
reading" (raw 2047, 0 mm). Nothing from an earlier frame can leak in: every frame is assembled
in a fresh buffer. A frame whose start was never seen while out of sync, whose packets contradict their position,
or that lost more than MAX_GAP packets in a row is dropped and counted.

Positions come from the sequence numbers, so packets lost across a frame boundary (the end of
one frame and the start of the next) still leave both frames placeable.
"""

from __future__ import annotations

import queue
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from . import protocol as P
from .depth import rows_touching_bytes, unpack_11bit
from .transport import IsoPacket, IsoStream, UsbError
from ..errors import KioskError

MAX_GAP = 5                      # libfreenect re-syncs after more than 5 lost packets
_FILL = b"\xff"                  # all-ones bytes unpack to 2047 = no reading


@dataclass
class StreamCounters:
    frames: int = 0              # delivered to the reader
    dropped_frames: int = 0      # seen (at least in part) but not deliverable
    partial_frames: int = 0      # delivered with some rows invalid
    overflow_frames: int = 0     # complete, but the reader was too slow (drop mode only)
    packets: int = 0             # packets with a good header
    lost_packets: int = 0        # missing, counted from sequence gaps
    bad_packets: int = 0         # error status, bad magic or flag, oversize
    resyncs: int = 0
    reassembly_cpu_s: float = 0.0  # the USB thread's CPU spent here, on the host's side

    def copy(self) -> "StreamCounters":
        return StreamCounters(**vars(self))


@dataclass
class AssembledFrame:
    """Packed bytes as they came off the wire plus what is known to be missing."""
    data: bytearray
    missing: list[tuple[int, int]]        # byte ranges that never arrived
    timestamp: int                        # of the last packet received, as libfreenect
    lost_packets: int
    arrived_s: float = 0.0                # host monotonic clock when its last packet came


class Reassembler:
    """The packet-by-packet state machine. Not thread-safe: one stream thread feeds it."""

    def __init__(self, frame_bytes: int = P.DEPTH_11BIT_FRAME_BYTES,
                 payload: int = P.DEPTH_PAYLOAD, stream_flag: int = P.DEPTH_FLAG,
                 counters: StreamCounters | None = None):
        self.frame_bytes = frame_bytes
        self.payload = payload
        self.n = P.packets_per_frame(frame_bytes, payload)
        self.last_len = frame_bytes - (self.n - 1) * payload
        self.flag = stream_flag
        self.c = counters or StreamCounters()
        self.synced = False
        self.orphan = False          # saw packets of a frame whose start we missed
        self.counted = False         # ... and that frame is already in dropped_frames
        self.k = 0
        self.seq = 0
        self._new_frame()

    def _new_frame(self) -> None:
        self.buf = bytearray(_FILL * self.frame_bytes)
        self.got = 0
        self.missing: list[tuple[int, int]] = []
        self.frame_lost = 0
        self.ts = 0

    def _drop(self) -> None:
        self.c.dropped_frames += 1
        self._new_frame()

    def _miss(self, first: int, count: int) -> None:
        for pos in range(first, first + count):
            start = pos * self.payload
            self.missing.append((start, start + (self.last_len if pos == self.n - 1
                                                 else self.payload)))
        self.frame_lost += count

    def feed(self, packets: Sequence[IsoPacket], out: list[AssembledFrame]) -> None:
        c = self.c
        flag_start = self.flag | P.FLAG_START
        flag_mid = self.flag | P.FLAG_MIDDLE
        flag_end = self.flag | P.FLAG_END
        n = self.n
        for status, data in packets:
            size = len(data)
            if size == 0:
                if status:
                    c.bad_packets += 1
                continue
            if status or size < P.HEADER_SIZE or data[0] != 0x52 or data[1] != 0x42:
                c.bad_packets += 1
                continue
            flag = data[3]
            if flag != flag_mid and flag != flag_start and flag != flag_end:
                c.bad_packets += 1
                continue
            seq = data[5]
            c.packets += 1
            if self.synced:
                lost = (seq - self.seq) & 0xFF
                if lost > MAX_GAP:
                    c.resyncs += 1
                    self.synced = False
                    if self.got:
                        self._drop()
                        # the packet in hand belongs to the dropped frame unless the gap
                        # ran past that frame's end
                        self.counted = self.k + lost < n
                else:
                    c.lost_packets += lost
                    pos = self.k + lost
                    if pos >= n:
                        # the rest of this frame, its end included, was lost
                        self._miss(self.k, n - self.k)
                        self._finish(out)
                        pos -= n
                        self._miss(0, pos)
                    elif lost:
                        self._miss(self.k, lost)
                    expect = flag_start if pos == 0 else flag_end if pos == n - 1 else flag_mid
                    if flag != expect:
                        c.resyncs += 1
                        self.synced = False
                        self._drop()
                        self.counted = flag != flag_start
                    else:
                        self._place(pos, data, size, out)
                        continue
            # not synced: wait for a start packet
            if flag == flag_start:
                if self.orphan and not self.counted:
                    c.dropped_frames += 1
                self.orphan = self.counted = False
                self.synced = True
                self._new_frame()
                self._place(0, data, size, out)
            elif flag == flag_end:
                if not self.counted:
                    c.dropped_frames += 1
                self.orphan = self.counted = False
            else:
                self.orphan = True

    def _place(self, pos: int, data, size: int, out: list[AssembledFrame]) -> None:
        want = self.last_len if pos == self.n - 1 else self.payload
        got = size - P.HEADER_SIZE
        start = pos * self.payload
        if got > want:
            # longer than the slot: the header or the length is wrong; keep nothing of it
            self.c.bad_packets += 1
            self._miss(pos, 1)
        else:
            self.buf[start:start + got] = data[P.HEADER_SIZE:size]
            if got < want:
                self.missing.append((start + got, start + want))
            self.got += 1
        self.ts = int.from_bytes(data[8:12], "little")
        self.seq = (data[5] + 1) & 0xFF
        self.k = pos + 1
        if pos == self.n - 1:
            self._finish(out)

    def _finish(self, out: list[AssembledFrame]) -> None:
        if self.got == 0:
            self._drop()
        else:
            out.append(AssembledFrame(self.buf, self.missing, self.ts, self.frame_lost))
            self._new_frame()
        self.k = 0


@dataclass
class DepthFrame:
    """One depth frame as the rest of kiosk-mocap sees it."""
    mm: np.ndarray               # (480, 640) uint16 millimetres, 0 = no reading
    raw: np.ndarray              # (480, 640) uint16 disparity, 2047 = no reading
    valid_rows: np.ndarray       # (480,) bool: False where packets were lost
    timestamp: int               # device clock, 32-bit ticks (about 60 MHz)
    time_s: float                # seconds since the stream's first frame (device clock)
    index: int                   # frames delivered so far on this stream, from 0
    lost_packets: int
    arrived_s: float = 0.0       # host monotonic clock (time.monotonic) when it was complete

    @property
    def complete(self) -> bool:
        return bool(self.valid_rows.all())


class StreamEnded(KioskError):
    """The depth stream stopped (unplug, stall, or stop())."""


class DepthStream:
    """Frames from a running depth stream; `read()` gives them in order.

    `when_full` decides what happens when the reader falls behind: "drop" (default; live use)
    drops the oldest undelivered frame and counts it in overflow_frames, never blocking the
    USB thread; "wait" holds the USB thread until there is room (offline work against the
    virtual Kinect, where it makes the bus run as fast as the reader).
    """

    def __init__(self, raw_to_mm: np.ndarray, max_queue: int = 4, when_full: str = "drop"):
        if when_full not in ("drop", "wait"):
            raise ValueError("when_full is 'drop' or 'wait'")
        self.table = raw_to_mm
        self.counters = StreamCounters()
        self.reassembler = Reassembler(counters=self.counters)
        self._queue: queue.Queue = queue.Queue(maxsize=max_queue)
        self.when_full = when_full
        self._lock = threading.Lock()
        self._stopped = threading.Event()
        self.error: KioskError | None = None
        self.iso: IsoStream | None = None
        self._ts_first: int | None = None
        self._ts_last = 0
        self._ts_high = 0
        self._delivered = 0
        self.on_stop = None      # set by the driver: what to do when the reader stops us

    # -- USB thread side -------------------------------------------------------------------
    def on_packets(self, packets: Sequence[IsoPacket]) -> None:
        out: list[AssembledFrame] = []
        started = time.thread_time()
        with self._lock:
            self.reassembler.feed(packets, out)
            self.counters.reassembly_cpu_s += time.thread_time() - started
        now = time.monotonic()
        for frame in out:
            frame.arrived_s = now
            self._put(frame)

    def on_error(self, error: UsbError) -> None:
        self.error = error
        self._put_event(error)

    def _put(self, item) -> None:
        if self.when_full == "wait":
            while not self._stopped.is_set():
                try:
                    self._queue.put(item, timeout=0.05)
                    return
                except queue.Full:
                    continue
            return
        self._put_event(item)

    def _put_event(self, item) -> None:
        # Into the queue even when it is full, by dropping the oldest frame: an error must get
        # through, and in "drop" mode a new frame is worth more than an old one.
        while True:
            try:
                self._queue.put_nowait(item)
                return
            except queue.Full:
                try:
                    old = self._queue.get_nowait()
                    if isinstance(old, AssembledFrame):
                        self.counters.overflow_frames += 1
                except queue.Empty:
                    pass

    # -- reader side -----------------------------------------------------------------------
    def read(self, timeout: float = 1.0) -> DepthFrame:
        """The next frame, or an exception: DeviceGone on unplug, StreamEnded when no frame
        came within `timeout` seconds or the stream was stopped."""
        if self._stopped.is_set() and self._queue.empty():
            raise self.error or StreamEnded("the depth stream was stopped")
        try:
            item = self._queue.get(timeout=timeout)
        except queue.Empty:
            raise StreamEnded(
                f"no depth frame arrived within {timeout:g} s",
                hint="the Kinect may have stalled or lost power: check its power supply and "
                     "USB cable, then unplug and replug it") from None
        if isinstance(item, BaseException):
            self._stopped.set()
            raise item
        return self._convert(item)

    def _convert(self, f: AssembledFrame) -> DepthFrame:
        raw = unpack_11bit(f.data)
        if f.missing:
            bad = rows_touching_bytes(f.missing)
            raw[bad] = P.RAW_NO_READING
            valid = ~bad
            self.counters.partial_frames += 1
        else:
            valid = np.ones(P.HEIGHT, dtype=bool)
        mm = np.take(self.table, raw)
        # unwrap the 32-bit device clock (wraps every ~71 s at 60 MHz)
        if self._ts_first is None:
            self._ts_first = f.timestamp
        elif f.timestamp < self._ts_last:
            self._ts_high += 1 << 32
        self._ts_last = f.timestamp
        ticks = self._ts_high + f.timestamp - self._ts_first
        index = self._delivered
        self._delivered += 1
        self.counters.frames += 1
        return DepthFrame(mm=mm, raw=raw, valid_rows=valid, timestamp=f.timestamp,
                          time_s=ticks / P.TIMESTAMP_HZ, index=index,
                          lost_packets=f.lost_packets, arrived_s=f.arrived_s)

    def __iter__(self):
        while True:
            try:
                yield self.read()
            except StreamEnded:
                return

    def snapshot(self) -> StreamCounters:
        with self._lock:
            return self.counters.copy()

    def stop(self) -> None:
        if self._stopped.is_set() and self.iso is None:
            return
        self._stopped.set()
        if self.on_stop is not None:
            fn, self.on_stop = self.on_stop, None
            fn()
        self.iso = None

    def __enter__(self) -> "DepthStream":
        return self

    def __exit__(self, *exc) -> None:
        self.stop()

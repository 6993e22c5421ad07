"""Frame sources for the virtual Kinect: what its depth camera 'sees'.

A source is any object with `frames()` yielding `SourceFrame`s and an optional `calibration`
(the one the frames were made with, so the virtual device reports it). Raw 11-bit frames go on
the wire as they are; millimetre frames (a rendered performer) are turned into disparities with
the device's own calibration first.
"""

from __future__ import annotations

import itertools
import queue
import threading
import time
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from .depth import DepthCalibration
from .protocol import HEIGHT, RAW_NO_READING, WIDTH

RAW11 = "raw11"
MM = "mm"


@dataclass(frozen=True)
class SourceFrame:
    depth: np.ndarray            # (480, 640) uint16
    units: str = RAW11           # RAW11 (disparity 0..2047, 2047 = none) or MM (0 = none)
    time_s: float | None = None  # the source's own clock, when it has one


@runtime_checkable
class FrameSource(Protocol):
    name: str
    calibration: DepthCalibration | None

    def frames(self) -> Iterator[SourceFrame]: ...


class TestPattern:
    """A deterministic scene: a sloped floor-to-wall gradient, a box sweeping across, the
    no-reading band the real sensor has along one edge, and a per-frame ripple so that no two
    frames (and no two packets of a frame) carry the same bytes — stale or misplaced data shows.
    """

    __test__ = False     # not a pytest class
    name = "test pattern"
    calibration = None

    def __init__(self, count: int | None = None, start: int = 0):
        self.count = count
        self.start = start
        y, x = np.mgrid[0:HEIGHT, 0:WIDTH]
        self._x, self._y = x, y
        self._base = (820 + (y * 200) // HEIGHT + (x % 64) // 8).astype(np.int32)
        self._base[:, :8] = RAW_NO_READING

    def frame(self, i: int) -> np.ndarray:
        raw = self._base.copy()
        ripple = (self._x * 7 + self._y * 13 + i * 31) % 23
        raw[:, 8:] += ripple[:, 8:]
        cx = 40 + (i * 9) % (WIDTH - 200)
        box = (self._x >= cx) & (self._x < cx + 120) & (self._y >= 120) & (self._y < 400)
        raw[box] = 700 + (i % 50)
        return np.minimum(raw, RAW_NO_READING).astype(np.uint16)

    def frames(self) -> Iterator[SourceFrame]:
        indices = itertools.count(self.start) if self.count is None else \
            range(self.start, self.start + self.count)
        for i in indices:
            yield SourceFrame(self.frame(i), RAW11, i / 30.0)


class ArraySource:
    """Frames given as arrays (tests, or anything already in memory)."""

    def __init__(self, frames: Iterable[np.ndarray], units: str = RAW11,
                 calibration: DepthCalibration | None = None, loop: bool = False,
                 name: str = "arrays"):
        self._frames = list(frames)
        self.units = units
        self.calibration = calibration
        self.loop = loop
        self.name = name

    def frames(self) -> Iterator[SourceFrame]:
        while True:
            for i, f in enumerate(self._frames):
                yield SourceFrame(np.asarray(f, dtype=np.uint16), self.units, i / 30.0)
            if not self.loop or not self._frames:
                return


class FakenectSource:
    """A fakenect recording as the scene; loops like libfreenect's fakenect by default."""

    def __init__(self, directory: str, loop: bool = True):
        from ..formats.fakenect import FakenectReader
        self.reader = FakenectReader(directory)
        self.calibration = self.reader.calibration
        self.loop = loop
        self.name = f"fakenect recording {directory}"

    def frames(self) -> Iterator[SourceFrame]:
        while True:
            first = None
            for entry, raw in self.reader.depth_frames():
                first = entry.walltime if first is None else first
                yield SourceFrame(raw, RAW11, entry.walltime - first)
            if not self.loop:
                return


PRIME_FRAMES = 5
PRIME_TIMEOUT_S = 2.0


class RenderedAhead:
    """Another source's frames, made ahead of time in a background thread.

    A rendered performer takes nearly a whole frame period to draw at 640x480; drawing ahead
    into a bounded queue (`ahead` frames, about a second) lets the virtual Kinect stream in real
    time through the occasional slow frame. An error in the source reaches the reader.
    """

    def __init__(self, source: FrameSource, ahead: int = 30):
        self.source = source
        self.name = source.name
        self.calibration = source.calibration
        self.ahead = ahead

    def frames(self) -> Iterator[SourceFrame]:
        made: queue.Queue = queue.Queue(maxsize=self.ahead)
        stop = threading.Event()
        end = object()

        def produce() -> None:
            try:
                for frame in self.source.frames():
                    while not stop.is_set():
                        try:
                            made.put(frame, timeout=0.1)
                            break
                        except queue.Full:
                            continue
                    if stop.is_set():
                        return
                made.put(end)
            except BaseException as exc:   # handed to the reader, which raises it
                made.put(exc)

        worker = threading.Thread(target=produce, name=f"render {self.name}", daemon=True)
        worker.start()
        # Start with a few frames in hand, so the first ones are not late (and dropped).
        primed = time.monotonic() + PRIME_TIMEOUT_S
        while made.qsize() < min(self.ahead, PRIME_FRAMES) and worker.is_alive() and time.monotonic() < primed:
            time.sleep(0.005)
        try:
            while True:
                item = made.get()
                if item is end:
                    return
                if isinstance(item, BaseException):
                    raise item
                yield item
        finally:
            stop.set()
            # An abandoned generator is closed by whichever thread the garbage collector runs
            # in, the worker's own included; it stops by itself once `stop` is set.
            if threading.current_thread() is not worker:
                worker.join(timeout=2.0)

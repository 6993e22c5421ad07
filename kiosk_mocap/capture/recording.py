"""A take being recorded, written so that nothing but the frame in hand can be lost.

Every frame goes to the operating system as soon as it is tracked (a killed service loses no
written frame: the kernel has it), and a background thread fsyncs the file once a second (a
power cut loses at most that second). Closing finishes the document, fsyncs it and writes the
sidecar. When the disk fills mid-take, the spool's reserve file is given up and the take is
cut back to its last whole frame in place and closed, so it stays a valid take without needing
room for a copy.
"""

from __future__ import annotations

import errno
import os
import threading
from pathlib import Path

import numpy as np

from ..errors import KioskError
from ..formats import sidecar as _sidecar
from ..formats.kinect_xml import DOCUMENT_TAIL, FRAME_TAG, TakeWriter, read_take
from ..skeleton import JOINT_COUNT, TrackingState
from .spool import Spool, TakeFiles

FSYNC_EVERY_S = 1.0
_FRAME_END = f"</{FRAME_TAG}>\n".encode("ascii")
_TAIL_SCAN = 1 << 16


class DiskFull(Exception):
    """The take's disk is full (ENOSPC or EDQUOT while writing it)."""


def _is_full(exc: BaseException) -> bool:
    """ENOSPC/EDQUOT, raised as it is or (by `atomic_output`) as the cause of a KioskError."""
    for e in (exc, exc.__cause__):
        if isinstance(e, OSError) and e.errno in (errno.ENOSPC, errno.EDQUOT):
            return True
    return False


class Recording:
    def __init__(self, spool: Spool, files: TakeFiles, meta: dict):
        self.spool = spool
        self.files = files
        try:
            self.writer = TakeWriter(files.xml, meta)
        except (OSError, KioskError) as exc:
            if _is_full(exc):
                raise DiskFull(str(exc)) from exc
            raise
        self._first_time: float | None = None
        self.last_time = 0.0
        self.frames = 0
        self.tracked_joints = 0
        self._sync_fd = os.open(files.xml, os.O_RDONLY | os.O_CLOEXEC)
        self._done = threading.Event()
        self.sync_error: OSError | None = None
        self._syncer = threading.Thread(target=self._sync_loop, name=f"fsync {files.id}",
                                        daemon=True)
        self._syncer.start()

    @property
    def meta(self) -> dict:
        return self.writer.meta

    @property
    def duration_s(self) -> float:
        return self.last_time if self.frames else 0.0

    def _sync_loop(self) -> None:
        # fsync on a second descriptor of the same file: the capture thread never waits for
        # the disk, and whatever it has handed to the kernel is on disk within a second.
        while not self._done.wait(FSYNC_EVERY_S):
            try:
                os.fsync(self._sync_fd)
            except OSError as exc:
                self.sync_error = exc

    def time_of(self, time_s: float) -> float:
        """Where a frame at `time_s` on the sensor's clock falls in the take (0 = its first)."""
        if self._first_time is None:
            return 0.0
        return max(time_s - self._first_time, self.last_time)

    def append(self, time_s: float, smoothed: np.ndarray, states: np.ndarray) -> None:
        """One tracked frame (time from the sensor's clock; the take starts at 0)."""
        t = self.time_of(time_s)
        if self._first_time is None:
            self._first_time = time_s
        positions = np.zeros((JOINT_COUNT, 3))
        seen = states != TrackingState.NOT_TRACKED
        positions[seen] = smoothed[seen]
        try:
            self.writer.append(t, positions, states)
            self.writer.flush()
        except OSError as exc:
            if _is_full(exc):
                raise DiskFull(str(exc)) from exc
            raise
        self.last_time = t
        self.frames += 1
        self.tracked_joints += int((states == TrackingState.TRACKED).sum())

    @property
    def tracked_share(self) -> float:
        return self.tracked_joints / (self.frames * JOINT_COUNT) if self.frames else 0.0

    def _stop_syncing(self) -> None:
        self._done.set()
        self._syncer.join()
        os.close(self._sync_fd)

    def close(self) -> None:
        """Finish the document and write the final sidecar; DiskFull when there is no room."""
        self._stop_syncing()
        try:
            self.writer.close()
        except (OSError, KioskError) as exc:
            if _is_full(exc):
                raise DiskFull(str(exc)) from exc
            raise

    def close_cut(self) -> int:
        """After DiskFull: keep the frames written whole, close the take in place and write its
        sidecar, using the spool's reserve. Returns the frames kept (0: the files are gone)."""
        if not self._done.is_set():
            self._stop_syncing()
        try:
            self.writer.close()          # its stream is closed whether or not this works
        except (OSError, KioskError):
            pass
        self.spool.give_up_reserve()
        xml = self.files.xml
        kept = _cut_to_last_frame(xml)
        if kept == 0:
            self.spool.delete(self.files)
            return 0
        take = read_take(xml)
        digest, size = _sidecar.file_sha256(xml)
        _sidecar.write_sidecar(xml, _sidecar.build_sidecar(
            times=take.times, xml_sha256=digest, xml_bytes=size, meta=self.writer.meta,
            status="complete"))
        return len(take)

    def discard(self) -> None:
        if not self._done.is_set():
            self._stop_syncing()
        try:
            self.writer.close()
        except (OSError, KioskError):
            pass
        self.spool.delete(self.files)


def _cut_to_last_frame(xml: Path) -> int:
    """Truncate a take after its last whole frame and end the document; a nonzero result when
    at least one frame is left (the count is not known here, only that there is one)."""
    with open(xml, "r+b") as f:
        size = f.seek(0, os.SEEK_END)
        start = max(0, size - _TAIL_SCAN)
        f.seek(start)
        end = f.read().rfind(_FRAME_END)
        if end < 0:
            return 0
        f.truncate(start + end + len(_FRAME_END))
        f.seek(0, os.SEEK_END)
        f.write(DOCUMENT_TAIL.encode("ascii"))
        f.flush()
        os.fsync(f.fileno())
    return 1

"""Writing a take: the live `TakeWriter` and `write_take`, both printing the shortest text that
reads back as the same float32, and both writing the sidecar with the XML's hash.
"""

from __future__ import annotations

import array
import hashlib
import os
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

import numpy as np

from ...errors import InputError
from ...skeleton import JOINT_COUNT, JOINT_NAMES, Take
from .. import sidecar as _sidecar
from ..atomic import atomic_output
from ..timespan import TICKS_PER_SECOND, format_ticks_array, seconds_to_ticks
from .layout import DOCUMENT_HEAD, DOCUMENT_TAIL, FRAME_TAG, STATE_NAMES

def _frame_template() -> str:
    joint = ("      <SerializableJoint>\n"
             "        <JointID>{name}</JointID>\n"
             "        <TrackingState>%s</TrackingState>\n"
             "        <Position>\n"
             "          <X>%s</X>\n"
             "          <Y>%s</Y>\n"
             "          <Z>%s</Z>\n"
             "        </Position>\n"
             "      </SerializableJoint>\n")
    return (f"  <{FRAME_TAG}>\n    <KeyTime>%s</KeyTime>\n    <Joints>\n"
            + "".join(joint.format(name=name) for name in JOINT_NAMES)
            + f"    </Joints>\n  </{FRAME_TAG}>\n")


_FRAME_TEMPLATE = _frame_template()
_STATE_NAME_ARRAY = np.array(STATE_NAMES)
_WRITE_CHUNK = 1024


def _prepare(times, positions, states, offset_ticks: int,
             after_ticks: int | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Validated (ticks, float32 positions, states) for frames about to be written."""
    times = np.asarray(times, dtype=np.float64).reshape(-1)
    count = len(times)
    positions = np.asarray(positions, dtype=np.float64)
    states = np.asarray(states)
    if positions.shape != (count, JOINT_COUNT, 3):
        raise ValueError(f"positions must be ({count}, {JOINT_COUNT}, 3), got {positions.shape}")
    if states.shape != (count, JOINT_COUNT):
        raise ValueError(f"states must be ({count}, {JOINT_COUNT}), got {states.shape}")
    if count and (states.min() < 0 or states.max() > 2 or not np.array_equal(states, np.round(states))):
        raise ValueError("tracking states must be 0 (NotTracked), 1 (Inferred) or 2 (Tracked)")
    states = states.astype(np.uint8)
    if not np.isfinite(times).all():
        raise ValueError("frame times must be finite")
    ticks = np.rint(times * TICKS_PER_SECOND).astype(np.int64) + offset_ticks
    if count > 1 and (np.diff(ticks) < 0).any():
        raise ValueError(f"frame times go backwards at frame {int(np.argmax(np.diff(ticks) < 0)) + 1}")
    if count and after_ticks is not None and ticks[0] < after_ticks:
        raise ValueError("frame times go backwards: this frame is earlier than the last one written")
    with np.errstate(over="ignore", invalid="ignore"):
        single = positions.astype(np.float32)
    finite = np.isfinite(single).all(axis=2)
    # A NotTracked joint's position means nothing (the SDK reports zeros): a NaN there is only
    # a placeholder, written as 0 so that the file stays readable.
    unusable = ~finite & (states != 0)
    if unusable.any():
        frame, joint = (int(i) for i in np.argwhere(unusable)[0])
        raise ValueError(f"frame {frame}: joint {JOINT_NAMES[joint]} is not finite in 32-bit "
                         f"floats: {positions[frame, joint].tolist()}")
    single[~finite] = 0.0
    return ticks, single, states


def _encode(ticks: np.ndarray, single: np.ndarray, states: np.ndarray) -> bytes:
    """The XML text of prepared frames."""
    count = len(ticks)
    # numpy prints float32 with the shortest digits that read back as the same float32.
    numbers = single.astype(str)
    names = _STATE_NAME_ARRAY[states]
    rows = np.concatenate([names[..., None], numbers], axis=2).reshape(count, 4 * JOINT_COUNT).tolist()
    keytimes = format_ticks_array(ticks)
    template = _FRAME_TEMPLATE
    return "".join([template % (keytime, *row) for keytime, row in zip(keytimes, rows)]).encode("ascii")


def _encode_all(ticks: np.ndarray, single: np.ndarray, states: np.ndarray) -> Iterator[bytes]:
    for start in range(0, len(ticks), _WRITE_CHUNK):
        stop = start + _WRITE_CHUNK
        yield _encode(ticks[start:stop], single[start:stop], states[start:stop])


def _offset_ticks(meta: dict) -> int:
    offset = meta.get("start_offset")
    return 0 if offset is None else seconds_to_ticks(offset)


def _fsync_folder(path: Path) -> None:
    try:
        fd = os.open(path.parent, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


class TakeWriter:
    """A take written frame by frame while it is recorded.

    Frames go straight into the file so that a crash loses at most what was not yet flushed;
    `kiosk-mocap repair` closes such a file. A sidecar with status "recording" is written at
    once (so the metadata survives a crash) and the final one on close().

    meta is the take's metadata (as Take.meta); it may be updated until close(), e.g. with
    meta["dropped_frames"] counted by the sensor. meta["start_offset"] (seconds) is added to
    every time written.
    """

    def __init__(self, path: str | os.PathLike, meta: dict[str, Any] | None = None, *,
                 overwrite: bool = False):
        self.path = Path(path)
        self.meta = dict(meta or {})
        self._offset = _offset_ticks(self.meta)
        self._digest = hashlib.sha256()
        self._size = 0
        self._ticks = array.array("q")
        self._closed = False
        try:
            self._stream = open(self.path, "wb" if overwrite else "xb")
        except FileExistsError:
            raise InputError(f"{self.path} already exists", self.path,
                             hint="choose another name, or overwrite it on purpose") from None
        except FileNotFoundError:
            raise InputError(f"the folder {self.path.parent} does not exist", self.path) from None
        try:
            self._write(DOCUMENT_HEAD.encode("ascii"))
            self._stream.flush()
            _sidecar.write_sidecar(self.path, _sidecar.build_sidecar(
                times=np.empty(0), xml_sha256=None, xml_bytes=None, meta=self.meta,
                status="recording"))
        except BaseException:
            self._stream.close()
            self.path.unlink(missing_ok=True)
            raise

    @property
    def frame_count(self) -> int:
        return len(self._ticks)

    def _write(self, data: bytes) -> None:
        self._stream.write(data)
        self._digest.update(data)
        self._size += len(data)

    def append(self, time_s: float, positions, states) -> None:
        """One frame: time in seconds, positions (20, 3) metres, states (20,)."""
        self.append_many([time_s], np.asarray(positions)[None], np.asarray(states)[None])

    def append_many(self, times, positions, states) -> None:
        """Several frames: times (n,), positions (n, 20, 3), states (n, 20)."""
        if self._closed:
            raise ValueError("the take is closed")
        ticks, single, states = _prepare(times, positions, states, self._offset,
                                         self._ticks[-1] if self._ticks else None)
        for data in _encode_all(ticks, single, states):
            self._write(data)
        self._ticks.extend(ticks.tolist())

    def flush(self, fsync: bool = False) -> None:
        """Hand the frames so far to the OS; with fsync, also wait until they are on disk."""
        self._stream.flush()
        if fsync:
            os.fsync(self._stream.fileno())

    def close(self) -> None:
        """Finish the document and write the final sidecar."""
        if self._closed:
            return
        self._closed = True
        try:
            self._write(DOCUMENT_TAIL.encode("ascii"))
            self._stream.flush()
            os.fsync(self._stream.fileno())
        finally:
            self._stream.close()
        _fsync_folder(self.path)
        ticks = np.frombuffer(self._ticks, dtype=np.int64) if self._ticks else np.empty(0, np.int64)
        times = (ticks - (ticks[0] if len(ticks) else 0)) / TICKS_PER_SECOND
        _sidecar.write_sidecar(self.path, _sidecar.build_sidecar(
            times=times, xml_sha256=self._digest.hexdigest(), xml_bytes=self._size,
            meta=self.meta, status="complete"))

    def __enter__(self) -> TakeWriter:
        return self

    def __exit__(self, *exc_info) -> None:
        # The frames written so far are valid data even when recording stopped on an error.
        self.close()


class _HashingStream:
    def __init__(self, stream: IO[bytes]):
        self.stream = stream
        self.digest = hashlib.sha256()
        self.size = 0

    def write(self, data: bytes) -> None:
        self.stream.write(data)
        self.digest.update(data)
        self.size += len(data)


def write_take(take: Take, path: str | os.PathLike) -> None:
    """Write a whole take and its sidecar; the XML appears whole or not at all (and replaces
    any file of that name)."""
    if len(take) == 0:
        raise ValueError("a take needs at least one frame")
    meta = dict(take.meta)
    ticks, single, states = _prepare(take.times, take.positions, take.states,
                                     _offset_ticks(meta), None)
    with atomic_output(path, "wb") as stream:
        out = _HashingStream(stream)
        out.write(DOCUMENT_HEAD.encode("ascii"))
        for data in _encode_all(ticks, single, states):
            out.write(data)
        out.write(DOCUMENT_TAIL.encode("ascii"))
    _sidecar.write_sidecar(path, _sidecar.build_sidecar(
        times=(ticks - ticks[0]) / TICKS_PER_SECOND, xml_sha256=out.digest.hexdigest(),
        xml_bytes=out.size, meta=meta, status="complete"))

"""Reading a long take in several processes, each parsing a run of whole frames.

Any doubt (an error, a split that does not fall between frames) sends the take back to the
one-process reader, which is the one that reports.
"""

from __future__ import annotations

import io
import os

import numpy as np

from ...errors import InputError
from ...skeleton import JOINT_COUNT
from .layout import CHUNK_FRAMES, _FRAME_START, _ROOT_END
from .prolog import _read_prolog
from .stream import _read_frames

# How far past a split point the next frame's start tag is looked for.
_SEARCH_BLOCK = 1 << 20
# Below this a take is read by one process: starting workers costs more than it saves.
PARALLEL_BYTES = 32 << 20


def _read_in_parallel(path: str, workers: int | None) -> list | None:
    """[(ticks, positions float32, states)] per run of frames, or None to read in one process."""
    size = os.path.getsize(path)
    if workers is None:
        workers = len(os.sched_getaffinity(0)) if size >= PARALLEL_BYTES else 1
    if workers < 2:
        return None
    prolog = _read_prolog(path)
    if not prolog.ascii_compatible or prolog.root_end is None or prolog.root_empty:
        return None
    splits = _frame_starts_near(path, [prolog.root_end + (size - prolog.root_end) * k // workers
                                       for k in range(1, workers)])
    if splits is None:
        return None
    bounds = [prolog.root_end, *splits, size]
    import multiprocessing   # only long takes pay for it

    try:
        with multiprocessing.get_context("fork").Pool(workers) as pool:
            parts = pool.starmap(_read_run, [(path, prolog.root_end, start, end, end == size)
                                             for start, end in zip(bounds, bounds[1:])])
    except (InputError, OSError):
        return None
    if any(part is None for part in parts):
        return None
    parts = [part for part in parts if len(part[0])]
    # Time order across the joins is the one check the runs cannot make on their own.
    if any(a[0][-1] > b[0][0] for a, b in zip(parts, parts[1:])):
        return None
    return parts


def _frame_starts_near(path: str, offsets: list[int]) -> list[int] | None:
    """The first frame start tag at or after each offset; None when one is not found close by."""
    starts = []
    with open(path, "rb") as stream:
        for offset in offsets:
            stream.seek(offset)
            block = stream.read(_SEARCH_BLOCK)
            found = block.find(_FRAME_START + b">")
            if found < 0 or (starts and offset + found <= starts[-1]):
                return None
            starts.append(offset + found)
    return starts


def _read_run(path: str, head_end: int, start: int, end: int, last: bool):
    """Worker: the frames in bytes [start, end) of a take, parsed as a document of their own
    (the take's own prolog and root tag in front, the root's end tag behind). None when that
    document is not a valid take; the caller then reads the whole file itself."""
    tail = b"" if last else _ROOT_END
    try:
        with _RunReader(path, head_end, start, end, tail) as source:
            chunks = list(_read_frames(source, path, CHUNK_FRAMES, lambda: path))
    except InputError:
        return None
    if not chunks:
        return np.empty(0, np.int64), np.empty((0, JOINT_COUNT, 3), np.float32), np.empty((0, JOINT_COUNT), np.uint8)
    return (np.concatenate([c[0] for c in chunks]),
            np.concatenate([c[1].astype(np.float32) for c in chunks]),
            np.concatenate([c[2] for c in chunks]))


class _RunReader(io.RawIOBase):
    """Bytes [0, head_end) and [start, end) of a file, then `tail`, as one stream."""

    def __init__(self, path: str, head_end: int, start: int, end: int, tail: bytes):
        super().__init__()
        self._stream = open(path, "rb")
        self._pieces = [(0, head_end), (start, end)]
        self._tail = tail

    def readable(self) -> bool:
        return True

    def readinto(self, buffer) -> int:
        while self._pieces:
            position, stop = self._pieces[0]
            if position >= stop:
                self._pieces.pop(0)
                continue
            self._stream.seek(position)
            data = self._stream.read(min(len(buffer), stop - position))
            if not data:
                raise InputError("the file got shorter while it was being read", self._stream.name)
            self._pieces[0] = (position + len(data), stop)
            buffer[:len(data)] = data
            return len(data)
        data, self._tail = self._tail[:len(buffer)], self._tail[len(buffer):]
        buffer[:len(data)] = data
        return len(data)

    def close(self) -> None:
        self._stream.close()
        super().close()

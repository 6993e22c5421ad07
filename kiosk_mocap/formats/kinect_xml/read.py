"""Reading a take: `iter_chunks` (chunk by chunk) and `read_take` (whole, with its sidecar).
"""

from __future__ import annotations

import os
from collections.abc import Iterator

import numpy as np

from ...errors import InputError
from ...skeleton import JOINT_COUNT, Take
from .. import sidecar as _sidecar
from ..timespan import TICKS_PER_SECOND
from .layout import CHUNK_FRAMES
from .parallel import _read_in_parallel
from .prolog import _read_prolog
from .stream import _read_frames

def _checked_path(path: str | os.PathLike) -> str:
    path = os.fspath(path)
    _read_prolog(path)
    return path


def iter_chunks(path: str | os.PathLike, chunk_frames: int = CHUNK_FRAMES,
                ) -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """The frames of a take in order, in chunks of up to `chunk_frames`.

    Yields (times (n,) float64 seconds from the take's first frame, positions (n, 20, 3)
    float64 metres, states (n, 20) uint8). A take with no frames yields nothing. InputError
    (with the file and line) for anything that is not a valid take.
    """
    path = _checked_path(path)
    first = None
    for ticks, positions, states in _read_frames(path, path, chunk_frames, lambda: path):
        if first is None:
            first = int(ticks[0])
        yield (ticks - first) / TICKS_PER_SECOND, positions, states


def read_take(path: str | os.PathLike, workers: int | None = None) -> Take:
    """The whole take, with the metadata from its sidecar when it has one.

    times count from the first frame; the first KeyTime is kept in meta["start_offset"]
    (seconds) so that writing the take again reproduces its KeyTimes. A long take is parsed by
    `workers` processes at once (default: one per core, for files over PARALLEL_BYTES), each
    taking a run of whole frames; any doubt (an error, a split that does not fall between
    frames) sends the take through the one-process reader, which is the one that reports.
    """
    path = _checked_path(path)
    record = _sidecar.read_sidecar(path)
    parts = _read_in_parallel(path, workers)
    if parts is None:
        parts = list(_read_frames(path, path, CHUNK_FRAMES, lambda: path))
    if not parts:
        raise InputError("the take has no frames", path,
                         hint="a take needs at least one SkeletonFrameHistory")
    ticks = np.concatenate([c[0] for c in parts])
    meta = _sidecar.take_meta(record) if record is not None else {}
    meta["start_offset"] = int(ticks[0]) / TICKS_PER_SECOND
    # Filled part by part (the parts hold float32, which loses nothing: coordinates are
    # System.Single), so the take is never in memory twice at float64.
    positions = np.empty((len(ticks), JOINT_COUNT, 3))
    states = np.empty((len(ticks), JOINT_COUNT), dtype=np.uint8)
    row = 0
    while parts:
        part_ticks, part_positions, part_states = parts.pop(0)
        positions[row:row + len(part_ticks)] = part_positions
        states[row:row + len(part_ticks)] = part_states
        row += len(part_ticks)
    return Take((ticks - ticks[0]) / TICKS_PER_SECOND, positions, states, meta)

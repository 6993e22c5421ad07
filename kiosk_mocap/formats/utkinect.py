"""Importing UTKinect-Action3D style skeleton text (Xia et al., 2012).

Each line is a frame: the frame index, then for each of the 20 Kinect joints in SDK order
``x y z`` in metres, camera space (61 numbers). The files carry no times: a frame index becomes
``(index - first index) / fps`` seconds, 30 fps unless told otherwise, so skipped indices leave
gaps in time.

- A line repeating the previous frame index is a second skeleton for the same frame; the first
  one is kept (the count dropped is in the meta). An index lower than the one before is an error.
- As in MSRC-12, a frame of all zeros has no skeleton (NotTracked, positions 0), a joint at
  exactly (0, 0, 0) is NotTracked, and leading frames with no skeleton are dropped.
"""

from __future__ import annotations

import math
import os

import numpy as np

from ..errors import InputError
from ..skeleton import JOINT_COUNT, Take, TrackingState
from .bvh import parse_number_rows, read_text, row_line_number

COLUMNS = 1 + 3 * JOINT_COUNT
DEFAULT_FPS = 30.0


def read_utkinect(path: str | os.PathLike, fps: float = DEFAULT_FPS) -> Take:
    """Read a UTKinect-style skeleton file as a take; bad lines are an InputError with the line."""
    text = read_text(path)
    rows = parse_number_rows(text, COLUMNS, path=path, what="line")
    return take_from_utkinect_rows(rows, fps, os.fspath(path), text)


def take_from_utkinect_rows(rows: np.ndarray, fps: float = DEFAULT_FPS, source: str | None = None,
                            text: str | None = None) -> Take:
    """A take from parsed rows (R, 61); `text` (the file's text) lets errors name a line."""
    rows = np.asarray(rows, dtype=np.float64)
    if rows.ndim != 2 or rows.shape[1] != COLUMNS:
        raise ValueError(f"UTKinect rows must be (R, {COLUMNS}), got {rows.shape}")
    if not (math.isfinite(fps) and fps > 0):
        raise InputError(f"the frame rate must be a positive number, not {fps}")

    def line_of(row: int) -> int | None:
        return row_line_number(text, row) if text is not None else None

    if len(rows) == 0:
        raise InputError("the file holds no frames", source)
    indices = rows[:, 0]
    not_whole = (indices != np.round(indices)) | (indices < 0)
    if not_whole.any():
        bad = int(np.argmax(not_whole))
        raise InputError(f"the frame index {indices[bad]:g} is not a whole number >= 0", source,
                         line_of(bad), hint="each line starts with its frame number")
    steps = np.diff(indices)
    if np.any(steps < 0):
        bad = 1 + int(np.argmax(steps < 0))
        raise InputError(f"frame {indices[bad]:.0f} comes after frame {indices[bad - 1]:.0f}",
                         source, line_of(bad), hint="frame indices must not decrease")
    unique = np.concatenate([[True], steps > 0])
    joints = rows[unique, 1:].reshape(-1, JOINT_COUNT, 3)
    indices = indices[unique]
    seen = np.any(joints != 0, axis=2)
    has_skeleton = seen.any(axis=1)
    if not has_skeleton.any():
        raise InputError("the file holds no skeleton: every frame is zeros", source)
    first = int(np.argmax(has_skeleton))
    kept_seen = seen[first:]
    positions = np.where(kept_seen[..., None], joints[first:], 0.0)
    states = np.where(kept_seen, TrackingState.TRACKED, TrackingState.NOT_TRACKED).astype(np.uint8)
    times = (indices[first:] - indices[first]) / fps
    meta = {
        "source": os.path.basename(source) if source else None,
        "importer": "utkinect",
        "fps": float(fps),
        "first_frame_index": int(indices[first]),
        "repeated_frames_dropped": int((~unique).sum()),
        "leading_empty_frames_dropped": first,
        "empty_frames": int((~has_skeleton[first:]).sum()),
    }
    return Take(times, positions, states, meta)

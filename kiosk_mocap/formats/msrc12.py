"""Importing MSRC-12 Kinect Gesture Dataset skeletons (Fothergill et al., CHI 2012).

Each line of the CSV is a frame: 81 space-separated numbers, the time in microseconds, then for
each of the 20 Kinect joints in SDK order ``x y z w`` in metres, camera space (``w`` is always 1
and ignored).

- A row of all zeros (after the time) is a frame with no skeleton: its joints are NotTracked with
  positions 0. The recordings start with such rows, before the person is found; those leading
  rows are dropped, so the take starts at the first skeleton.
- Within a skeleton, a joint at exactly (0, 0, 0) is NotTracked: the sensor cannot see a point at
  its own lens. Every other joint is Tracked (the CSV does not keep the SDK's Inferred state).
- Times are seconds from the first kept frame and must increase.
"""

from __future__ import annotations

import os

import numpy as np

from ..errors import InputError
from ..skeleton import JOINT_COUNT, Take, TrackingState
from .bvh import parse_number_rows, read_text, row_line_number

COLUMNS = 1 + 4 * JOINT_COUNT


def read_msrc12(path: str | os.PathLike) -> Take:
    """Read an MSRC-12 skeleton CSV as a take; malformed rows are an InputError with the line."""
    text = read_text(path)
    rows = parse_number_rows(text, COLUMNS, path=path, what="row")
    return take_from_msrc12_rows(rows, os.fspath(path), text)


def take_from_msrc12_rows(rows: np.ndarray, source: str | None = None,
                          text: str | None = None) -> Take:
    """A take from parsed MSRC-12 rows (R, 81); `text` (the file's text) lets errors name a line."""
    rows = np.asarray(rows, dtype=np.float64)
    if rows.ndim != 2 or rows.shape[1] != COLUMNS:
        raise ValueError(f"MSRC-12 rows must be (R, {COLUMNS}), got {rows.shape}")
    joints = rows[:, 1:].reshape(len(rows), JOINT_COUNT, 4)[:, :, :3]
    seen = np.any(joints != 0, axis=2)
    has_skeleton = seen.any(axis=1)
    if not has_skeleton.any():
        raise InputError("the file holds no skeleton: every row is zeros", source,
                         hint="the person was never tracked in this recording")
    first = int(np.argmax(has_skeleton))
    micros = rows[first:, 0]
    steps = np.diff(micros)
    if np.any(steps <= 0):
        bad = first + 1 + int(np.argmax(steps <= 0))
        line = row_line_number(text, bad) if text is not None else None
        raise InputError(f"the time {micros[bad - first]:.0f} us does not come after the previous "
                         f"row's {micros[bad - first - 1]:.0f} us", source, line,
                         hint="MSRC-12 times (first column, microseconds) must increase")
    kept_seen = seen[first:]
    positions = np.where(kept_seen[..., None], joints[first:], 0.0)
    states = np.where(kept_seen, TrackingState.TRACKED, TrackingState.NOT_TRACKED).astype(np.uint8)
    times = (micros - micros[0]) * 1e-6
    meta = {
        "source": os.path.basename(source) if source else None,
        "importer": "msrc12",
        "leading_empty_frames_dropped": first,
        "empty_frames": int((~has_skeleton[first:]).sum()),
        "fps": float(1e6 / np.median(steps)) if len(steps) else None,
    }
    return Take(times, positions, states, meta)

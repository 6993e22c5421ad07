"""MSR Action3D-style skeleton text (Li, Zhang and Liu, 2010): 20 joints a frame, one joint a
line, either screen coordinates of the depth image (x and y in pixels, the depth) or world
coordinates (x, y, z in metres), each optionally followed by a confidence.

    [FRAMES 20]                 an optional first line: frame count and joint count
    x y z [c]                   20 lines per frame, joints in Kinect SDK order

Which coordinates a file holds is judged from the numbers: world coordinates of a person in
front of a Kinect stay within a few metres (|x|, |y| < 4, 0 < z < 10), screen coordinates are
pixels (up to 320 x 240, the dataset's depth images, or 640 x 480) with the depth in
millimetres (or metres). Screen coordinates are unprojected with the Kinect v1 SDK's nominal
depth intrinsics (285.63 px at 320 x 240, principal point at the centre; twice that at 640 x
480): X = (cx - u) Z / f, Y = (cy - v) Z / f, camera space with +X the sensor's left. A joint
at all zeros, or with a confidence of 0, is NotTracked. The files carry no times: 15 frames a
second (the dataset's rate) unless told otherwise.
"""

from __future__ import annotations

import math
import os

import numpy as np

from ..errors import InputError
from ..skeleton import JOINT_COUNT, Take, TrackingState
from .atomic import atomic_output
from .bvh import read_text

DEFAULT_FPS = 15.0
NOMINAL_FOCAL_320 = 285.63
WORLD_LIMIT_M = 4.0


def _rows(text: str, source: str | None) -> tuple[np.ndarray, int]:
    lines = [(n, line.split()) for n, line in enumerate(text.splitlines(), 1) if line.strip()]
    if not lines:
        raise InputError("the file is empty", source)
    header = None
    if len(lines[0][1]) == 2:
        header, lines = lines[0], lines[1:]
    widths = {len(w) for _, w in lines}
    if not widths <= {3, 4} or len(widths) != 1:
        bad = next((n, w) for n, w in lines if len(w) not in (3, 4) or len(w) != len(lines[0][1]))
        raise InputError(f"a joint line has {len(bad[1])} values; every line must have x y z, or "
                         f"x y z and a confidence", source, bad[0])
    try:
        rows = np.array([w for _, w in lines], dtype=np.float64)
    except ValueError:
        for n, w in lines:
            try:
                [float(v) for v in w]
            except ValueError:
                raise InputError(f"not numbers: {' '.join(w)[:60]}", source, n) from None
        raise
    if not np.isfinite(rows).all():
        n = lines[int(np.argmax(~np.isfinite(rows).all(axis=1)))][0]
        raise InputError("a value is not finite", source, n)
    if len(rows) % JOINT_COUNT:
        raise InputError(f"{len(rows)} joint lines is not a whole number of 20-joint frames", source,
                         hint="the file may be truncated")
    frames = len(rows) // JOINT_COUNT
    if header is not None:
        try:
            announced, joints = (int(float(v)) for v in header[1])
        except ValueError:
            raise InputError("the first line is not a frame count and a joint count", source, header[0]) from None
        if joints != JOINT_COUNT or announced != frames:
            raise InputError(f"the first line announces {announced} frames of {joints} joints; the "
                             f"file holds {frames} frames of 20", source, header[0])
    return rows.reshape(frames, JOINT_COUNT, -1), frames


def coordinates_of(xyz: np.ndarray, seen: np.ndarray) -> str:
    """"world" or "screen", judged from the joints that are there."""
    values = xyz[seen]
    if values.size == 0:
        return "world"
    world = (np.abs(values[:, :2]).max() < WORLD_LIMIT_M and values[:, 2].min() > 0
             and values[:, 2].max() < 10)
    return "world" if world else "screen"


def unproject(uvd: np.ndarray) -> np.ndarray:
    """Screen (u, v, depth) -> camera-space metres with the SDK's nominal intrinsics; the image
    size and the depth's unit are judged from the values."""
    large = uvd[..., 0].max() > 320 or uvd[..., 1].max() > 240
    f = NOMINAL_FOCAL_320 * (2 if large else 1)
    cx, cy = (320.0, 240.0) if large else (160.0, 120.0)
    z = uvd[..., 2] / (1000.0 if uvd[..., 2].max() > 20 else 1.0)
    return np.stack([(cx - uvd[..., 0]) * z / f, (cy - uvd[..., 1]) * z / f, z], axis=-1)


def read_msr_action3d(path: str | os.PathLike, fps: float = DEFAULT_FPS, coordinates: str = "auto") -> Take:
    """Read MSR Action3D-style skeleton text as a take (coordinates "auto", "world", "screen")."""
    source = os.fspath(path)
    if not (math.isfinite(fps) and fps > 0):
        raise InputError(f"the frame rate must be a positive number, not {fps}")
    rows, frames = _rows(read_text(path), source)
    xyz = rows[..., :3]
    seen = np.any(xyz != 0, axis=2)
    if rows.shape[2] == 4:
        seen &= rows[..., 3] != 0
    if not seen.any():
        raise InputError("the file holds no skeleton: every joint is zeros", source)
    kind = coordinates_of(xyz, seen) if coordinates == "auto" else coordinates
    positions = unproject(xyz) if kind == "screen" else xyz.copy()
    positions[~seen] = 0.0
    states = np.where(seen, TrackingState.TRACKED, TrackingState.NOT_TRACKED).astype(np.uint8)
    has_skeleton = seen.any(axis=1)
    first = int(np.argmax(has_skeleton))
    meta = {"source": os.path.basename(source), "importer": "msr-action3d", "fps": float(fps),
            "coordinates": kind, "coordinates_detected": coordinates == "auto",
            "leading_empty_frames_dropped": first, "empty_frames": int((~has_skeleton[first:]).sum())}
    return Take(np.arange(frames - first) / fps, positions[first:], states[first:], meta)


def write_msr_action3d(take: Take, path: str | os.PathLike, coordinates: str = "world") -> None:
    """Write a take as MSR Action3D-style text: world metres, or screen pixels of a 320 x 240
    depth image with the depth in millimetres; a confidence column (1 seen, 0 NotTracked)."""
    p = take.positions
    if coordinates == "screen":
        z = np.where(p[..., 2] > 0, p[..., 2], 1.0)
        p = np.stack([160.0 - p[..., 0] * NOMINAL_FOCAL_320 / z, 120.0 - p[..., 1] * NOMINAL_FOCAL_320 / z,
                      p[..., 2] * 1000.0], axis=-1)
    seen = take.states != TrackingState.NOT_TRACKED
    with atomic_output(path, "w") as stream:
        stream.write(f"{len(take)} {JOINT_COUNT}\n")
        for f in range(len(take)):
            for j in range(JOINT_COUNT):
                x, y, z = (repr(float(v)) if seen[f, j] else "0" for v in p[f, j])
                stream.write(f"{x} {y} {z} {int(seen[f, j])}\n")

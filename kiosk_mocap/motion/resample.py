"""Resampling a take to another frame rate without changing its bones.

The take is fixed to one skeleton (median bone lengths, motion/rest_pose.py), solved to a root
path and joint rotations (motion/skeletal.py), and evaluated at the new instants:

- slerp: the root by a straight line and every joint rotation by slerp between the two source
  frames around each new instant;
- spline: the root by a cubic Hermite and every rotation by a cubic Hermite rotation curve
  (motion/hermite.py), both with velocities from central differences at the source frames
  (Catmull-Rom), so the motion has no kink at the source frames.

Positions are rebuilt by forward kinematics, so every bone keeps one length in every frame.
The output starts at the take's first frame and runs at exactly `fps` while it lasts.

States: a new frame that falls on a source frame (within a microsecond) keeps that frame's
states; one between two source frames was estimated, not seen: a joint is Inferred there, or
NotTracked if it was NotTracked in either source frame. NotTracked joints are filled from their
neighbours in time (linearly, held at the ends) before solving, as the BVH converter does.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..skeleton import Take, TrackingState
from .hermite import hermite_points, hermite_rotations, sample_angular_velocities, sample_velocities
from .rest_pose import NotEnoughData, RestSkeleton, check_take, estimate_rest_skeleton, fill_untracked
from .rotations import slerp
from .skeletal import Motion, level, rebuild, solve_motion, unlevel
from .space import camera_to_character_rotation
from .timing import measured_frame_rate

METHODS = ("slerp", "spline")
DEFAULT_METHOD = "spline"
MAX_FPS = 1000.0
COINCIDE_S = 1e-6
CHUNK_FRAMES = 8192


@dataclass
class ResampleReport:
    frames_in: int
    frames_out: int
    fps_in: float
    fps: float
    method: str
    rest: RestSkeleton
    fit_error_mm: np.ndarray   # (frames_in, 20): fixed skeleton vs the take's Tracked joints, NaN elsewhere

    def fit_summary(self) -> dict:
        e = self.fit_error_mm[np.isfinite(self.fit_error_mm)]
        if e.size == 0:
            return {"samples": 0}
        return {"samples": int(e.size), "mean_mm": float(e.mean()),
                "p95_mm": float(np.percentile(e, 95)), "max_mm": float(e.max())}


def prepare_skeletal(take: Take, source: str | None = None,
                     symmetric: bool = True) -> tuple[np.ndarray, RestSkeleton, np.ndarray]:
    """Checks a take can be fixed to a skeleton; returns (positions with NotTracked joints
    filled, a copy), its rest skeleton, and the levelling rotation."""
    check_take(take, source)
    positions = take.positions.copy()
    fill_untracked(take.times, positions, take.states)
    try:
        rest = estimate_rest_skeleton(positions, take.states, symmetric=symmetric)
    except NotEnoughData as exc:
        raise InputError(str(exc), path=source) from exc
    return positions, rest, camera_to_character_rotation(take.gravity())


def resample_grid(times: np.ndarray, fps: float) -> np.ndarray:
    """Instants at exactly `fps` from the first frame to the last (within 1% of a frame)."""
    count = int(np.floor((times[-1] - times[0]) * fps + 0.01)) + 1
    return times[0] + np.arange(count) / fps


def interpolate_motion(times: np.ndarray, motion: Motion, instants: np.ndarray,
                       method: str, velocities: tuple[np.ndarray, np.ndarray] | None = None
                       ) -> tuple[np.ndarray, np.ndarray]:
    """Root (M, 3) and local rotations (M, 24, 4) at `instants` (inside the span of `times`)."""
    n = len(times)
    if n == 1:
        return (np.repeat(motion.root, len(instants), axis=0),
                np.repeat(motion.quats, len(instants), axis=0))
    before = np.clip(np.searchsorted(times, instants, side="right") - 1, 0, n - 2)
    after = before + 1
    span = times[after] - times[before]
    fraction = np.clip((instants - times[before]) / np.where(span > 0, span, 1.0), 0.0, 1.0)
    if method == "slerp":
        root = motion.root[before] + fraction[:, None] * (motion.root[after] - motion.root[before])
        quats = slerp(motion.quats[before], motion.quats[after], fraction[:, None])
        return root, quats
    if method != "spline":
        raise ValueError(f"unknown method {method!r}")
    v, w = velocities if velocities is not None else (
        sample_velocities(times, motion.root), sample_angular_velocities(times, motion.quats))
    root = hermite_points(motion.root[before], v[before], motion.root[after], v[after], fraction, span)
    quats = hermite_rotations(motion.quats[before], w[before], motion.quats[after], w[after],
                              fraction[:, None], span[:, None])
    return root, quats


def resample_take(take: Take, fps: float, method: str = DEFAULT_METHOD,
                  source: str | None = None) -> tuple[Take, ResampleReport]:
    """The take at `fps` frames a second (see the module notes); the input is not changed."""
    if method not in METHODS:
        raise InputError(f"unknown resampling method {method!r}", hint=f"choose one of {', '.join(METHODS)}")
    if not (np.isfinite(fps) and 0 < fps <= MAX_FPS):
        raise InputError(f"frame rate {fps} is out of range", hint=f"use --fps between 1 and {MAX_FPS:g}")
    positions, rest, rotation = prepare_skeletal(take, source)
    times = take.times
    if len(times) > 1 and not np.all(np.diff(times) > 0):
        # Frames with the same time stamp: the first of each stands for the instant.
        _, keep = np.unique(times, return_index=True)
    else:
        keep = np.arange(len(times))
    times, positions, states = times[keep], positions[keep], take.states[keep]
    levelled = level(positions, rotation)
    motion = solve_motion(times, levelled, rest)
    fit = rebuild(motion.root, motion.quats, rest)
    fit_error = np.linalg.norm(fit - levelled, axis=-1) * 1000.0
    fit_error = np.where(states == TrackingState.TRACKED, fit_error, np.nan)

    grid = resample_grid(times, fps)
    velocities = None
    if method == "spline" and len(times) > 1:
        velocities = (sample_velocities(times, motion.root), sample_angular_velocities(times, motion.quats))
    out_positions = np.empty((len(grid), 20, 3))
    for start in range(0, len(grid), CHUNK_FRAMES):
        instants = grid[start:start + CHUNK_FRAMES]
        root, quats = interpolate_motion(times, motion, instants, method, velocities)
        out_positions[start:start + len(instants)] = unlevel(rebuild(root, quats, rest), rotation)
    out_states = resampled_states(times, states, grid)

    meta = {k: v for k, v in take.meta.items() if k not in ("dropped_frames", "fps")}
    fps_in = measured_frame_rate(times) if len(times) > 1 else None
    meta["fps"] = float(fps)
    meta["resampled"] = {"method": method, "fps": float(fps), "measured_fps_in": fps_in,
                         "frames_in": int(len(take)), "frames_out": int(len(grid)),
                         "bone_lengths_m": [float(v) for v in rest.lengths]}
    report = ResampleReport(frames_in=len(take), frames_out=len(grid), fps_in=fps_in or 0.0,
                            fps=float(fps), method=method, rest=rest, fit_error_mm=fit_error)
    return Take(grid - grid[0], out_positions, out_states, meta), report


def resampled_states(times: np.ndarray, states: np.ndarray, instants: np.ndarray) -> np.ndarray:
    """States at `instants` (see the module notes)."""
    n = len(times)
    before = np.clip(np.searchsorted(times, instants, side="right") - 1, 0, n - 1)
    after = np.minimum(before + 1, n - 1)
    on_before = np.abs(instants - times[before]) <= COINCIDE_S
    on_after = np.abs(times[after] - instants) <= COINCIDE_S
    between = np.where(np.minimum(states[before], states[after]) == TrackingState.NOT_TRACKED,
                       TrackingState.NOT_TRACKED, TrackingState.INFERRED).astype(np.uint8)
    out = np.where(on_before[:, None], states[before], np.where(on_after[:, None], states[after], between))
    return out.astype(np.uint8)

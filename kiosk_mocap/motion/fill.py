"""Filling gaps: runs of frames where a joint was not seen, bridged from the frames around them.

A gap of a joint is a run of frames where it was NotTracked (and, with include_inferred, also
Inferred: then only Tracked frames count as data). A gap lasts from its first missing frame to
the first frame where the joint is seen again (at 30 Hz, 9 missing frames are 0.3 s). Gaps up
to `max_gap` seconds with data on both sides are filled and their samples become Inferred;
longer gaps, and gaps at the start or end of the take (there is nothing on one side to bridge
from), stay as they were. NotTracked positions are never read.

Methods (per joint and axis, from the data samples on both sides of each gap):

- nearest: the nearer of the two samples around the gap (the earlier on a tie);
- linear: the straight line between them;
- spline: a cubic Hermite from one to the other, its end velocities the least-squares slopes of
  the last SPLINE_SAMPLES samples before the gap and the first SPLINE_SAMPLES after it (only
  samples of the same unbroken run of data). Kinect positions are noisy, so a spline forced
  through every sample (scipy's CubicSpline) swings wider than this one: measured on 0.3 s
  blanks of MSRC-12 takes it was worse than the straight line;
- pchip: scipy's monotone piecewise cubic (PchipInterpolator) through all data samples; it never
  overshoots the samples around a gap.

Everything but pchip is numpy over all gaps of all joints at once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..skeleton import JOINT_COUNT, TrackingState
from .hermite import hermite_points

METHODS = ("nearest", "linear", "spline", "pchip")
DEFAULT_METHOD = "spline"
DEFAULT_MAX_GAP = 0.5      # seconds
SPLINE_SAMPLES = 4         # samples each side that set a spline gap's end velocities


@dataclass
class Gaps:
    """Every gap of every joint; arrays of one entry per gap, frames inclusive."""

    joint: np.ndarray      # (G,)
    first: np.ndarray      # first missing frame
    last: np.ndarray       # last missing frame
    duration: np.ndarray   # seconds (for a gap at the end: up to its last frame)
    interior: np.ndarray   # seen before and after

    def __len__(self) -> int:
        return len(self.joint)

    @property
    def frames(self) -> np.ndarray:
        return self.last - self.first + 1


@dataclass
class FillResult:
    positions: np.ndarray    # (N, 20, 3), a new array
    states: np.ndarray       # (N, 20), a new array: filled samples are Inferred
    method: str
    max_gap: float
    include_inferred: bool
    gaps: Gaps               # all gaps found
    filled: np.ndarray       # (G,) bool: which were filled

    @property
    def filled_samples(self) -> int:
        return int(self.gaps.frames[self.filled].sum())

    @property
    def too_long(self) -> int:
        return int((self.gaps.interior & ~self.filled).sum())

    @property
    def at_ends(self) -> int:
        return int((~self.gaps.interior).sum())

    def summary(self) -> dict:
        """What the sidecar records about this fill."""
        per_joint = np.bincount(self.gaps.joint[self.filled],
                                weights=self.gaps.frames[self.filled], minlength=JOINT_COUNT)
        return {"method": self.method, "max_gap_s": self.max_gap,
                "include_inferred": self.include_inferred,
                "gaps_filled": int(self.filled.sum()), "samples_filled": self.filled_samples,
                "gaps_too_long": self.too_long, "gaps_at_ends": self.at_ends,
                "samples_filled_per_joint": [int(v) for v in per_joint]}


def data_mask(states: np.ndarray, include_inferred: bool = False) -> np.ndarray:
    """(N, 20) which samples are data: seen at all, or (include_inferred) Tracked."""
    if include_inferred:
        return states == TrackingState.TRACKED
    return states != TrackingState.NOT_TRACKED


def find_gaps(times: np.ndarray, states: np.ndarray, include_inferred: bool = False) -> Gaps:
    """All runs of non-data samples, joint by joint (joint-major order, then by frame)."""
    times = np.asarray(times, dtype=np.float64)
    n = len(times)
    missing = ~data_mask(states, include_inferred)          # (N, 20)
    padded = np.zeros((JOINT_COUNT, n + 2), dtype=np.int8)
    padded[:, 1:-1] = missing.T
    edges = np.diff(padded, axis=1)
    joint, first = np.nonzero(edges == 1)
    _, stop = np.nonzero(edges == -1)                       # one past the last missing frame
    last = stop - 1
    interior = (first > 0) & (stop < n)
    # Seen again at `stop`; a gap at the end is measured to its last frame.
    end_time = np.where(stop < n, times[np.minimum(stop, n - 1)], times[np.maximum(last, 0)])
    duration = end_time - times[first] if n else np.zeros(0)
    return Gaps(joint=joint, first=first, last=last, duration=duration, interior=interior)


def _gap_frames(gaps: Gaps, chosen: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For the chosen gaps: every missing frame and the index of its gap."""
    ids = np.flatnonzero(chosen)
    counts = gaps.frames[ids]
    gap_of = np.repeat(ids, counts)
    start = np.repeat(np.cumsum(counts) - counts, counts)
    frames = gaps.first[gap_of] + (np.arange(counts.sum()) - start)
    return frames, gap_of


def _edge_slopes(times, positions, joint, edge, run_limit, direction) -> np.ndarray:
    """Least-squares slope (G, 3) of up to SPLINE_SAMPLES samples of `joint` going from `edge`
    away from the gap (direction -1: backwards), not past `run_limit` (the run's other end)."""
    k = np.arange(SPLINE_SAMPLES)
    idx = edge[:, None] + direction * k[None, :]                         # (G, K)
    valid = (direction * (run_limit[:, None] - idx) >= 0)
    idx = np.clip(idx, 0, len(times) - 1)
    x = times[idx]
    y = positions[idx, joint[:, None]]                                   # (G, K, 3)
    w = valid.astype(np.float64)
    count = w.sum(axis=1, keepdims=True)
    x_mean = (w * x).sum(axis=1, keepdims=True) / count
    dx = (x - x_mean) * w
    y_mean = (w[..., None] * y).sum(axis=1, keepdims=True) / count[..., None]
    sxx = (dx * dx).sum(axis=1)
    sxy = (dx[..., None] * (y - y_mean)).sum(axis=1)
    slope = sxy / np.where(sxx > 0, sxx, 1.0)[:, None]
    return np.where((sxx > 0)[:, None], slope, np.nan)


def fill_gaps(times: np.ndarray, positions: np.ndarray, states: np.ndarray,
              method: str = DEFAULT_METHOD, max_gap: float = DEFAULT_MAX_GAP,
              include_inferred: bool = False) -> FillResult:
    """Fill the gaps up to `max_gap` seconds (see the module notes); inputs are not changed."""
    if method not in METHODS:
        raise ValueError(f"unknown fill method {method!r}; choose one of {', '.join(METHODS)}")
    if not (max_gap >= 0):
        raise ValueError(f"max_gap must be >= 0 seconds, got {max_gap!r}")
    times = np.asarray(times, dtype=np.float64)
    out = np.array(positions, dtype=np.float64, copy=True)
    new_states = np.array(states, dtype=np.uint8, copy=True)
    gaps = find_gaps(times, states, include_inferred)
    # A hair of slack so a gap of exactly max_gap (as frame times round) counts as within it.
    chosen = gaps.interior & (gaps.duration <= max_gap + 1e-9)
    result = FillResult(out, new_states, method, float(max_gap), include_inferred, gaps, chosen)
    if not chosen.any():
        return result

    frames, gap_of = _gap_frames(gaps, chosen)
    joint = gaps.joint[gap_of]
    before, after = gaps.first[gap_of] - 1, gaps.last[gap_of] + 1
    t, t0, t1 = times[frames], times[before], times[after]
    p0, p1 = out[before, joint], out[after, joint]
    span = t1 - t0
    s = np.clip((t - t0) / np.where(span > 0, span, 1.0), 0.0, 1.0)

    if method == "nearest":
        values = np.where((t - t0 <= t1 - t)[:, None], p0, p1)
    elif method == "linear":
        values = p0 + s[:, None] * (p1 - p0)
    elif method == "spline":
        ids = np.flatnonzero(chosen)
        g_joint, g_before, g_after = gaps.joint[ids], gaps.first[ids] - 1, gaps.last[ids] + 1
        # Each side's run of data ends at the neighbouring gap of the same joint (or the take).
        run_start, run_end = _run_limits(gaps, ids, len(times))
        chord = (out[g_after, g_joint] - out[g_before, g_joint]) / np.maximum(
            times[g_after] - times[g_before], 1e-12)[:, None]
        v0 = _edge_slopes(times, out, g_joint, g_before, run_start, -1)
        v1 = _edge_slopes(times, out, g_joint, g_after, run_end, +1)
        v0 = np.where(np.isnan(v0), chord, v0)       # one lone sample: lean on the chord
        v1 = np.where(np.isnan(v1), chord, v1)
        where = np.searchsorted(ids, gap_of)
        values = hermite_points(p0, v0[where], p1, v1[where], s, span)
    else:  # pchip
        from scipy.interpolate import PchipInterpolator   # lazily: it is heavy to import

        values = np.empty((len(frames), 3))
        data = data_mask(states, include_inferred)
        for j in np.unique(joint):
            rows = np.flatnonzero(joint == j)
            seen = np.flatnonzero(data[:, j])
            # Equal frame times cannot both be knots: keep the first of each.
            knot_times, keep = np.unique(times[seen], return_index=True)
            curve = PchipInterpolator(knot_times, out[seen[keep], j], axis=0)
            values[rows] = curve(t[rows])

    out[frames, joint] = values
    new_states[frames, joint] = TrackingState.INFERRED
    return result


def _run_limits(gaps: Gaps, ids: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """For the gaps `ids`: the first frame of the data run before each and the last frame of
    the run after it (gaps are ordered joint by joint, then by frame)."""
    same_prev = np.zeros(len(ids), dtype=bool)
    same_next = np.zeros(len(ids), dtype=bool)
    prev_ok = ids > 0
    same_prev[prev_ok] = gaps.joint[ids[prev_ok] - 1] == gaps.joint[ids[prev_ok]]
    next_ok = ids < len(gaps) - 1
    same_next[next_ok] = gaps.joint[ids[next_ok] + 1] == gaps.joint[ids[next_ok]]
    run_start = np.where(same_prev, gaps.last[np.maximum(ids - 1, 0)] + 1, 0)
    run_end = np.where(same_next, gaps.first[np.minimum(ids + 1, len(gaps) - 1)] - 1, n - 1)
    return run_start, run_end


def blank_and_fill_errors(times: np.ndarray, positions: np.ndarray, states: np.ndarray,
                          methods=METHODS, blank_s: float = 0.3, blanks: int = 200,
                          seed: int = 0, margin: int = 2 * SPLINE_SAMPLES) -> dict[str, np.ndarray]:
    """The accuracy experiment: blank `blank_s` of one joint where it and `margin` frames either
    side were Tracked, fill it with each method, and measure the mean distance (metres) from what
    was there. Returns per method the error of each blank (same blanks for every method)."""
    rng = np.random.default_rng(seed)
    times = np.asarray(times, dtype=np.float64)
    dt = float(np.median(np.diff(times)))
    width = max(1, int(round(blank_s / dt)))
    tracked = states == TrackingState.TRACKED
    # Windows [start - margin, start + width + margin) entirely Tracked, per joint.
    span = width + 2 * margin
    cumulative = np.concatenate([np.zeros((1, JOINT_COUNT)), np.cumsum(tracked, axis=0)])
    ok = (cumulative[span:] - cumulative[:-span]) == span      # window starting at i - margin
    candidates = np.argwhere(ok)                                 # (k, 2): window start, joint
    errors: dict[str, list[float]] = {m: [] for m in methods}
    if len(candidates) == 0:
        return {m: np.zeros(0) for m in methods}
    picks = candidates[rng.choice(len(candidates), size=min(blanks, len(candidates)), replace=False)]
    for window_start, joint in picks:
        start = window_start + margin
        blanked = states.copy()
        blanked[start:start + width, joint] = TrackingState.NOT_TRACKED
        garbage = positions.copy()
        garbage[start:start + width, joint] = 0.0      # what a NotTracked joint holds
        truth = positions[start:start + width, joint]
        for m in methods:
            filled = fill_gaps(times, garbage, blanked, m, max_gap=np.inf)
            e = np.linalg.norm(filled.positions[start:start + width, joint] - truth, axis=-1)
            errors[m].append(float(e.mean()))
    return {m: np.array(v) for m, v in errors.items()}

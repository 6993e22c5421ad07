"""Measuring the tracker on the synthetic performer against the ground truth.

Each case renders a motion with `body.stage` (a distance, heading, body, noise on or off),
the empty room first for `lead_in` frames (the segmentation learns its background), then
the performance; the tracker runs on every frame and each frame is scored against the true
joints. A frame is scored when the performer's HipCenter is within `score_range` metres of
the sensor (the issue's targets speak of a person 1.5-3.5 m away; walks pass through other
distances on the way) and a joint only when its truth is inside the image and the sensor's
range. A joint that is NotTracked counts as not within 10 cm.

Figures per joint: share of scored frames within 10 cm (`within`), mean error over the frames
with an estimate (`mean_error_m`), and of the frames it was reported Tracked the share
within 10 cm (`tracked_precision`), and of the joints within 10 cm the share reported Tracked;
the torso's (HipCenter, Spine, ShoulderCenter) share within 10 cm per 0.2 m of the
performer's distance; the time per frame of the whole tracker and of the
segmentation alone, measured in the same process. The same shares within 10 cm come out
apart for the frames where the top of the image cuts the performer off (`cut_at_top`: their
pixels reach its first row; a tall person near a level sensor loses their head) and the
others (`not_cut_at_top`): the forest labels a body cut off at the top far worse than a
whole one.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..body.motion import Motion
from ..body.noise import sense
from ..body.scene import render_people
from ..body.stage import StageOptions, build_sequence
from ..skeleton import JOINT_COUNT, JOINT_INDEX, JOINT_NAMES, TrackingState
from .model import TrackerModel
from .segmentation import Segmenter
from .tracker import FRAME_S, Tracker

HIT_M = 0.10
TORSO_JOINTS = np.array([JOINT_INDEX[n] for n in ("HipCenter", "Spine", "ShoulderCenter")])
DISTANCE_STEP_M = 0.2
DISTANCE_BINS = np.round(np.arange(0.4, 4.6, DISTANCE_STEP_M), 1)


@dataclass
class Case:
    distance: float = 2.5
    yaw_deg: float = 0.0
    body: int | str = "average"
    noise: bool = True
    seed: int = 0
    sensor_height: float = 0.8      # m above the floor, level unless tilted
    tilt_deg: float = 0.0


@dataclass
class Tally:
    """Sums over scored (frame, joint) pairs."""
    scored: np.ndarray = field(default_factory=lambda: np.zeros(JOINT_COUNT, np.int64))
    within: np.ndarray = field(default_factory=lambda: np.zeros(JOINT_COUNT, np.int64))
    within_smoothed: np.ndarray = field(default_factory=lambda: np.zeros(JOINT_COUNT, np.int64))
    estimated: np.ndarray = field(default_factory=lambda: np.zeros(JOINT_COUNT, np.int64))
    error_sum: np.ndarray = field(default_factory=lambda: np.zeros(JOINT_COUNT))
    tracked: np.ndarray = field(default_factory=lambda: np.zeros(JOINT_COUNT, np.int64))
    tracked_within: np.ndarray = field(default_factory=lambda: np.zeros(JOINT_COUNT, np.int64))
    frames: int = 0
    # the same for the frames where the top of the image cuts the performer off only
    cut_frames: int = 0
    cut_scored: np.ndarray = field(default_factory=lambda: np.zeros(JOINT_COUNT, np.int64))
    cut_within: np.ndarray = field(default_factory=lambda: np.zeros(JOINT_COUNT, np.int64))
    # per 0.2 m of the performer's distance (HipCenter's depth; bin k from DISTANCE_BINS[k]):
    # scored torso joints and those within 10 cm
    torso_scored: np.ndarray = field(default_factory=lambda: np.zeros(len(DISTANCE_BINS), np.int64))
    torso_within: np.ndarray = field(default_factory=lambda: np.zeros(len(DISTANCE_BINS), np.int64))
    track_s: list = field(default_factory=list)
    segment_s: list = field(default_factory=list)

    def add(self, truth, positions, smoothed, states, in_view, cut_at_top=False) -> None:
        err = np.linalg.norm(positions - truth, axis=1)
        k = int(np.clip(np.searchsorted(DISTANCE_BINS, truth[JOINT_INDEX["HipCenter"], 2],
                                        side="right") - 1, 0, len(DISTANCE_BINS) - 1))
        err_s = np.linalg.norm(smoothed - truth, axis=1)
        has = states != TrackingState.NOT_TRACKED
        hit = has & (err <= HIT_M)
        self.frames += 1
        self.scored += in_view
        self.within += in_view & hit
        self.within_smoothed += in_view & has & (err_s <= HIT_M)
        est = in_view & has
        self.estimated += est
        self.error_sum += np.where(est, err, 0.0)
        tr = in_view & (states == TrackingState.TRACKED)
        self.tracked += tr
        self.tracked_within += tr & hit
        torso = in_view[TORSO_JOINTS]
        self.torso_scored[k] += torso.sum()
        self.torso_within[k] += (torso & hit[TORSO_JOINTS]).sum()
        if cut_at_top:
            self.cut_frames += 1
            self.cut_scored += in_view
            self.cut_within += in_view & hit

    def merge(self, other: "Tally") -> None:
        for name in ("scored", "within", "within_smoothed", "estimated", "error_sum",
                     "tracked", "tracked_within", "cut_frames", "cut_scored", "cut_within",
                     "torso_scored", "torso_within"):
            setattr(self, name, getattr(self, name) + getattr(other, name))
        self.frames += other.frames
        self.track_s += other.track_s
        self.segment_s += other.segment_s

    def report(self) -> dict:
        def share(a, b):
            return np.where(b > 0, a / np.maximum(b, 1), np.nan)
        core = [JOINT_INDEX[n] for n in ("Head", "ShoulderCenter", "Spine", "HipCenter")]
        per = {}
        w, ws = share(self.within, self.scored), share(self.within_smoothed, self.scored)
        me = share(self.error_sum, self.estimated)
        tp = share(self.tracked_within, self.tracked)
        for j, n in enumerate(JOINT_NAMES):
            per[n] = {"within_10cm": _f(w[j]), "within_10cm_smoothed": _f(ws[j]),
                      "mean_error_m": _f(me[j]), "given": _f(share(self.estimated[j], self.scored[j])),
                      "tracked_share": _f(share(self.tracked[j], self.scored[j])),
                      "tracked_precision": _f(tp[j])}
        tot = self.scored.sum()
        return {
            "frames": self.frames,
            "all_within_10cm": _f(self.within.sum() / tot) if tot else None,
            "all_within_10cm_smoothed": _f(self.within_smoothed.sum() / tot) if tot else None,
            "core_within_10cm": {JOINT_NAMES[j]: _f(w[j]) for j in core},
            "tracked_precision": _f(self.tracked_within.sum() / self.tracked.sum())
            if self.tracked.sum() else None,
            "tracked_share": _f(self.tracked.sum() / tot) if tot else None,
            # of the joints within 10 cm, the share reported Tracked
            "tracked_share_of_within": _f(self.tracked_within.sum() / self.within.sum())
            if self.within.sum() else None,
            "torso_within_10cm_by_distance": {
                f"{lo:.1f}-{lo + DISTANCE_STEP_M:.1f}": _f(w / n)
                for lo, w, n in zip(DISTANCE_BINS, self.torso_within, self.torso_scored) if n},
            "mean_error_m": _f(self.error_sum.sum() / self.estimated.sum())
            if self.estimated.sum() else None,
            "median_track_ms": _f(1000 * np.median(self.track_s)) if self.track_s else None,
            "median_segment_ms": _f(1000 * np.median(self.segment_s)) if self.segment_s else None,
            "cut_at_top": _within(self.cut_frames, self.cut_within, self.cut_scored),
            "not_cut_at_top": _within(self.frames - self.cut_frames, self.within - self.cut_within,
                                      self.scored - self.cut_scored),
            "joints": per,
        }


def _within(frames: int, within: np.ndarray, scored: np.ndarray) -> dict:
    """Frames, all joints' and the torso joints' shares within 10 cm of a subset of frames."""
    tot = scored.sum()
    return {"frames": frames, "all_within_10cm": _f(within.sum() / tot) if tot else None,
            **{f"{n}_within_10cm": _f(within[JOINT_INDEX[n]] / scored[JOINT_INDEX[n]])
               if scored[JOINT_INDEX[n]] else None
               for n in ("ShoulderCenter", "Spine", "HipCenter")}}


def _f(x) -> float | None:
    x = float(x)
    return None if not np.isfinite(x) else round(x, 4)


def in_view(joints: np.ndarray, intrinsics, lo: float = 0.5, hi: float = 4.5) -> np.ndarray:
    z = joints[:, 2]
    ok = np.isfinite(joints).all(axis=1) & (z >= lo) & (z <= hi)
    zz = np.where(ok, z, 1.0)
    u = intrinsics.cx - intrinsics.fx * joints[:, 0] / zz
    v = intrinsics.cy - intrinsics.fy * joints[:, 1] / zz
    return ok & (u >= 0) & (u < intrinsics.width) & (v >= 0) & (v < intrinsics.height)


def evaluate_case(motion: Motion, case: Case, model: TrackerModel, width: int = 320,
                  frames: int | None = None, lead_in: int = 15, smoothing: str = "default",
                  score_range: tuple[float, float] = (1.5, 3.5), time_segmentation: bool = True,
                  frame_gaps: int = 1) -> Tally:
    """frame_gaps > 1: the tracker sees frames 1 to frame_gaps sensor periods apart at random
    (a busy service that skips frames), told when each was taken; otherwise every frame."""
    seq = build_sequence(motion, StageOptions(distance=case.distance, yaw_deg=case.yaw_deg,
                                              body=case.body, noise=case.noise, seed=case.seed,
                                              sensor_height=case.sensor_height,
                                              tilt_deg=case.tilt_deg, width=width))
    intr = seq.camera.intrinsics
    tracker = Tracker(intr, model, smoothing=smoothing)
    alone = Segmenter(tracker.intrinsics) if time_segmentation else None
    empty = render_people(seq.background, [])
    tally = Tally()
    for k in range(lead_in):
        mm = sense(empty.depth, empty.cos, seq.camera, seq.model, seq.noise, seq.rng).mm
        tracker.update(mm, k * FRAME_S)
        if alone is not None:
            alone.update(tracker.tracking_frame(mm))
    count = seq.frame_count if frames is None else min(frames, seq.frame_count)
    hip = JOINT_INDEX["HipCenter"]
    for k in frames_seen(count, frame_gaps, case.seed):
        f = seq.frame(k)
        if alone is not None:
            # the segmentation alone, on the frame as the tracker sees it (halved from 640x480:
            # the halving is timed with it, as it is in the tracker's time)
            t0 = time.perf_counter()
            alone.update(tracker.tracking_frame(f.mm))
            tally.segment_s.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        out = tracker.update(f.mm, (lead_in + k) * FRAME_S)
        tally.track_s.append(time.perf_counter() - t0)
        truth = f.joints[0]
        if not (score_range[0] <= truth[hip, 2] <= score_range[1]):
            continue
        tally.add(truth, out.positions, out.smoothed, out.states, in_view(truth, intr),
                  cut_at_top=bool((f.person[0] == 1).any()))
    return tally


def frames_seen(count: int, frame_gaps: int, seed: int) -> list[int]:
    """The frames of `count` a tracker sees: every one, or from the first on, each 1 to
    `frame_gaps` frames after the last at random."""
    if frame_gaps <= 1:
        return list(range(count))
    gaps = np.random.default_rng(seed).integers(1, frame_gaps + 1, count)
    seen = np.concatenate([[0], np.cumsum(gaps)])
    return [int(k) for k in seen[seen < count]]


def cases_grid(distances, yaws, bodies, noise: bool, seed: int = 0, sensor_height: float = 0.8,
               tilt_deg: float = 0.0) -> list[Case]:
    out = []
    i = 0
    for d in distances:
        for y in yaws:
            for b in bodies:
                out.append(Case(d, y, b, noise, seed + i, sensor_height, tilt_deg))
                i += 1
    return out

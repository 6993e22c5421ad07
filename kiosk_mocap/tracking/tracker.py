"""The skeleton tracker: depth frame -> 20 joints with tracking states, raw and smoothed.

Per frame: `Segmenter` finds the tracked person; a subsample of their pixels (a grid step
chosen so that at most `max_points` remain) goes through the forest (`Forest.predict`,
path-only; where the person is cut off at the bottom, their depth continued below the cut,
`bottom_cut`), joined by the cut-off forest where the top of the image cuts the person's head
or more off, whose part probabilities are weighted against the parts' rarity in training
(`TrackerModel.part_probabilities`); the limb parts' probabilities are shared out anew by
the skeleton the last two frames' fits predict (`prior.skeleton_prior`); `proposals.propose`
turns them into joint proposals; `sides.resolve_sides` puts the limbs' left and right right by
where they lie across the torso; the `SkeletonFit` assembles the skeleton with its tracking
states; the SDK's joint filter smooths it. The torso's push-in is scaled to the person's
pelvis width, learned over their frames (`Tracker.push_m`). 640x480 depth is tracked at
320x240 (every other pixel and row), as the Kinect SDK tracked skeletons on 320x240 depth.
Told when each frame was taken (`Tracker.update`'s time_s), what the last frames predict
(the prior, the window a Tracked joint is reported in) looks as far ahead as the frames are
apart: a busy service skips frames.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..sensor.depth import DepthIntrinsics
from ..skeleton import JOINT_COUNT, JOINT_NAMES, TrackingState
from .bottom_cut import bottom_cut_rows, continue_below
from .budget import FULL_SEEDS, FrameBudget
from .features import BACKGROUND_M, person_depth, pixel_points, top_cut_width
from .fit import SkeletonFit
from .model import TrackerModel
from .prior import LEAD, predict, skeleton_prior
from .proposals import PAIR_RIGHT, PAIRS, propose, quantiles
from .segmentation import Segmenter
from .sides import resolve_sides
from .smoothing import PRESETS, JointFilter, SmoothParameters

FRAME_S = 1 / 30           # the sensor's frame period
MAX_GAP_FRAMES = 10.0

# The joints whose push-in scales with the person's pelvis width: the torso's, all of them,
# so that the line of the trunk, which places HipCenter (`SkeletonFit._pelvis_below_spine`),
# keeps its direction (Spine's alone pushed in further tilts it, and HipCenter, 1.5 times
# as far below Spine as ShoulderCenter is above, goes 2.5 times as deep)
SCALED_PUSH = np.array([JOINT_NAMES.index(n) for n in ("HipCenter", "Spine", "ShoulderCenter",
                                                       "HipLeft", "HipRight")])


@dataclass
class TrackedFrame:
    positions: np.ndarray        # (20, 3) raw fit, camera space; nan where NotTracked
    states: np.ndarray           # (20,) uint8 TrackingState
    smoothed: np.ndarray         # (20, 3) after the joint filter (== positions without one)
    players: np.ndarray          # (H, W) the player image at the tracking resolution
    tracked: int                 # the tracked player's index, 0 = none
    pixels: int                  # person pixels classified
    proposals: np.ndarray | None = None   # (20, 3) the joint proposals the fit started from
    confidence: np.ndarray | None = None  # (20,) their supporting surface, m^2


def half_intrinsics(i: DepthIntrinsics) -> DepthIntrinsics:
    """Intrinsics of the image made of every other pixel of every other row."""
    return DepthIntrinsics(fx=i.fx / 2, fy=i.fy / 2, cx=i.cx / 2, cy=i.cy / 2,
                           width=i.width // 2, height=i.height // 2)


def smoothing_parameters(name: str | SmoothParameters | None) -> SmoothParameters | None:
    if name is None or isinstance(name, SmoothParameters):
        return name
    if name == "none":
        return None
    if name not in PRESETS:
        raise InputError(f"no smoothing preset {name!r}; choose none or one of "
                         + ", ".join(PRESETS))
    return PRESETS[name]


class Tracker:
    def __init__(self, intrinsics: DepthIntrinsics, model: TrackerModel | None = None,
                 smoothing: str | SmoothParameters | None = "default", max_points: int = 1200,
                 segmenter: Segmenter | None = None, budget_ms: float = 0.0,
                 reference: bool = False):
        """budget_ms > 0: the tracker keeps each frame near that many milliseconds by
        classifying fewer pixels and running fewer mean-shift seeds while it runs over
        (`budget.FrameBudget`). reference: the numpy forest walk, mean shift,
        segmentation passes and the glue between them (`Forest.predict_reference`,
        `proposals.mean_shift`, `Segmenter(reference=True)`, the numpy code `fused.py`
        stands in for) instead of the compiled ones, the same results more slowly;
        otherwise the compiled code is made ready here, so that the first frame does not
        wait for it."""
        self.input_intrinsics = intrinsics
        self.halve = intrinsics.width >= 640
        self.intrinsics = half_intrinsics(intrinsics) if self.halve else intrinsics
        self.model = model if model is not None else TrackerModel.load()
        self.segmenter = segmenter or Segmenter(self.intrinsics, reference=reference)
        self.fit = SkeletonFit(self.intrinsics)
        params = smoothing_parameters(smoothing)
        self.filter = JointFilter(params, reference=reference) if params is not None else None
        self.max_points = max_points
        self.seeds = FULL_SEEDS
        self.budget = FrameBudget(budget_ms, max_points) if budget_ms > 0 else None
        self.reference = reference
        if not reference:
            self.model.warm_up()
        self._person = 0
        self._last_time: float | None = None
        self._pelvis_widths: list[float] = []     # this person's, learned as bone lengths
        self.width_frames = 300
        self.min_width_frames = 15
        self.width_quantile = 0.9

    def classify(self, depth_mm: np.ndarray, mask: np.ndarray, top_cut_m: float | None = None
                 ) -> tuple[np.ndarray, np.ndarray, int]:
        """Part probabilities of a subsample of the mask's pixels: (points (N, 3), probs
        (N, classes), grid step). top_cut_m: how wide the first image row crosses the person
        (`features.top_cut_width`, worked out when not given); from the model's `cut_width_m`
        (as wide as the cut-off forest's training views were cut) that forest joins in."""
        count = int(mask.sum())
        step = max(1, int(math.ceil(math.sqrt(count / self.max_points))))
        rows, cols = np.nonzero(mask[::step, ::step])          # the grid's pixels, in order
        rows, cols = rows * step, cols * step
        if self.reference:
            depth_m = person_depth(depth_mm, mask)
        else:
            from .fused import person_depth as compiled_person_depth
            depth_m = compiled_person_depth(depth_mm, mask, BACKGROUND_M)
        cut = bottom_cut_rows(mask, depth_mm, self.intrinsics.fx)
        if cut is not None:                     # cut off at the bottom: the body goes on
            depth_m = continue_below(depth_m, mask, cut, self.intrinsics.fx, BACKGROUND_M)
        m = self.model
        if top_cut_m is None:
            top_cut_m = top_cut_width(mask, depth_mm, self.intrinsics.fx)
        probs = m.part_probabilities(depth_m, rows, cols, self.intrinsics.fx,
                                     top_cut_m >= m.cut_width_m and m.cut_forest is not None,
                                     reference=self.reference)
        if self.reference:
            points = pixel_points(depth_mm, rows, cols, self.intrinsics)
        else:
            from .fused import pixel_points as compiled_points
            i = self.intrinsics
            points = compiled_points(depth_mm, rows, cols, float(i.cx), float(i.cy),
                                     float(i.fx), float(i.fy))
        return points, probs, step

    def push_m(self) -> np.ndarray:
        """(20,) the joints' push-in for this person: the model's, with the torso's
        (`SCALED_PUSH`) scaled by the person's pelvis width against the training frames'
        median (`TrackerModel.pelvis_width_m`). The person's width is the `width_quantile`
        of their last `width_frames` measured widths (an arm in front of the pelvis or a
        turn narrows a frame's width, never widens it), once there are `min_width_frames`;
        until then, or with a model that learned no width, the model's own push-in."""
        push = self.model.push_m.copy()
        ref = self.model.pelvis_width_m
        if np.isfinite(ref) and len(self._pelvis_widths) >= self.min_width_frames:
            width, = quantiles(np.asarray(self._pelvis_widths), (self.width_quantile,))
            push[SCALED_PUSH] *= width / ref
        return push

    def _note_pelvis_width(self, width: float, top_cut_m: float) -> None:
        """The person's pelvis width in this frame (`proposals.pelvis_width`), where the top
        of the view does not cut their head off (as training measured it)."""
        if top_cut_m < self.fit.config.head_cut_m and np.isfinite(width):
            self._pelvis_widths = (self._pelvis_widths + [width])[-self.width_frames:]

    def tracking_frame(self, depth_mm: np.ndarray) -> np.ndarray:
        """A depth frame of the sensor's size as the tracker sees it: uint16, every other pixel
        of every other row of a 640x480 frame (`intrinsics` are this image's)."""
        d = np.asarray(depth_mm)
        expect = (self.input_intrinsics.height, self.input_intrinsics.width)
        if d.shape != expect:
            raise InputError(f"a depth frame of {d.shape[1]}x{d.shape[0]}, expected "
                             f"{expect[1]}x{expect[0]}")
        if self.halve:
            d = d[::2, ::2]
        return np.ascontiguousarray(d, dtype=np.uint16)

    def update(self, depth_mm: np.ndarray, time_s: float | None = None) -> TrackedFrame:
        """Track one frame. time_s: when the sensor took it (seconds, any origin, e.g.
        `DepthFrame.time_s`); a caller that skips frames (a busy service) gives it, so that
        what the last frames predict (the prior, the reporting window) looks as far ahead
        as the frames are apart. Without it, frames are taken as consecutive."""
        frames = self._frames_since(time_s)
        if self.budget is None:
            return self._update(depth_mm, frames)
        self.max_points, self.seeds = self.budget.work()
        start = time.perf_counter()
        try:
            return self._update(depth_mm, frames)
        finally:
            self.budget.after(time.perf_counter() - start)

    def _frames_since(self, time_s: float | None) -> float:
        """Sensor frame periods from the last frame tracked to this one: 1 without times; at
        least half a period (a clock that stepped back) and at most `MAX_GAP_FRAMES` (a gap
        that long predicts nothing)."""
        last, self._last_time = self._last_time, time_s
        if time_s is None or last is None:
            return 1.0
        return min(max((time_s - last) / FRAME_S, 0.5), MAX_GAP_FRAMES)

    def _update(self, depth_mm: np.ndarray, frames: float = 1.0) -> TrackedFrame:
        d = self.tracking_frame(depth_mm)
        seg = self.segmenter.update(d)
        nan = np.full((JOINT_COUNT, 3), np.nan)
        none = np.zeros(JOINT_COUNT, np.uint8)
        if seg.tracked != self._person:
            self.fit.reset()                      # someone else: new bone lengths
            self._pelvis_widths = []
            if self.filter is not None:
                self.filter.reset()
            self._person = seg.tracked
        mask = seg.mask() & (d > 0)
        if seg.tracked == 0 or mask.sum() < 30:
            self.fit.lose()
            if self.filter is not None:
                self.filter.update(np.zeros((JOINT_COUNT, 3)), none)
            return TrackedFrame(nan, none, nan.copy(), seg.players, seg.tracked, 0)
        top_cut = top_cut_width(mask, d, self.intrinsics.fx)
        points, probs, step = self.classify(d, mask, top_cut)
        probs = skeleton_prior(points, probs, predict(self.fit.previous, self.fit.earlier,
                                                      LEAD * self.fit.ahead(frames)),
                               reference=self.reference)
        m = self.model
        props = propose(points, probs, self.intrinsics.fx, step, self.push_m(), m.bandwidth,
                        m.blend, seeds=self.seeds, reference=self.reference)
        self._note_pelvis_width(props.pelvis_width, top_cut)
        sided, conf = resolve_sides(props.positions, props.confidence, props.pair_modes,
                                    props.pair_conf, props.pair_left, props.side, PAIRS,
                                    PAIR_RIGHT)
        floor = self.segmenter.floor
        up = None if floor is None else np.asarray(floor.normal, dtype=np.float64)
        positions, states = self.fit.update(sided, conf, props.candidates,
                                            props.candidate_share, up, top_cut,
                                            int(np.flatnonzero(mask.any(axis=1))[-1]), frames)
        if self.filter is not None:
            smoothed = self.filter.update(np.nan_to_num(positions), states)
            smoothed[states == TrackingState.NOT_TRACKED] = np.nan
        else:
            smoothed = positions.copy()
        return TrackedFrame(positions, states, smoothed, seg.players, seg.tracked, len(points),
                            props.positions, props.confidence)

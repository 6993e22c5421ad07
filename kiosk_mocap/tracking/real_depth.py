"""Measuring the tracker on real Kinect v1 depth against the skeleton the Kinect SDK tracked.

A recording (UTD-MHAD's layout, one `.npz` a sequence: `depth_mm` (N, 240, 320) uint16,
`joints_m` (N, 20, 3) the SDK's joints in its skeleton space, which is our camera space, and
the intrinsics `fx, fy, cx, cy`) is tracked from its first frame, with no empty room before it
(`lead_in` frames of no reading at all first, which is what an empty room looks like where the
background was removed, to measure the other case), and optionally with every row below the
person's hips blanked (`cut_at_hips`: a desk, or the bottom of the image).

The SDK's joints are its own estimates under its own definitions (its Spine lies about 15 cm
behind the body's surface, its hands at the palm), so the comparison first takes out what is a
difference of definition: an offset per joint learned over the frames of *other* people
(`Calibration.learn` on one set of subjects, `score` on another): the median of (SDK - ours),
constant in the camera's axes or in the body's (x to the person's left along the line of the
hips, y up along the trunk, z the cross product; from our own skeleton of the frame), or
("bone") the least-squares offset linear in the joint's bone from its parent (where along
the bone and how far off it the SDK puts the joint; this also takes out what our fit gets
wrong the same way for everyone, such as the hips' spread). A joint NotTracked counts as
a miss; a joint the SDK puts outside the image is not scored.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..sensor.depth import DepthIntrinsics
from ..skeleton import JOINT_COUNT, JOINT_INDEX, JOINT_NAMES, PARENTS, TrackingState
from .evaluation import HIT_M, in_view
from .model import TrackerModel
from .tracker import Tracker

TORSO = ("HipCenter", "Spine", "ShoulderCenter")
UPPER_BODY = ("Head", "ShoulderCenter", "ShoulderLeft", "ShoulderRight", "ElbowLeft",
              "ElbowRight", "WristLeft", "WristRight", "HandLeft", "HandRight")
_NAME = re.compile(r"a(\d+)_s(\d+)_t(\d+)")


@dataclass
class Recording:
    name: str
    subject: int
    depth_mm: np.ndarray           # (N, H, W) uint16
    joints_m: np.ndarray           # (N, 20, 3) the SDK's
    intrinsics: DepthIntrinsics

    @classmethod
    def load(cls, path: str | Path) -> "Recording":
        path = Path(path)
        try:
            with np.load(path) as data:
                depth = data["depth_mm"]
                joints = data["joints_m"].astype(np.float64)
                fx, fy, cx, cy = (float(data[k]) for k in ("fx", "fy", "cx", "cy"))
        except (OSError, ValueError, KeyError) as e:
            raise InputError(f"{path} is not a recording of depth with the SDK's joints ({e})",
                             hint="give .npz files with depth_mm, joints_m, fx, fy, cx, cy")
        if depth.ndim != 3 or joints.shape != (len(depth), JOINT_COUNT, 3):
            raise InputError(f"{path}: depth_mm must be (N, H, W) and joints_m (N, 20, 3)")
        match = _NAME.search(path.stem)
        subject = int(match.group(2)) if match else 0
        h, w = depth.shape[1:]
        return cls(path.stem, subject, depth, joints,
                   DepthIntrinsics(fx=fx, fy=fy, cx=cx, cy=cy, width=w, height=h))


@dataclass
class Tracked:
    """One recording tracked: our raw fit and states, the SDK's joints, which are scored."""
    recording: str
    subject: int
    positions: np.ndarray          # (N, 20, 3), nan where NotTracked
    states: np.ndarray             # (N, 20) uint8
    truth: np.ndarray              # (N, 20, 3)
    scored: np.ndarray             # (N, 20) bool: the SDK's joint in the image (and in view)


def hip_row(joints_m: np.ndarray, intrinsics: DepthIntrinsics) -> int:
    """The image row of the lower of the SDK's hips (the rows below it are blanked)."""
    hips = joints_m[[JOINT_INDEX["HipLeft"], JOINT_INDEX["HipRight"]]]
    return int(np.ceil(np.max(intrinsics.cy - intrinsics.fy * hips[:, 1] / hips[:, 2])))


def track(recording: Recording, model: TrackerModel, lead_in: int = 0,
          cut_at_hips: bool = False, frames: int | None = None) -> Tracked:
    """Our raw fit on every frame (the first `frames` only, when given)."""
    intr = recording.intrinsics
    tracker = Tracker(intr, model, smoothing=None)
    empty = np.zeros(recording.depth_mm.shape[1:], np.uint16)
    for _ in range(lead_in):
        tracker.update(empty)
    n = len(recording.depth_mm) if frames is None else min(frames, len(recording.depth_mm))
    positions = np.full((n, JOINT_COUNT, 3), np.nan)
    states = np.zeros((n, JOINT_COUNT), np.uint8)
    scored = np.zeros((n, JOINT_COUNT), bool)
    for k in range(n):
        depth = recording.depth_mm[k]
        truth = recording.joints_m[k]
        visible = in_view(truth, intr)
        if cut_at_hips:
            depth = depth.copy()
            row = hip_row(truth, intr)
            depth[row + 1:] = 0
            rows = intr.cy - intr.fy * truth[:, 1] / np.where(visible, truth[:, 2], 1.0)
            visible &= rows <= row
        out = tracker.update(depth)
        positions[k], states[k], scored[k] = out.positions, out.states, visible
    return Tracked(recording.name, recording.subject, positions, states,
                   recording.joints_m[:n], scored)


def body_frames(positions: np.ndarray) -> np.ndarray:
    """(N, 3, 3) per frame the rows x (the person's left, along the line of the hips), y (up,
    along the trunk from HipCenter to ShoulderCenter) and z (x cross y: towards the sensor for
    a person facing it) of our skeleton; the camera's axes where it has no torso."""
    up = positions[:, JOINT_INDEX["ShoulderCenter"]] - positions[:, JOINT_INDEX["HipCenter"]]
    side = positions[:, JOINT_INDEX["HipLeft"]] - positions[:, JOINT_INDEX["HipRight"]]
    frames = np.broadcast_to(np.eye(3), (len(positions), 3, 3)).copy()
    ok = np.isfinite(up).all(axis=1) & np.isfinite(side).all(axis=1)
    y = up[ok] / np.linalg.norm(up[ok], axis=1, keepdims=True)
    x = side[ok] - (side[ok] * y).sum(axis=1, keepdims=True) * y
    norm = np.linalg.norm(x, axis=1, keepdims=True)
    good = norm[:, 0] > 1e-6
    x = np.where(good[:, None], x / np.maximum(norm, 1e-9), [1.0, 0.0, 0.0])
    frames[ok] = np.stack([x, y, np.cross(x, y)], axis=1)
    return frames


def bone_design(positions: np.ndarray) -> np.ndarray:
    """(N, 20, 4) per frame and joint [1, the bone from the joint's parent to it (x, y, z)]:
    what a "bone" calibration's offset is linear in (the root's bone is zero)."""
    bones = np.zeros_like(positions)
    bones[:, 1:] = positions[:, 1:] - positions[:, PARENTS[1:]]
    return np.concatenate([np.ones(positions.shape[:2] + (1,)), bones], axis=2)


@dataclass
class Calibration:
    """A per-joint offset (SDK - ours): constant in the body's frame or the camera's, or
    ("bone") linear in the joint's bone from its parent, camera frame."""
    offsets: np.ndarray = field(default_factory=lambda: np.zeros((JOINT_COUNT, 3)))
    frame: str = "body"            # "body", "camera", "bone" or "none"

    @classmethod
    def learn(cls, runs: list[Tracked], frame: str = "body") -> "Calibration":
        """Over every frame where we give the joint and the SDK's is in view and within 0.3 m
        of ours (a frame where our joint is lost says nothing about definitions): the median
        offset per joint, or for "bone" the least-squares (4, 3) map from `bone_design`
        (where along its bone and how far off it the SDK puts the joint: its hips, for one,
        lie nearer HipCenter than ours)."""
        if frame == "none":
            return cls(frame="none")
        per_joint = [[] for _ in range(JOINT_COUNT)]
        for run in runs:
            delta = run.truth - run.positions
            if frame == "body":
                delta = np.einsum("nij,nkj->nki", body_frames(run.positions), delta)
            near = run.scored & (np.linalg.norm(run.truth - run.positions, axis=2) < 0.3)
            if frame == "bone":
                design = bone_design(run.positions)
                near &= np.isfinite(design).all(axis=2)
                delta = np.concatenate([design, delta], axis=2)
            for j in range(JOINT_COUNT):
                per_joint[j].append(delta[near[:, j], j])
        shape = (JOINT_COUNT, 4, 3) if frame == "bone" else (JOINT_COUNT, 3)
        offsets = np.zeros(shape)
        for j, parts in enumerate(per_joint):
            d = np.concatenate(parts) if parts else np.zeros((0, 7 if frame == "bone" else 3))
            if frame == "bone" and len(d) >= 4:
                offsets[j] = np.linalg.lstsq(d[:, :4], d[:, 4:], rcond=None)[0]
            elif frame != "bone" and len(d):
                offsets[j] = np.median(d, axis=0)
        return cls(offsets, frame)

    def apply(self, positions: np.ndarray) -> np.ndarray:
        if self.frame == "none":
            return positions
        if self.frame == "camera":
            return positions + self.offsets
        if self.frame == "bone":
            # a joint given with its parent not: its offset's constant part only
            design = np.nan_to_num(bone_design(positions))
            return positions + np.einsum("nkf,kfj->nkj", design, self.offsets)
        return positions + np.einsum("nij,ki->nkj", body_frames(positions), self.offsets)


@dataclass
class Score:
    """Sums over scored (frame, joint) pairs, per joint."""
    scored: np.ndarray = field(default_factory=lambda: np.zeros(JOINT_COUNT, np.int64))
    given: np.ndarray = field(default_factory=lambda: np.zeros(JOINT_COUNT, np.int64))
    within: np.ndarray = field(default_factory=lambda: np.zeros(JOINT_COUNT, np.int64))
    tracked: np.ndarray = field(default_factory=lambda: np.zeros(JOINT_COUNT, np.int64))
    tracked_within: np.ndarray = field(default_factory=lambda: np.zeros(JOINT_COUNT, np.int64))
    not_scored_given: int = 0     # joints out of view (cut off) that we still gave
    not_scored: int = 0
    frames: int = 0
    frames_with_skeleton: int = 0

    def add(self, run: Tracked, calibration: Calibration) -> None:
        positions = calibration.apply(run.positions)
        given = run.states != TrackingState.NOT_TRACKED
        hit = given & (np.linalg.norm(positions - run.truth, axis=2) <= HIT_M)
        tracked = run.states == TrackingState.TRACKED
        s = run.scored
        self.scored += s.sum(axis=0)
        self.given += (s & given).sum(axis=0)
        self.within += (s & hit).sum(axis=0)
        self.tracked += (s & tracked).sum(axis=0)
        self.tracked_within += (s & tracked & hit).sum(axis=0)
        self.not_scored += int((~s).sum())
        self.not_scored_given += int((~s & given).sum())
        self.frames += len(s)
        self.frames_with_skeleton += int(given.any(axis=1).sum())

    def report(self) -> dict:
        def share(a, b):
            return round(float(a) / float(b), 4) if b else None

        def joints(names):
            idx = [JOINT_INDEX[n] for n in names]
            return share(self.within[idx].sum(), self.scored[idx].sum())

        return {
            "frames": self.frames,
            "frames_with_skeleton": share(self.frames_with_skeleton, self.frames),
            "all_within_10cm": share(self.within.sum(), self.scored.sum()),
            "torso_within_10cm": joints(TORSO),
            "upper_body_within_10cm": joints(UPPER_BODY),
            "tracked_share_of_within": share(
                self.tracked_within.sum(), self.within.sum()),
            "tracked_precision": share(self.tracked_within.sum(), self.tracked.sum()),
            "out_of_view_given": share(self.not_scored_given, self.not_scored),
            "joints": {n: {"within_10cm": share(self.within[j], self.scored[j]),
                           "given": share(self.given[j], self.scored[j]),
                           "tracked_precision": share(self.tracked_within[j], self.tracked[j])}
                       for j, n in enumerate(JOINT_NAMES)},
        }


def cross_subject(runs: list[Tracked], folds: list[tuple[set[int], set[int]]],
                  frame: str = "body") -> Score:
    """Learn the calibration on each fold's first subjects, score on its second, summed."""
    total = Score()
    for learn_on, measure_on in folds:
        calibration = Calibration.learn([r for r in runs if r.subject in learn_on], frame)
        for run in runs:
            if run.subject in measure_on:
                total.add(run, calibration)
    return total


def two_folds(subjects: set[int]) -> list[tuple[set[int], set[int]]]:
    """Half the subjects against the other half, and the other way round."""
    ordered = sorted(subjects)
    if len(ordered) < 2:
        raise InputError("measuring against the SDK needs recordings of at least two people "
                         "(the calibration is learned on some and measured on others)")
    first, second = set(ordered[:len(ordered) // 2]), set(ordered[len(ordered) // 2:])
    return [(first, second), (second, first)]

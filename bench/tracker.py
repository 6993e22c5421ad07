"""Skeleton tracker speed, against the segmentation alone on the same frames.

    python bench/tracker.py [--frames 90] [--width 640] [--model M] [--body S] [--distance M]

A validation walk (cmu_08_02, never trained on) rendered with Kinect noise, 2.5 m away (body
seed 3, 1.49 m tall), the empty room first so the segmentation learns its background. A tall
body near the sensor (`--body 13 --distance 2`) shows more of the frames where the top of the
image cuts a head or more off and the cut-off forest joins in. Per frame, one core
(OMP_NUM_THREADS=1): the whole tracker (segmentation, forest, prior, proposals, fit, filter)
and the segmentation alone (a second Segmenter on the same frames, in the same process),
median ms per frame, with the stages' share (forest, prior, proposals, fit) timed inside the
tracker. The issue's target: a median of at most 15 ms per frame for the whole tracker.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from kiosk_mocap.body.motion import Motion  # noqa: E402
from kiosk_mocap.body.noise import sense  # noqa: E402
from kiosk_mocap.body.scene import render_people  # noqa: E402
from kiosk_mocap.body.stage import StageOptions, build_sequence  # noqa: E402
from kiosk_mocap.tracking import proposals as proposals_mod  # noqa: E402
from kiosk_mocap.tracking import tracker as tracker_mod  # noqa: E402
from kiosk_mocap.tracking.model import TrackerModel  # noqa: E402
from kiosk_mocap.tracking.segmentation import Segmenter  # noqa: E402

CLIP = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "cmu" / "cmu_08_02.bvh"


class Stopwatch:
    """Wraps a function and keeps the time of each call."""

    def __init__(self, fn):
        self.fn = fn
        self.times: list[float] = []

    def __call__(self, *a, **k):
        t = time.perf_counter()
        try:
            return self.fn(*a, **k)
        finally:
            self.times.append(time.perf_counter() - t)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=90)
    ap.add_argument("--width", type=int, choices=(320, 640), default=640)
    ap.add_argument("--model", default=None)
    ap.add_argument("--body", type=int, default=3, help="body seed (3)")
    ap.add_argument("--distance", type=float, default=2.5, help="metres (2.5)")
    args = ap.parse_args()
    model = TrackerModel.load(args.model)
    seq = build_sequence(Motion.load(CLIP), StageOptions(distance=args.distance, body=args.body,
                                                         seed=1, width=args.width))
    empty = render_people(seq.background, [])
    lead = [sense(empty.depth, empty.cos, seq.camera, seq.model, seq.noise, seq.rng).mm
            for _ in range(15)]
    n = min(args.frames, seq.frame_count)
    frames = [seq.frame(k).mm for k in range(n)]
    tracker = tracker_mod.Tracker(seq.camera.intrinsics, model)
    alone = Segmenter(tracker.intrinsics)
    forest_t = Stopwatch(model.forest.predict)
    model.forest.predict = forest_t
    cut_t = Stopwatch(model.cut_forest.predict if model.cut_forest else None)
    if model.cut_forest:
        model.cut_forest.predict = cut_t
    prior_t = Stopwatch(tracker_mod.skeleton_prior)
    tracker_mod.skeleton_prior = prior_t
    prop_t = Stopwatch(proposals_mod.propose)
    tracker_mod.propose = prop_t
    fit_t = Stopwatch(tracker.fit.update)
    tracker.fit.update = fit_t
    for f in lead:
        tracker.update(f)
        alone.update(f[::2, ::2] if tracker.halve else f)
    cut_t.times.clear()
    track, seg = [], []
    for f in frames:
        g = np.ascontiguousarray(f[::2, ::2]) if tracker.halve else f
        t = time.perf_counter()
        alone.update(g)
        seg.append(time.perf_counter() - t)
        t = time.perf_counter()
        out = tracker.update(f)
        track.append(time.perf_counter() - t)
    med = statistics.median
    tr, sg = med(track), med(seg)
    print(f"tracker {args.width}x{args.width * 3 // 4} (tracked at 320x240), {n} frames, "
          f"one core: {tr * 1e3:.1f} ms/frame median (p90 {np.percentile(track, 90) * 1e3:.1f}); "
          f"segmentation alone {sg * 1e3:.2f} ms; ratio {tr / sg:.1f}x   target <= 15 ms")
    print(f"  inside the tracker (median per frame): forest {med(forest_t.times) * 1e3:.1f} ms, "
          f"prior {med(prior_t.times) * 1e3:.2f} ms, proposals {med(prop_t.times) * 1e3:.1f} ms, "
          f"fit {med(fit_t.times) * 1e3:.2f} ms; "
          f"pixels classified {out.pixels} in the last frame")
    if cut_t.times:
        print(f"  the cut-off forest joined in {len(cut_t.times)} of {n} frames (the top of the "
              f"image cuts a head or more off): {med(cut_t.times) * 1e3:.1f} ms median there")


if __name__ == "__main__":
    main()

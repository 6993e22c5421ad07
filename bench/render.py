"""Rendering and segmentation speed, against a plain numpy pass over the same images.

    python bench/render.py [--frames 60]

1. Rendering at 320x240: a CMU clip performed by two people in a room with two boxes, Kinect
   noise on; frames per second (median of per-frame times), against the baseline of one
   numpy pass that touches every pixel the same number of times a simple renderer must
   (a float32 multiply-add and a compare over the image for each body solid). Target >= 6 fps.
2. Segmentation at 320x240 and 640x480 on the rendered noisy frames: median ms per frame, one
   core, against the baseline of a plain numpy background subtraction (two compares and an
   and) over the same frames. Targets < 3 ms and < 8 ms.
Each figure is printed with its ratio to the baseline measured in the same run.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from kiosk_mocap.body.camera import camera_for  # noqa: E402
from kiosk_mocap.body.model import BodyShape, SOLID_NAMES  # noqa: E402
from kiosk_mocap.body.motion import Motion, Performer, Placement  # noqa: E402
from kiosk_mocap.body.noise import KinectNoise  # noqa: E402
from kiosk_mocap.body.scene import Box, Room  # noqa: E402
from kiosk_mocap.body.sequence import Sequence  # noqa: E402
from kiosk_mocap.tracking.segmentation import Segmenter  # noqa: E402

CLIP = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "cmu" / "cmu_08_02.bvh"


def sequence(width: int, motion: Motion) -> Sequence:
    room = Room(wall=4.3, boxes=(Box(1.9, 1.7, 0.5, 0.4, 0.6, 10), Box(-1.6, 3.9, 0.9, 0.5, 0.8, -20)))
    people = [Performer(motion, BodyShape.random(1), Placement(distance=2.5, yaw_deg=90)),
              Performer(motion.mirrored(), BodyShape.random(2),
                        Placement(distance=3.3, x=0.6, yaw_deg=-90))]
    return Sequence(camera_for(width), room, people, KinectNoise(), seed=1)


def per_frame(fn, n):
    times = []
    for k in range(n):
        t = time.perf_counter()
        fn(k)
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=60)
    n = ap.parse_args().frames
    motion = Motion.load(CLIP)
    seq = sequence(320, motion)
    n = min(n, seq.frame_count)
    shape = seq.camera.shape
    img = np.random.default_rng(0).random(shape, dtype=np.float32)
    solids = 2 * len(SOLID_NAMES)

    def baseline_render(_k):
        acc = np.full(shape, np.inf, np.float32)
        for _ in range(solids):
            t = img * np.float32(1.01) + np.float32(0.5)
            np.minimum(acc, t, out=acc)

    base = per_frame(baseline_render, n)
    render = per_frame(seq.frame, n)
    print(f"render 320x240 (2 people, 2 boxes, noise): {1 / render:6.1f} fps "
          f"({render * 1e3:.1f} ms/frame); baseline numpy pass {base * 1e3:.2f} ms; "
          f"ratio {render / base:.1f}x   target >= 6 fps")
    for width in (320, 640):
        s = sequence(width, motion) if width != 320 else sequence(320, motion)
        frames = [s.frame(k).mm for k in range(n)]
        seg = Segmenter(s.camera.intrinsics)
        for f in frames[:seg.config.learn_frames]:
            seg.update(f)
        lo = frames[0].astype(np.uint16) - np.uint16(50)
        hi = frames[0].astype(np.uint16) + np.uint16(50)

        def baseline_seg(k):
            f = frames[k % len(frames)]
            return ((f < lo) | (f > hi)) & (f > 0)

        b = per_frame(baseline_seg, n)
        t = per_frame(lambda k: seg.update(frames[k % len(frames)]), n)
        target = 3 if width == 320 else 8
        print(f"segmentation {width}x{width * 3 // 4}: {t * 1e3:6.2f} ms/frame (median); "
              f"baseline background subtraction {b * 1e3:.3f} ms; ratio {t / b:.1f}x   "
              f"target < {target} ms")


if __name__ == "__main__":
    main()

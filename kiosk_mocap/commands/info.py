"""kiosk-mocap info: what is in a take: frames, timing, tracking, bone lengths."""

from __future__ import annotations

import argparse
import json

import numpy as np

from ..formats.kinect_xml import read_take
from ..motion.rest_pose import bone_length_samples
from ..motion.timing import dropped_frames, measured_frame_rate
from ..skeleton import BONE_CHILD, JOINT_NAMES, PARENTS, Take, TrackingState


def add_parser(subparsers, name):
    p = subparsers.add_parser(
        name, help="show frames, timing, tracking states and bone lengths of a take",
        description="Frames, duration, measured frame rate, dropped frames, the share of "
                    "Tracked/Inferred/NotTracked per joint, and bone lengths with their variation "
                    "over the frames where both ends were Tracked.")
    p.add_argument("take", help="the take, TAKE.xml")
    p.add_argument("--json", action="store_true", help="print as JSON")
    return p


def take_summary(take: Take) -> dict:
    n = len(take)
    fps = measured_frame_rate(take.times) if n > 1 else None
    shares = {}
    for j, name in enumerate(JOINT_NAMES):
        counts = np.bincount(take.states[:, j], minlength=3)
        shares[name] = {"tracked": counts[TrackingState.TRACKED] / n,
                        "inferred": counts[TrackingState.INFERRED] / n,
                        "not_tracked": counts[TrackingState.NOT_TRACKED] / n}
    lengths = bone_length_samples(take.positions)
    bones = {}
    for bone, child in enumerate(BONE_CHILD):
        parent = PARENTS[child]
        both = ((take.states[:, parent] == TrackingState.TRACKED)
                & (take.states[:, child] == TrackingState.TRACKED))
        samples = lengths[both, bone]
        key = f"{JOINT_NAMES[parent]}-{JOINT_NAMES[child]}"
        if samples.size == 0:
            bones[key] = {"samples": 0}
            continue
        median = float(np.median(samples))
        bones[key] = {"samples": int(samples.size), "median_m": median,
                      "std_m": float(samples.std()), "min_m": float(samples.min()),
                      "max_m": float(samples.max()),
                      "variation": float(np.median(np.abs(samples - median)) / median) if median else 0.0}
    return {"frames": n, "duration_s": take.duration, "measured_fps": fps,
            "dropped_frames": dropped_frames(take.times) if n > 2 else 0,
            "tracking": shares, "bones": bones,
            "sensor": take.meta.get("sensor"), "gravity": take.meta.get("gravity")}


def run(args: argparse.Namespace) -> int:
    summary = take_summary(read_take(args.take))
    if args.json:
        print(json.dumps(summary, indent=2))
        return 0
    fps = summary["measured_fps"]
    print(f"{args.take}: {summary['frames']} frames, {summary['duration_s']:.3f} s, "
          f"{'%.2f fps' % fps if fps else 'rate unknown (one frame)'}, "
          f"{summary['dropped_frames']} dropped frames")
    print(f"  {'joint':<16} {'Tracked':>8} {'Inferred':>9} {'NotTracked':>11}")
    for name, share in summary["tracking"].items():
        print(f"  {name:<16} {share['tracked']:>8.1%} {share['inferred']:>9.1%} {share['not_tracked']:>11.1%}")
    print(f"  {'bone':<28} {'median':>8} {'std':>7} {'min':>7} {'max':>7}  (cm, over Tracked frames)")
    for key, bone in summary["bones"].items():
        if not bone["samples"]:
            print(f"  {key:<28} never Tracked at both ends")
            continue
        print(f"  {key:<28} {bone['median_m'] * 100:>8.1f} {bone['std_m'] * 100:>7.2f} "
              f"{bone['min_m'] * 100:>7.1f} {bone['max_m'] * 100:>7.1f}")
    return 0

"""kiosk-mocap convert: a take (thesis XML) to BVH, FBX, glTF or Maya ASCII, with the accuracy of
the BVH every format is written from measured and printed."""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

from ..convert import UNITS
from ..errors import InputError
from ..formats.bvh_write import PROFILES
from ..formats.kinect_xml import read_take
from ..handoff import FORMATS, default_extension, format_for, write_output
from ..motion.fill import DEFAULT_MAX_GAP, METHODS as FILL_METHODS
from ..skeleton import JOINT_NAMES, MIRROR
from .arguments import refuse_to_overwrite


def add_parser(subparsers, name):
    p = subparsers.add_parser(
        name, help="convert a take to BVH, FBX, glTF or Maya ASCII",
        description="Convert a take (thesis XML) to a skeleton with its animation: fixed bone "
                    "lengths, a T-pose rest, rotations solved from the joint positions, a fixed "
                    "frame rate. The format follows the output's extension (.bvh, .fbx, .glb, "
                    ".gltf, .ma) or --format; every format is written from the same BVH numbers. "
                    "Prints how far the BVH's joints are from the take's tracked joints.")
    p.add_argument("take", help="the take, TAKE.xml")
    p.add_argument("-o", "--output", help="file to write (default: TAKE.bvh, or TAKE with the "
                                          "--format's extension, beside the take)")
    p.add_argument("--format", choices=list(FORMATS),
                   help="; ".join(f"{name}: {what}" for name, (_, what) in FORMATS.items())
                        + " (default: by the output's extension)")
    p.add_argument("--profile", choices=list(PROFILES), default="humanik",
                   help="joint names and layout: humanik (MotionBuilder, default), kinect, thesis")
    p.add_argument("--units", choices=list(UNITS), default="cm",
                   help="output length unit (default cm; glTF is always in metres)")
    p.add_argument("--fps", type=float, help="output frame rate (default: the take's rate, rounded "
                                              "to the nearest common rate)")
    p.add_argument("--no-symmetric", dest="symmetric", action="store_false",
                   help="keep left and right bone lengths apart (default: made equal)")
    p.add_argument("--fill", choices=FILL_METHODS, metavar="METHOD",
                   help="first fill gaps where joints were not tracked: " + ", ".join(FILL_METHODS)
                        + " (see kiosk-mocap fill; default: only the linear fill below)")
    p.add_argument("--max-gap", type=float, default=DEFAULT_MAX_GAP, metavar="SECONDS",
                   help=f"with --fill: longest gap to fill (default {DEFAULT_MAX_GAP:g} s)")
    p.add_argument("--force", action="store_true", help="overwrite an existing output file")
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    return p


def run(args: argparse.Namespace) -> int:
    out = Path(args.output) if args.output else Path(args.take).with_suffix(default_extension(args.format or "bvh"))
    fmt = format_for(out, args.format)
    refuse_to_overwrite(out, args.force)
    if args.fps is not None and not (0 < args.fps <= 1000):
        raise InputError(f"--fps {args.fps} is out of range", hint="use a rate between 1 and 1000")
    take = read_take(args.take)
    report = write_output(take, out, fmt, profile=args.profile, units=args.units, fps=args.fps,
                          symmetric=args.symmetric, source=os.fspath(args.take),
                          fill=args.fill, max_gap=args.max_gap)
    table = report.joint_error_table()
    if args.json:
        print(json.dumps({
            "output": os.fspath(out), "format": fmt, "frames_in": report.frames_in, "frames_out": report.frames_out,
            "fps": report.fps, "duration_s": report.duration, "dropped_frames": report.dropped_frames,
            "profile": report.profile, "units": report.units, "symmetric": args.symmetric,
            "filled_joint_frames": report.filled_joint_frames,
            "gap_fill": report.gap_fill,
            "bone_length_m": {JOINT_NAMES[j]: float(report.rest.lengths[j]) for j in range(1, 20)},
            "error_mm": {name: {"samples": n, "mean": mean, "p95": p95, "max": mx}
                         for name, n, mean, p95, mx in table},
            "max_error_mm": report.max_error_mm,
        }, indent=2))
        return 0
    print(f"wrote {out} ({fmt}): {report.frames_out} frames at {report.fps:g} fps "
          f"({report.frames_in} take frames, {report.duration:.2f} s, {report.dropped_frames} dropped), "
          f"profile {report.profile}, {'m' if fmt in ('glb', 'gltf') else report.units}")
    if report.gap_fill is not None:
        g = report.gap_fill
        print(f"filled {g['gaps_filled']} gaps up to {g['max_gap_s']:g} s ({g['samples_filled']} joint "
              f"samples) by {g['method']} first")
    if report.filled_joint_frames:
        print(f"filled {report.filled_joint_frames} NotTracked joint samples from their neighbours in time")
    sides = "left and right made equal" if args.symmetric else "left and right kept apart"
    print(f"bone lengths fixed from the median of Tracked frames ({sides}):")
    for j in range(1, 20):
        if args.symmetric and MIRROR[j] < j:
            continue
        name = JOINT_NAMES[j] if MIRROR[j] == j or not args.symmetric else JOINT_NAMES[j].replace("Left", "")
        print(f"  {name:<16} {report.rest.lengths[j] * 100:6.1f} cm  "
              f"(spread {report.rest.length_spread[j] * 1000:.1f} mm over {report.rest.samples[j]} samples)")
    print("accuracy: BVH joints (forward kinematics of the file) against the take's Tracked joints, mm")
    print(f"  {'joint':<16} {'samples':>8} {'mean':>8} {'p95':>8} {'max':>8}")
    for name, n, mean, p95, mx in table:
        print(f"  {name:<16} {n:>8} {mean:>8.2f} {p95:>8.2f} {mx:>8.2f}")
    print(f"  largest error {report.max_error_mm:.2f} mm")
    return 0

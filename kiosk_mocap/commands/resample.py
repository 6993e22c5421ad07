"""kiosk-mocap resample: a take at another frame rate, bones kept at one length."""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

from ..errors import InputError
from ..formats.kinect_xml import read_take, write_take
from ..motion.resample import DEFAULT_METHOD, MAX_FPS, METHODS, resample_take
from .arguments import refuse_to_overwrite


def add_parser(subparsers, name):
    p = subparsers.add_parser(
        name, help="resample a take to another frame rate without changing bone lengths",
        description="Fix the take to one skeleton (median bone lengths), solve joint rotations, "
                    "evaluate them at the new rate by slerp or a cubic rotation spline, and "
                    "rebuild positions by forward kinematics. New frames between two source "
                    "frames are Inferred.")
    p.add_argument("take", help="the take, TAKE.xml")
    p.add_argument("--fps", type=float, required=True, help=f"the new frame rate (up to {MAX_FPS:g})")
    p.add_argument("-o", "--output", required=True, help="the resampled take to write, OUT.xml")
    p.add_argument("--method", choices=METHODS, default=DEFAULT_METHOD,
                   help="slerp, or spline (cubic Hermite rotations and root, default)")
    p.add_argument("--force", action="store_true", help="overwrite an existing output file")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    return p


def run(args: argparse.Namespace) -> int:
    out = Path(args.output)
    refuse_to_overwrite(out, args.force)
    if not (0 < args.fps <= MAX_FPS):
        raise InputError(f"--fps {args.fps:g} is out of range", hint=f"use a rate between 1 and {MAX_FPS:g}")
    take = read_take(args.take)
    resampled, report = resample_take(take, args.fps, args.method, source=os.fspath(args.take))
    write_take(resampled, out)
    fit = report.fit_summary()
    if args.json:
        print(json.dumps({"output": os.fspath(out), "frames_in": report.frames_in,
                          "frames_out": report.frames_out, "fps_in": report.fps_in, "fps": report.fps,
                          "method": report.method, "fixed_skeleton_error_mm": fit}, indent=2))
        return 0
    print(f"wrote {out}: {report.frames_out} frames at {report.fps:g} fps from {report.frames_in} "
          f"at {report.fps_in:.2f} fps ({report.method})")
    if fit["samples"]:
        print(f"one skeleton for every frame: Tracked joints moved by {fit['mean_mm']:.1f} mm on "
              f"average (95% within {fit['p95_mm']:.1f} mm, at most {fit['max_mm']:.1f} mm)")
    return 0

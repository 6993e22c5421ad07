"""kiosk-mocap fill: bridge short gaps where a joint was not seen, from the frames around them."""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

from ..errors import InputError
from ..formats.kinect_xml import read_take, write_take
from ..motion.rest_pose import check_take
from ..motion.fill import DEFAULT_MAX_GAP, DEFAULT_METHOD, METHODS, fill_gaps
from ..skeleton import JOINT_NAMES, Take
from .arguments import refuse_to_overwrite


def add_parser(subparsers, name):
    p = subparsers.add_parser(
        name, help="fill short gaps where joints were not tracked (filled samples become Inferred)",
        description="Fill runs of NotTracked frames of each joint (and Inferred ones with "
                    "--include-inferred) that last up to --max-gap seconds and have seen frames "
                    "on both sides. Filled samples become Inferred; longer gaps and gaps at the "
                    "start or end of the take stay as they were. The sidecar records what was "
                    "filled.")
    p.add_argument("take", help="the take, TAKE.xml")
    p.add_argument("-o", "--output", required=True, help="the filled take to write, OUT.xml")
    p.add_argument("--method", choices=METHODS, default=DEFAULT_METHOD,
                   help="nearest, linear, spline (cubic Hermite, default) or pchip")
    p.add_argument("--max-gap", type=float, default=DEFAULT_MAX_GAP, metavar="SECONDS",
                   help=f"longest gap to fill, seconds (default {DEFAULT_MAX_GAP:g})")
    p.add_argument("--include-inferred", action="store_true",
                   help="treat Inferred samples as gaps too (only Tracked ones are data)")
    p.add_argument("--force", action="store_true", help="overwrite an existing output file")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    return p


def run(args: argparse.Namespace) -> int:
    out = Path(args.output)
    refuse_to_overwrite(out, args.force)
    if not (args.max_gap >= 0):
        raise InputError(f"--max-gap {args.max_gap} must be >= 0 seconds")
    take = read_take(args.take)
    check_take(take, os.fspath(args.take), every_joint=False)
    result = fill_gaps(take.times, take.positions, take.states, args.method, args.max_gap,
                       args.include_inferred)
    summary = result.summary()
    meta = dict(take.meta)
    meta.pop("dropped_frames", None)
    meta["filled"] = summary
    write_take(Take(take.times, result.positions, result.states, meta), out)
    if args.json:
        print(json.dumps({"output": os.fspath(out), **summary}, indent=2))
        return 0
    print(f"wrote {out}: {len(take)} frames; filled {summary['gaps_filled']} gaps "
          f"({summary['samples_filled']} joint samples, now Inferred) by {args.method}")
    if summary["gaps_too_long"] or summary["gaps_at_ends"]:
        print(f"left as they were: {summary['gaps_too_long']} gaps longer than {args.max_gap:g} s, "
              f"{summary['gaps_at_ends']} at the start or end of the take")
    for j, count in enumerate(summary["samples_filled_per_joint"]):
        if count:
            print(f"  {JOINT_NAMES[j]:<16} {count:>7} samples")
    return 0

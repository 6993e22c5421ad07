"""kiosk-mocap interpolate: join takes one after another with transitions between them."""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

from ..errors import InputError
from ..formats.kinect_xml import read_take, write_take
from ..motion import transition as tr
from ..motion.quality import measure
from .arguments import refuse_to_overwrite


def transition_length(text: str):
    if text == "auto":
        return text
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number of seconds or auto") from None
    if not (value >= 0 and value < float("inf")):
        raise argparse.ArgumentTypeError(f"{text!r} must be >= 0 seconds")
    return value


def add_parser(subparsers, name):
    p = subparsers.add_parser(
        name, help="join takes with transitions between them (thesis, linear, slerp, spline)",
        description="Play takes one after another with made-up frames (Inferred) carrying the "
                    "body from the last pose of one take to the first pose of the next. The "
                    "sidecar lists which frames are synthetic and which take each real run came "
                    "from. Methods: thesis (the thesis's repeated Vector3.Lerp, the baseline), "
                    "linear (joint positions, ease weight), slerp (joint rotations of a fixed "
                    "skeleton, default) and spline (rotations with the motion's velocity kept at "
                    "both ends).")
    p.add_argument("takes", nargs="+", metavar="TAKE", help="two or more takes, in order")
    p.add_argument("-o", "--output", required=True, help="the joined take to write, JOINED.xml")
    p.add_argument("--method", choices=tr.METHODS, default=tr.DEFAULT_METHOD,
                   help=f"how transitions are made (default {tr.DEFAULT_METHOD})")
    p.add_argument("--transition", type=transition_length, default="auto", metavar="SECONDS|auto",
                   help=f"transition length; auto (default) from the pose distance and the body's "
                        f"speed, {tr.AUTO_MIN:g}-{tr.AUTO_MAX:g} s (not for thesis)")
    p.add_argument("--no-align", dest="align", action="store_false",
                   help="play each take where it was recorded (default: turned about the vertical "
                        "and moved along the floor to meet the previous take's last pose; thesis "
                        "never aligns)")
    p.add_argument("--step", type=float, default=tr.THESIS_STEP,
                   help=f"thesis: the Lerp amount per frame (default {tr.THESIS_STEP:g})")
    p.add_argument("--tolerance", type=float, default=tr.THESIS_TOLERANCE, metavar="METRES",
                   help=f"thesis: every joint this close ends the transition "
                        f"(default {tr.THESIS_TOLERANCE:g} m), at most {tr.THESIS_MAX_FRAMES} frames")
    p.add_argument("--keep-ends", action="store_true",
                   help="keep every frame at the seams (default but for thesis: frames at a seam where the "
                        "sensor had lost the person, nobody seen or a torso bone more than "
                        f"{tr.LOST_TRACK_TOLERANCE * 100:.0f}%% off its length in the take, are left out)")
    p.add_argument("--force", action="store_true", help="overwrite an existing output file")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    return p


def run(args: argparse.Namespace) -> int:
    out = Path(args.output)
    refuse_to_overwrite(out, args.force)
    if len(args.takes) < 2:
        raise InputError("give at least two takes to join")
    names = [os.fspath(t) for t in args.takes]
    takes = [read_take(t) for t in names]
    result = tr.join_takes(takes, [os.path.basename(n) for n in names], method=args.method,
                           transition=args.transition, align=args.align, step=args.step,
                           tolerance=args.tolerance, keep_ends=args.keep_ends)
    write_take(result.take, out)
    quality = measure(result.take)
    if args.json:
        print(json.dumps({"output": os.fspath(out), "frames": len(result.take),
                          "ranges": result.take.meta["ranges"],
                          "transition_bone_change_max_m": quality["transition_bone_change_max_m"],
                          "seams": quality["seams"],
                          "real_velocity_change_p95_ms": quality["real_velocity_change_p95_ms"]},
                         indent=2))
        return 0
    print(f"wrote {out}: {len(result.take)} frames, {result.take.duration:.2f} s, "
          f"{len(takes)} takes joined by {args.method}")
    changes = {t["first"]: t for t in quality["transitions"]}
    seams = {s["frame"]: s for s in quality["seams"]}
    for r in result.take.meta["ranges"]:
        span = f"frames {r['first']:>7}-{r['last']:<7}"
        if r["kind"] == "real":
            align = r.get("alignment")
            moved = (f"  turned {align['yaw_deg']:+.1f} deg, moved "
                     + " ".join(f"{v:+.2f}" for v in align["translation_m"]) + " m") if align else ""
            left_out = r.get("lost_track_frames_left_out")
            lost = (f"  (frames {r['source_frames'][0]}-{r['source_frames'][1]}; lost track: "
                    f"{left_out[0]} left out at the start, {left_out[1]} at the end)") if left_out else ""
            print(f"  {span} {r['source']}{moved}{lost}")
        else:
            change = changes.get(r["first"], {}).get("max_change_m", 0.0)
            enter, leave = seams.get(r["first"], {}), seams.get(r["last"] + 1, {})
            print(f"  {span} transition ({r['last'] - r['first'] + 1} frames, {r['duration_s']:.2f} s, "
                  f"poses {r['pose_distance_m'] * 100:.0f} cm apart): bones change by at most "
                  f"{change * 1000:.3g} mm; velocity change at the seams "
                  f"{_fmt(enter.get('velocity_change_mean_ms'))} entering, "
                  f"{_fmt(leave.get('velocity_change_mean_ms'))} leaving")
    print(f"  (velocity change: frame to frame across the seam, m/s, mean over joints; the real "
          f"frames' 95th percentile is {_fmt(quality['real_velocity_change_p95_ms'])})")
    return 0


def _fmt(value) -> str:
    return "-" if value is None else f"{value:.2f}"

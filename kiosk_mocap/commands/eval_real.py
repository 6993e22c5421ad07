"""kiosk-mocap eval-real: measure the skeleton tracker on real depth against the Kinect SDK.

RECORDINGS are `.npz` files (or folders of them) of real Kinect v1 depth with the skeleton
the Kinect SDK tracked for the same frames, in UTD-MHAD's layout (`aAA_sS_tT.npz`: depth_mm,
joints_m, fx, fy, cx, cy; S, the person, keeps people apart). Each is tracked from its first
frame (--lead-in none: the person in view when tracking starts), after half a second of
empty depth (empty), or both (default, each measured apart); --cut-at-hips blanks every row
below the SDK's hips (a desk, or the bottom of the image): the legs are then out of view.

The SDK defines its joints its own way (its Spine lies behind the body's surface, its hips
nearer HipCenter), so an offset per joint is learned on half the people and measured on the
other half, and the other way round (--calibration camera, the default: constant in the
camera's axes; bone: linear in the joint's bone from its parent, which also takes out what
the fit gets wrong the same way for everyone; body: constant in the body's axes, from our
skeleton; none; several, comma-separated, score the same tracked frames each way). Printed
per joint: the share within 10 cm of the SDK's joint, how often a joint in view was given
(Tracked or Inferred), how often a Tracked one was within 10 cm.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ..errors import InputError
from .arguments import whole_number

LEAD_IN_FRAMES = {"empty": 15, "none": 0}
CALIBRATIONS = ("bone", "camera", "body", "none")


def add_parser(subparsers, name):
    p = subparsers.add_parser(
        name, help="measure the skeleton tracker on real depth against the Kinect SDK's skeleton",
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("recordings", nargs="+", metavar="RECORDING",
                   help=".npz recordings of depth with the SDK's joints, or folders of them")
    p.add_argument("--lead-in", choices=("empty", "none", "both"), default="both",
                   help="none: tracked from the first frame; empty: after half a second of "
                        "empty depth; both (default)")
    p.add_argument("--cut-at-hips", action="store_true",
                   help="blank every row below the SDK's hips (the legs out of view)")
    p.add_argument("--calibration", type=_calibrations, default=["camera"], metavar="C[,C...]",
                   help="the per-joint offset learned on the other people: camera (default), "
                        "bone, body or none; several, comma-separated, each apart")
    p.add_argument("--every", type=whole_number(1), default=1, metavar="N",
                   help="only every Nth recording (in name order)")
    p.add_argument("--frames", type=whole_number(1), default=None, metavar="N",
                   help="only the first N frames of each recording")
    p.add_argument("--model", default=None, metavar="M", help="a model file (default: shipped)")
    p.add_argument("--json", action="store_true", help="print the figures as JSON")
    return p


def _calibrations(text: str) -> list[str]:
    names = [t.strip() for t in text.split(",") if t.strip()]
    bad = [n for n in names if n not in CALIBRATIONS]
    if bad or not names:
        raise argparse.ArgumentTypeError(
            f"no calibration {', '.join(bad) or repr(text)}; choose from {', '.join(CALIBRATIONS)}")
    return list(dict.fromkeys(names))


def _recordings(paths: list[str]) -> list[Path]:
    out = []
    for text in paths:
        path = Path(text)
        if path.is_dir():
            found = sorted(path.glob("*.npz"))
            if not found:
                raise InputError(f"{path} holds no .npz recordings")
            out += found
        elif path.is_file():
            out.append(path)
        else:
            raise InputError(f"{path} does not exist", hint="give .npz recordings or folders of them")
    return out


def run(args: argparse.Namespace) -> int:
    from ..tracking import real_depth as rd
    from ..tracking.model import TrackerModel

    paths = _recordings(args.recordings)[::args.every]
    model = TrackerModel.load(args.model)
    recordings = [rd.Recording.load(p) for p in paths]
    folds = rd.two_folds({r.subject for r in recordings})
    lead_ins = ["empty", "none"] if args.lead_in == "both" else [args.lead_in]
    by_calibration = {c: {} for c in args.calibration}
    for lead_in in lead_ins:
        runs = [rd.track(r, model, LEAD_IN_FRAMES[lead_in], args.cut_at_hips, args.frames)
                for r in recordings]
        for c in args.calibration:
            by_calibration[c][lead_in] = rd.cross_subject(runs, folds, c).report()
    one = len(args.calibration) == 1
    calibration = args.calibration[0] if one else args.calibration
    report = {"folds": [[sorted(a), sorted(b)] for a, b in folds],
              "settings": {"recordings": len(recordings), "lead_in": args.lead_in,
                           "cut_at_hips": args.cut_at_hips, "calibration": calibration,
                           "frames": args.frames, "model": args.model or "shipped"}}
    if one:
        report["by_lead_in"] = by_calibration[calibration]
    else:
        report["by_calibration"] = {c: {"by_lead_in": r} for c, r in by_calibration.items()}
    if args.json:
        json.dump(report, sys.stdout, indent=1)
        print()
        return 0
    for c, reports in by_calibration.items():
        for lead_in, r in reports.items():
            print("== after half a second of empty depth" if lead_in == "empty" else
                  "== the person in view from the first frame", end="")
            print(" ==" if one else f", calibration {c} ==")
            _print(r)
    return 0


def _pct(x):
    return "     -" if x is None else f"{100 * x:5.1f}%"


def _print(r: dict) -> None:
    print(f"{'joint':15s} {'<10cm':>7s} {'given':>7s} {'T<10cm':>7s}")
    for name, j in r["joints"].items():
        print(f"{name:15s} {_pct(j['within_10cm']):>7s} {_pct(j['given']):>7s} "
              f"{_pct(j['tracked_precision']):>7s}")
    print(f"all joints within 10 cm {_pct(r['all_within_10cm'])}, torso (HipCenter, Spine, "
          f"ShoulderCenter) {_pct(r['torso_within_10cm'])}, upper body "
          f"{_pct(r['upper_body_within_10cm'])}; a skeleton in {_pct(r['frames_with_skeleton'])} "
          f"of {r['frames']} frames")
    print(f"Tracked within 10 cm {_pct(r['tracked_precision'])}; of the joints within 10 cm, "
          f"reported Tracked {_pct(r['tracked_share_of_within'])}; joints out of view given "
          f"{_pct(r['out_of_view_given'])}")

"""kiosk-mocap eval-tracker: measure the skeleton tracker on rendered motions.

Each motion is rendered with the synthetic performer at every combination of --distances,
--yaws and --bodies (Kinect noise on unless --noise none), with the empty room for half a
second first (the performer walks into a room the segmentation has seen empty), with the
performer in view from the first frame (a service that restarts or boots with someone at the
kiosk), or both (--lead-in, both by default, each measured apart); the tracker runs on every
frame and is scored against
the true joints on the frames where the performer's HipCenter is within --score-range metres
of the sensor. Printed per joint: the share of frames within 10 cm of the truth (raw fit and
smoothed), the mean error, how often the joint was Tracked and how often a Tracked joint was
really within 10 cm; overall, the median time per frame of the whole tracker and of the
segmentation alone (the same frames, the same process); and, where the top of the image cut
the performer off in some frames (a tall person near a level sensor), the shares within 10 cm
of those frames and of the others apart. NotTracked counts as a miss.
"""

from __future__ import annotations

import argparse
import json
import sys

from ..errors import InputError
from .arguments import finite_number, positive_number, whole_number


def _floats(kind):
    def parse(text):
        try:
            return [kind(t) for t in text.split(",") if t.strip()]
        except argparse.ArgumentTypeError:
            raise
    return parse


def _bodies(text):
    out = []
    for t in text.split(","):
        t = t.strip()
        if t == "average":
            out.append(t)
        else:
            try:
                out.append(int(t))
            except ValueError:
                raise argparse.ArgumentTypeError(f"'average' or whole-number seeds, not {t!r}")
    if not out:
        raise argparse.ArgumentTypeError("no bodies given")
    return out


def add_parser(subparsers, name):
    p = subparsers.add_parser(
        name, help="measure the skeleton tracker against rendered ground truth",
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("motions", nargs="+", metavar="MOTION", help="BVH files or Kinect XML takes")
    p.add_argument("--distances", type=_floats(positive_number), default=[2.0, 2.5, 3.0],
                   metavar="M,M,...", help="performer distances, metres (2,2.5,3)")
    p.add_argument("--yaws", type=_floats(finite_number), default=[-45.0, 0.0, 45.0],
                   metavar="DEG,...", help="headings, degrees; 0 faces the sensor (-45,0,45)")
    p.add_argument("--bodies", type=_bodies, default=[11, 12], metavar="SEED,...",
                   help="body seeds or 'average' (11,12)")
    p.add_argument("--sensor-height", type=positive_number, default=0.8, metavar="M",
                   help="lens height above the floor (0.8)")
    p.add_argument("--tilt", type=finite_number, default=0.0, metavar="DEG",
                   help="sensor pitch, up positive (0): to measure a set-up that keeps tall "
                        "people whole in the view")
    p.add_argument("--noise", choices=("kinect", "none"), default="kinect")
    p.add_argument("--score-range", type=_floats(positive_number), default=[1.5, 3.5],
                   metavar="NEAR,FAR", help="score frames with the performer this far away (1.5,3.5)")
    p.add_argument("--frames", type=whole_number(1, 10 ** 6), default=None, metavar="N",
                   help="only the first N frames of each motion")
    p.add_argument("--model", default=None, metavar="M", help="a model file (default: shipped)")
    p.add_argument("--smoothing", default="default", metavar="PRESET|none")
    p.add_argument("--width", type=int, choices=(320, 640), default=320,
                   help="render at 320x240 (default) or 640x480 (tracked at 320x240 either way)")
    p.add_argument("--lead-in", choices=("empty", "none", "both"), default="both",
                   help="empty: the empty room for half a second first; none: the performer "
                        "in view from the first frame; both (default): each, measured apart")
    p.add_argument("--frame-gaps", type=whole_number(1, 10), default=1, metavar="MAX",
                   help="track frames 1 to MAX sensor periods apart at random, told when each "
                        "was taken, as a busy service does (default 1: every frame)")
    p.add_argument("--json", action="store_true", help="print the figures as JSON")
    return p


def run(args: argparse.Namespace) -> int:
    from ..body.motion import Motion
    from ..tracking.evaluation import Tally, cases_grid, evaluate_case
    from ..tracking.model import TrackerModel
    from ..tracking.tracker import smoothing_parameters

    if len(args.score_range) != 2 or args.score_range[0] >= args.score_range[1]:
        raise InputError("--score-range takes NEAR,FAR with NEAR < FAR")
    if not args.distances or not args.yaws:
        raise InputError("give at least one distance and one heading")
    smoothing_parameters(args.smoothing)
    model = TrackerModel.load(args.model)
    motions = [(m, Motion.load(m)) for m in args.motions]
    cases = cases_grid(args.distances, args.yaws, args.bodies, args.noise == "kinect",
                       sensor_height=args.sensor_height, tilt_deg=args.tilt)
    lead_ins = ["empty", "none"] if args.lead_in == "both" else [args.lead_in]
    reports = {}
    for lead_in in lead_ins:
        total = Tally()
        per_case = []
        for path, motion in motions:
            for case in cases:
                t = evaluate_case(motion, case, model, width=args.width, frames=args.frames,
                                  lead_in=LEAD_IN_FRAMES[lead_in], smoothing=args.smoothing,
                                  score_range=tuple(args.score_range),
                                  frame_gaps=args.frame_gaps)
                total.merge(t)
                r = t.report()
                per_case.append({"motion": str(path), "distance": case.distance,
                                 "yaw_deg": case.yaw_deg, "body": case.body,
                                 "scored_frames": r["frames"],
                                 "all_within_10cm": r["all_within_10cm"],
                                 "tracked_precision": r["tracked_precision"]})
        reports[lead_in] = total.report() | {"cases": per_case}
    if reports[lead_ins[0]]["frames"] == 0:
        raise InputError("no frame had the performer within the score range",
                         hint="widen --score-range or change --distances")
    # the figures at the top are the first lead-in's; every lead-in's under by_lead_in
    report = dict(reports[lead_ins[0]])
    report["by_lead_in"] = reports
    report["settings"] = {"distances": args.distances, "yaws": args.yaws,
                          "bodies": args.bodies, "noise": args.noise,
                          "sensor_height": args.sensor_height, "tilt_deg": args.tilt,
                          "score_range": args.score_range, "width": args.width,
                          "smoothing": args.smoothing, "lead_in": args.lead_in,
                          "frame_gaps": args.frame_gaps, "model": args.model or "shipped"}
    if args.json:
        json.dump(report, sys.stdout, indent=1)
        print()
        return 0
    for lead_in, r in reports.items():
        print(LEAD_IN_TITLES[lead_in])
        _print(r)
    if len(reports) == 2:
        walk_in, in_view = (reports[k]["all_within_10cm"] for k in ("empty", "none"))
        print(f"all joints within 10 cm: walked into an empty room {_pct(walk_in)}, in view "
              f"from the first frame {_pct(in_view)}")
    return 0


LEAD_IN_FRAMES = {"empty": 15, "none": 0}
LEAD_IN_TITLES = {"empty": "== the empty room for half a second first ==",
                  "none": "== the performer in view from the first frame =="}


def _pct(x):
    return "   -" if x is None else f"{100 * x:5.1f}%"


def _print(r: dict) -> None:
    print(f"{'joint':15s} {'<10cm':>7s} {'smooth':>7s} {'mean err':>9s} {'tracked':>8s} "
          f"{'T<10cm':>7s}")
    for name, j in r["joints"].items():
        me = "     -" if j["mean_error_m"] is None else f"{100 * j['mean_error_m']:6.1f} cm"
        print(f"{name:15s} {_pct(j['within_10cm']):>7s} {_pct(j['within_10cm_smoothed']):>7s} "
              f"{me:>9s} {_pct(j['tracked_share']):>8s} {_pct(j['tracked_precision']):>7s}")
    print(f"all joints within 10 cm: {_pct(r['all_within_10cm'])} (smoothed "
          f"{_pct(r['all_within_10cm_smoothed'])}); Tracked within 10 cm: "
          f"{_pct(r['tracked_precision'])}; scored frames {r['frames']}")
    print(f"of the joints within 10 cm, reported Tracked: {_pct(r['tracked_share_of_within'])}")
    print("torso within 10 cm by distance: " + ", ".join(
        f"{span} m {_pct(share).strip()}" for span, share in r["torso_within_10cm_by_distance"].items()))
    cut, whole = r["cut_at_top"], r["not_cut_at_top"]
    if cut["frames"]:
        print(f"the top of the view cut the performer off in {cut['frames']} of {r['frames']} "
              f"frames: all joints within 10 cm {_pct(cut['all_within_10cm'])} there "
              f"({_pct(whole['all_within_10cm'])} in the others), HipCenter "
              f"{_pct(cut['HipCenter_within_10cm'])} ({_pct(whole['HipCenter_within_10cm'])})")
    print(f"median time per frame: tracker {r['median_track_ms']} ms, segmentation alone "
          f"{r['median_segment_ms']} ms")

"""kiosk-mocap track: track a fakenect depth recording offline into a Kinect XML take.

Reads DEPTH_DIR (a fakenect recording: ours or libfreenect's), runs the skeleton tracker on
every depth frame (segmentation, body-part forest, joint proposals, skeleton fit, the SDK's
joint filter) and writes TAKE.xml (+ its JSON sidecar) with the 20 joints and their tracking
states per frame. --smoothing picks the joint filter: default (the SDK's defaults), none, or
a named preset; --raw-output also writes the unsmoothed skeletons as a second take. Frame
times come from the recording's wall-clock times. The take appears whole or not at all.
--budget-ms N keeps each frame near N milliseconds of tracking, as the capture service
does: while frames take longer the tracker classifies fewer pixels and runs fewer
mean-shift seeds, some accuracy for time, and goes back up when they fit again.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..formats.fakenect import FakenectReader
from ..sensor.depth import FALLBACK_CALIBRATION, intrinsics_from_calibration, raw_to_mm, raw_to_mm_table
from ..skeleton import JOINT_COUNT, Take
from ..tracking.smoothing import PRESETS


def add_parser(subparsers, name):
    p = subparsers.add_parser(
        name, help="track a fakenect depth recording into a take (20 joints with states)",
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("depth_dir", metavar="DEPTH_DIR", help="a fakenect recording folder")
    p.add_argument("-o", "--output", required=True, metavar="TAKE.xml",
                   help="the take to write (Kinect XML, with a JSON sidecar)")
    p.add_argument("--model", default=None, metavar="M",
                   help="a tracker model from train-tracker (default: the shipped one)")
    p.add_argument("--smoothing", default="default", metavar="|".join(["default", "none"] +
                                                                        [k for k in PRESETS if k != "default"]),
                   help="the joint filter: default, none, or a preset name")
    p.add_argument("--raw-output", default=None, metavar="RAW.xml",
                   help="also write the unsmoothed skeletons as a take")
    p.add_argument("--budget-ms", type=float, default=0.0, metavar="N",
                   help="milliseconds of tracking a frame may take; over it, fewer pixels "
                        "and mean-shift seeds (default 0: no budget, full work every frame)")
    return p


def _check_output(path: Path) -> None:
    if path.is_dir():
        raise InputError("is a folder; give the take's file name", path)
    if not path.resolve().parent.is_dir():
        raise InputError(f"the folder {path.resolve().parent} does not exist", path)


def run(args: argparse.Namespace) -> int:
    from ..formats.kinect_xml import write_take
    from ..tracking.model import TrackerModel
    from ..tracking.tracker import Tracker, smoothing_parameters

    out = Path(args.output)
    _check_output(out)
    if args.raw_output is not None:
        _check_output(Path(args.raw_output))
    params = smoothing_parameters(args.smoothing)
    budget = args.budget_ms
    if not (0 <= budget <= 1000):
        raise InputError(f"--budget-ms {budget:g}: give 0 (no budget) or milliseconds up "
                         "to 1000, e.g. 12")
    src = Path(args.depth_dir)
    if not src.is_dir():
        raise InputError("is not a folder (a fakenect recording is a folder with INDEX.txt)", src)
    reader = FakenectReader(src)
    model = TrackerModel.load(args.model)
    cal = reader.calibration or FALLBACK_CALIBRATION
    table = raw_to_mm_table(cal)
    tracker = Tracker(intrinsics_from_calibration(cal), model, smoothing=params,
                      budget_ms=budget)
    n = len(reader)
    times = np.array([e.walltime for e in reader.depth_entries], np.float64)
    times = times - times[0]
    if np.any(np.diff(times) < 0):
        times = np.arange(n) / 30.0
    smooth = np.zeros((n, JOINT_COUNT, 3))
    raw = np.zeros((n, JOINT_COUNT, 3))
    states = np.zeros((n, JOINT_COUNT), np.uint8)
    for k, (_, frame) in enumerate(reader.depth_frames()):
        t = tracker.update(raw_to_mm(frame, table))
        smooth[k] = np.nan_to_num(t.smoothed)
        raw[k] = np.nan_to_num(t.positions)
        states[k] = t.states
    meta = {"source": os.path.basename(os.path.normpath(os.fspath(src))),
            "tracker": {"model": os.path.basename(os.fspath(args.model)) if args.model else
                        "shipped", "smoothing": args.smoothing,
                        "trained_on": model.meta.get("trained_on")}}
    write_take(Take(times, smooth, states, dict(meta)), out)
    if args.raw_output is not None:
        raw_meta = dict(meta)
        raw_meta["tracker"] = dict(meta["tracker"], smoothing="none (raw)")
        write_take(Take(times, raw, states, raw_meta), Path(args.raw_output))
    tracked = (states == 2).mean() if n else 0.0
    seen = (states.max(axis=1) > 0).sum()
    print(f"wrote {out}: {n} frames, a skeleton in {seen}, {100 * tracked:.0f}% of joints "
          f"Tracked", file=sys.stdout)
    if tracker.budget is not None:
        b = tracker.budget
        print(f"budget {budget:g} ms: {b.over} of {n} frames ran over it; "
              f"{b.reduced} frames tracked with fewer pixels or seeds", file=sys.stdout)
    return 0

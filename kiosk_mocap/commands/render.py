"""kiosk-mocap render: a synthetic Kinect recording of a motion performed by a rendered body.

Writes DIR as a fakenect recording (INDEX.txt, d-*.pgm raw disparity, a-*.dump accelerometer,
device.json) with the ground truth beside it: truth.xml (+ truth.json), the performer's 20
joints in camera space, every joint Tracked, one frame per depth frame at 30 Hz; with
--parts, parts/ holds per depth frame an 8-bit PGM of body-part labels and one of player
numbers (0 = none; 1 = the performer, 2.. = further people), both only where the depth has a
reading. Everything appears at once when it is complete, or not at all.
"""

from __future__ import annotations

import argparse
import math
import os
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np

from ..body.motion import FRAME_RATE, Motion, truth_take
from ..body.parts import PART_NAMES
from ..body.stage import StageOptions, build_sequence, check_view
from ..errors import InputError
from .arguments import finite_number, positive_number, whole_number
from ..formats.fakenect import FakenectWriter
from ..sensor.protocol import COUNTS_PER_G, TIMESTAMP_HZ
from ..sensor.state import TiltState

ACCEL_EVERY = 10


def _body(text: str) -> str:
    if text == "average":
        return text
    try:
        int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'average' or a whole-number seed, not {text!r}") from None
    return text


def _wall(text: str):
    if text in ("auto", "none"):
        return None if text == "none" else "auto"
    return positive_number(text)


def add_parser(subparsers, name):
    p = subparsers.add_parser(
        name, help="render a motion as a synthetic Kinect depth recording with ground truth",
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("motion", metavar="MOTION", help="a BVH file or a Kinect XML take")
    p.add_argument("-o", "--output", required=True, metavar="DIR",
                   help="new folder for the recording (must not exist or be empty)")
    p.add_argument("--distance", type=positive_number, default=2.5, metavar="M",
                   help="metres from the sensor to the performer's average position (2.5)")
    p.add_argument("--yaw", type=finite_number, default=0.0, metavar="DEG",
                   help="turn the performer about the vertical; positive to their left (0: as "
                        "the motion faces, a BVH clip faces the sensor)")
    p.add_argument("--sensor-height", type=positive_number, default=0.8, metavar="M",
                   help="lens height above the floor (0.8)")
    p.add_argument("--tilt", type=finite_number, default=0.0, metavar="DEG",
                   help="sensor pitch, up positive (0)")
    p.add_argument("--body", type=_body, default="average", metavar="SEED|average",
                   help="the performer's body: 'average' (1.70 m) or a seed for a random one")
    p.add_argument("--noise", choices=("kinect", "none"), default="kinect",
                   help="the Kinect noise model, or ideal depth (range and disparity steps only)")
    p.add_argument("--people", type=whole_number(0, 6), default=1, metavar="N",
                   help="people in the scene: the performer and N-1 more (0: an empty room)")
    p.add_argument("--boxes", type=whole_number(0, 12), default=0, metavar="N",
                   help="boxes of furniture placed off everyone's path (0)")
    p.add_argument("--wall", type=_wall, default="auto", metavar="M|auto|none",
                   help="distance of the back wall (auto: 0.5 m behind the farthest anyone gets)")
    p.add_argument("--parts", action="store_true",
                   help="also write body-part and player label images (parts/)")
    p.add_argument("--seed", type=whole_number(0, 2 ** 31 - 1), default=0, metavar="S",
                   help="seed for the noise, the further people and the furniture (0)")
    p.add_argument("--frames", type=whole_number(1, 10 ** 7), default=None, metavar="N",
                   help="render only the first N frames")
    return p


def _pgm8(array: np.ndarray) -> bytes:
    h, w = array.shape
    return f"P5 {w} {h} 255\n".encode("ascii") + np.ascontiguousarray(array, np.uint8).tobytes()


def run(args: argparse.Namespace) -> int:
    out = Path(args.output)
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise InputError("already exists and is not empty", out,
                         hint="choose a new folder name; recordings are never overwritten")
    parent = out.resolve().parent
    if not parent.is_dir():
        raise InputError(f"the folder {parent} does not exist", out,
                         hint="create it first or choose another output path")
    motion = Motion.load(args.motion)
    options = StageOptions(distance=args.distance, yaw_deg=args.yaw,
                           sensor_height=args.sensor_height, tilt_deg=args.tilt, body=args.body,
                           people=args.people, boxes=args.boxes, wall=args.wall,
                           noise=args.noise == "kinect", seed=args.seed, width=640)
    seq = build_sequence(motion, options)
    if args.frames is not None:
        seq.frame_count = min(seq.frame_count, args.frames)
    if seq.performers:
        view = check_view(seq)
        if view.wholly_out:
            first, last = view.wholly_out[0], view.wholly_out[-1]
            raise InputError(
                f"the performer is outside the sensor's view in {len(view.wholly_out)} of "
                f"{view.frames} frames (first {first / FRAME_RATE:.2f} s, last "
                f"{last / FRAME_RATE:.2f} s): no joint inside the image between 0.5 and 4.5 m",
                args.motion,
                hint="move them with --distance or --yaw, or aim the sensor with "
                     "--sensor-height and --tilt; --frames renders only the start")
        if view.partly_out:
            print(f"note: in {view.partly_out} of {view.frames} frames some joints are outside "
                  f"the view (truth.xml still marks every joint Tracked)", file=sys.stderr)

    stage = Path(tempfile.mkdtemp(prefix="." + out.name + ".", suffix=".part", dir=parent))
    try:
        _write(seq, args, stage / "rec", motion, options)
        if out.is_dir():
            out.rmdir()
        os.replace(stage / "rec", out)
    finally:
        shutil.rmtree(stage, ignore_errors=True)
    people = f", {len(seq.performers)} people" if len(seq.performers) != 1 else ""
    print(f"wrote {out}: {seq.frame_count} frames ({seq.frame_count / FRAME_RATE:.2f} s) at "
          f"640x480{people}, noise {args.noise}, truth.xml{' and parts/' if args.parts else ''}")
    return 0


def _write(seq, args, folder: Path, motion: Motion, options: StageOptions) -> None:
    cam = seq.camera
    up = cam.rotation[1]
    pitch = math.radians(cam.tilt_deg)
    accel = TiltState(0, int(round(COUNTS_PER_G * math.cos(pitch))),
                      int(round(COUNTS_PER_G * math.sin(pitch))),
                      int(np.clip(round(2 * cam.tilt_deg), -62, 62)), 0)
    times = np.arange(seq.frame_count) / FRAME_RATE
    truth = np.zeros((seq.frame_count, 20, 3))
    parts_dir_tmp = folder.parent / "parts"       # moved into the recording at the end
    lines = []
    if args.parts:
        parts_dir_tmp.mkdir()
    with FakenectWriter(folder, seq.calibration) as writer:
        for k in range(seq.frame_count):
            f = seq.frame(k)
            ts = (k * TIMESTAMP_HZ // int(FRAME_RATE)) & 0xFFFFFFFF
            name = writer.write_depth(f.raw, ts, walltime=times[k])
            if k % ACCEL_EVERY == 0:
                writer.write_tilt(accel, ts, walltime=times[k])
            if seq.performers:
                truth[k] = f.joints[0]
            if args.parts:
                tag = f"{k:06d}"
                (parts_dir_tmp / f"parts-{tag}.pgm").write_bytes(_pgm8(f.part))
                (parts_dir_tmp / f"players-{tag}.pgm").write_bytes(_pgm8(f.person))
                lines.append(f"{name} parts-{tag}.pgm players-{tag}.pgm\n")
        if args.parts:
            (parts_dir_tmp / "INDEX.txt").write_text("".join(lines), encoding="ascii")
            (parts_dir_tmp / "labels.txt").write_text(
                "".join(f"{i} {n}\n" for i, n in enumerate(PART_NAMES)), encoding="ascii")
    if args.parts:
        os.replace(parts_dir_tmp, folder / "parts")
    meta = {
        "source": os.path.basename(os.fspath(args.motion)),
        "renderer": "kiosk-mocap render",
        "gravity": [float(-v) + 0.0 for v in up],
        "render": {
            "distance_m": options.distance, "yaw_deg": options.yaw_deg,
            "sensor_height_m": options.sensor_height, "tilt_deg": options.tilt_deg,
            "noise": args.noise, "people": options.people, "boxes": len(seq.room.boxes),
            "wall_m": seq.room.wall, "seed": options.seed,
            "bodies": [p.shape.as_dict() for p in seq.performers],
            "motion_stature_m": round(motion.stature, 4),
        },
    }
    from ..formats.kinect_xml import write_take
    take = truth_take(times, truth if seq.performers else None, meta)
    write_take(take, folder / "truth.xml")

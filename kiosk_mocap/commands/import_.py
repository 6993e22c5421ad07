"""kiosk-mocap import: existing skeleton data (MSRC-12, UTKinect, BVH) to a Kinect XML take."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from ..errors import InputError
from .arguments import finite_number, positive_number, refuse_to_overwrite
from ..formats import bvh_import, detect, kinect_xml, msr_action3d, msrc12, ntu_skeleton, utkinect
from ..skeleton import Take

IMPORT_FORMATS = ("msrc12", "utkinect", "ntu", "msr-action3d", "bvh")


def add_parser(subparsers, name):
    p = subparsers.add_parser(
        name, help="import skeletons from MSRC-12, UTKinect, NTU RGB+D, MSR Action3D or BVH files as a take",
        description="Turn existing skeleton data into a Kinect take (XML and JSON sidecar). "
                    "MSRC-12 CSV, UTKinect and MSR Action3D text and NTU RGB+D .skeleton files (Kinect "
                    "v2, 25 joints mapped onto the 20) are Kinect skeletons already; a BVH clip is "
                    "posed by forward kinematics, its joints mapped to the 20 Kinect joints and "
                    "placed in front of a virtual sensor.")
    p.add_argument("source", metavar="SRC", help="the file to import")
    p.add_argument("-o", "--output", metavar="TAKE.xml",
                   help="take to write (default: SRC with the extension .xml)")
    p.add_argument("--format", choices=("auto",) + IMPORT_FORMATS, default="auto",
                   help="input format (default: recognised from the content)")
    p.add_argument("--distance", type=positive_number, metavar="M",
                   help=f"BVH: metres from the sensor to the performer's average position "
                        f"(default {bvh_import.DEFAULT_DISTANCE_M:g})")
    p.add_argument("--sensor-height", type=finite_number, metavar="M",
                   help=f"BVH: height of the sensor above the floor in metres "
                        f"(default {bvh_import.DEFAULT_SENSOR_HEIGHT_M:g})")
    p.add_argument("--units", choices=("auto",) + tuple(bvh_import.UNITS), default=None,
                   help="BVH: the file's length unit (default: auto, judged from the skeleton's "
                        "height; cmu = CMU mocap units of 1/0.45 inch)")
    p.add_argument("--fps", type=positive_number, metavar="N",
                   help=f"UTKinect: frames per second (default {utkinect.DEFAULT_FPS:g}); MSR Action3D "
                        f"(default {msr_action3d.DEFAULT_FPS:g}); "
                        f"BVH: overrides the file's Frame Time")
    p.add_argument("--force", action="store_true", help="overwrite an existing output file")
    return p


def run(args: argparse.Namespace) -> int:
    source = Path(args.source)
    output = Path(args.output) if args.output else source.with_suffix(".xml")
    refuse_to_overwrite(output, args.force)
    if output.exists() and source.exists() and os.path.samefile(source, output):
        raise InputError("the output would overwrite the file being imported", output)
    if not output.resolve().parent.is_dir():
        raise InputError(f"the output folder {output.resolve().parent} does not exist",
                         hint="create it first or choose another output path")
    fmt = detect.detect_format(source) if args.format == "auto" else args.format
    if fmt == "kinect-xml":
        raise InputError("this is a Kinect XML take already; there is nothing to import", source,
                         hint="use kiosk-mocap info or convert on it")
    _check_options(args, fmt)
    take = import_file(source, fmt, args)
    kinect_xml.write_take(take, output)
    print(f"wrote {output}: {len(take)} frames, {take.duration:.2f} s, {_rate(take)}")
    print(f"  from {source} ({fmt}{', detected' if args.format == 'auto' else ''}): "
          f"{_details(take, fmt)}")
    return 0


def import_file(source: Path, fmt: str, args: argparse.Namespace) -> Take:
    if fmt == "msrc12":
        return msrc12.read_msrc12(source)
    if fmt == "utkinect":
        return utkinect.read_utkinect(source, fps=args.fps or utkinect.DEFAULT_FPS)
    if fmt == "ntu":
        return ntu_skeleton.read_ntu_skeleton(source)
    if fmt == "msr-action3d":
        return msr_action3d.read_msr_action3d(source, fps=args.fps or msr_action3d.DEFAULT_FPS)
    options = {"units": args.units or "auto", "fps": args.fps}
    if args.distance is not None:
        options["distance"] = args.distance
    if args.sensor_height is not None:
        options["sensor_height"] = args.sensor_height
    return bvh_import.import_bvh(source, **options)


def _check_options(args: argparse.Namespace, fmt: str) -> None:
    """Options that do not apply to the input are refused rather than silently ignored."""
    if fmt != "bvh":
        given = [flag for flag, value in (("--distance", args.distance),
                                          ("--sensor-height", args.sensor_height),
                                          ("--units", args.units)) if value is not None]
        if given:
            raise InputError(f"{', '.join(given)} appl{'ies' if len(given) == 1 else 'y'} to BVH "
                             f"input only; this is {fmt}", args.source,
                             hint="only BVH needs placing: the other formats are in camera space already")
    if fmt in ("msrc12", "ntu") and args.fps is not None:
        raise InputError("--fps does not apply to " + ("MSRC-12: its rows carry their own times"
                                                      if fmt == "msrc12" else "NTU RGB+D: it is 30 fps"),
                         args.source)


def _rate(take: Take) -> str:
    fps = take.meta.get("fps")
    return f"{fps:.2f} fps" if fps else "rate unknown"


def _details(take: Take, fmt: str) -> str:
    meta = take.meta
    if fmt == "bvh":
        return (f"{meta['bvh_naming']} joint names, units {meta['units']}"
                f"{' (detected)' if meta['units_detected'] else ''}, skeleton "
                f"{meta['skeleton_height_m']:.2f} m tall, {meta['rest_frames_dropped']} rest "
                f"frame(s) dropped, placed {meta['placement']['distance_m']:g} m in front of a "
                f"sensor {meta['placement']['sensor_height_m']:g} m above the floor")
    parts = [f"{meta['leading_empty_frames_dropped']} leading frame(s) without a skeleton dropped",
             f"{meta['empty_frames']} frame(s) without a skeleton kept as NotTracked"]
    if fmt == "ntu":
        parts.append(f"Kinect v2 joints without a v1 joint dropped: {', '.join(meta['kinect_v2_joints_dropped'])}")
        if meta["bodies"] > 1:
            parts.append(f"{meta['bodies']} bodies, the one seen longest kept (id {meta['body_id']})")
    if fmt == "msr-action3d":
        parts.append(f"{meta['coordinates']} coordinates{' (detected)' if meta['coordinates_detected'] else ''}")
    if fmt == "utkinect" and meta["repeated_frames_dropped"]:
        parts.append(f"{meta['repeated_frames_dropped']} repeated frame index(es) dropped")
    return ", ".join(parts)

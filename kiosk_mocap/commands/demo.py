"""kiosk-mocap demo: the whole conversion path on bundled real recordings.

It imports a real optical motion-capture walk (CMU) and a real Kinect take (MSRC-12), writes
them as takes (thesis XML and JSON sidecar), shows what is in them, converts them to BVH for
MotionBuilder/Blender and prints how faithful the BVH is. No sensor is needed.
"""

from __future__ import annotations

import argparse
from importlib import resources
from pathlib import Path

import numpy as np

from ..convert import convert_take
from ..formats import bvh_import, kinect_xml, msrc12
from ..formats.bvh_write import PROFILES
from .info import take_summary

SAMPLES = (
    ("cmu-walk", "cmu_08_02_walk.bvh", "optical mocap (CMU subject 08, walking), seen by a sensor 2.5 m away"),
    ("kinect-gesture", "msrc12_P3_2_11A_p17.csv", "a real Kinect v1 skeleton take (MSRC-12, gesture 11)"),
)


def add_parser(subparsers, name):
    p = subparsers.add_parser(
        name, help="run the conversion path on bundled real recordings (no sensor needed)",
        description="Import a bundled optical mocap clip and a real Kinect take, write them as "
                    "takes, convert both to BVH in every profile, and report the accuracy.")
    p.add_argument("-o", "--output", default="kiosk-mocap-demo", metavar="DIR",
                   help="folder for the takes and BVH files (default: ./kiosk-mocap-demo)")
    return p


def _sample(filename: str) -> Path:
    return Path(str(resources.files("kiosk_mocap") / "data" / filename))


def run(args: argparse.Namespace) -> int:
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    print(f"kiosk-mocap demo: writing into {out}/")
    for stem, filename, what in SAMPLES:
        source = _sample(filename)
        take = bvh_import.import_bvh(source) if source.suffix == ".bvh" else msrc12.read_msrc12(source)
        xml = out / f"{stem}.xml"
        kinect_xml.write_take(take, xml)
        take = kinect_xml.read_take(xml)
        summary = take_summary(take)
        tracked = np.mean([s["tracked"] for s in summary["tracking"].values()])
        print(f"\n{stem}: {what}")
        print(f"  take {xml}: {summary['frames']} frames, {summary['duration_s']:.1f} s at "
              f"{summary['measured_fps']:.1f} fps, {tracked:.0%} of joints Tracked")
        for profile in PROFILES:
            bvh = out / f"{stem}.{profile}.bvh"
            report = convert_take(kinect_xml.read_take(xml), bvh, profile=profile)
            table = report.joint_error_table()
            worst = max(table, key=lambda row: row[3])
            print(f"  {profile:<8} {bvh}: {report.frames_out} frames at {report.fps:g} fps; "
                  f"joint error mean {np.mean([row[2] for row in table]):.1f} mm, "
                  f"worst p95 {worst[3]:.1f} mm ({worst[0]})")
    print("\nThe error is how far the BVH's joints are from the take's Tracked joints: what giving"
          "\neach bone one fixed length costs (Kinect bones change length from frame to frame)."
          "\nOpen the .bvh files in Blender (File > Import > Motion Capture) or MotionBuilder;"
          "\n`kiosk-mocap convert TAKE.xml` prints the full per-joint table.")
    return 0

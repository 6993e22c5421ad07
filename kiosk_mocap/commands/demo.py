"""kiosk-mocap demo: the whole path from sensor to BVH, with no Kinect needed.

First the capture: the virtual Kinect (the real USB protocol, byte for byte) streams depth of a
performer rendered from a real optical motion-capture walk (CMU); the skeleton tracker turns
each depth frame into 20 joints with tracking states, and the frames become a take (thesis
XML and JSON sidecar), scored against the walk it was rendered from. Then the conversion: that
take, the walk itself and a real Kinect take (MSRC-12) are converted to BVH for
MotionBuilder/Blender, and the demo prints how faithful each BVH is.
"""

from __future__ import annotations

import argparse
from importlib import resources
from pathlib import Path

import numpy as np

from ..convert import convert_take
from ..formats import bvh_import, kinect_xml, msrc12
from ..formats.bvh_write import PROFILES
from ..skeleton import TrackingState
from .info import take_summary

LIVE_STEM = "virtual-kinect"
SAMPLES = (
    ("cmu-walk", "cmu_08_02_walk.bvh", "optical mocap (CMU subject 08, walking), seen by a sensor 2.5 m away"),
    ("kinect-gesture", "msrc12_P3_2_11A_p17.csv", "a real Kinect v1 skeleton take (MSRC-12, gesture 11)"),
)


def add_parser(subparsers, name):
    p = subparsers.add_parser(
        name, help="run the conversion path on bundled real recordings (no sensor needed)",
        description="Track a performer streamed by the virtual Kinect into a take, import a "
                    "bundled optical mocap clip and a real Kinect take, convert all three to "
                    "BVH in every profile, and report the accuracy.")
    p.add_argument("-o", "--output", default="kiosk-mocap-demo", metavar="DIR",
                   help="folder for the takes and BVH files (default: ./kiosk-mocap-demo)")
    return p


def _sample(filename: str) -> Path:
    return Path(str(resources.files("kiosk_mocap") / "data" / filename))


def capture_live(xml: Path) -> None:
    """The virtual Kinect watching the bundled walk, tracked into the take `xml`."""
    from ..body.source import DEMO_MOTION, performer_source
    from ..capture import capture_take
    from ..sensor.kinect import Kinect
    from ..sensor.virtual import VirtualKinect, VirtualTransport
    from ..tracking.tracker import Tracker

    performer = performer_source(DEMO_MOTION, loop=False)
    walk = performer.sequences[0]
    # Not paced by the wall clock: the device sends the next frame as soon as one is read.
    transport = VirtualTransport(VirtualKinect(source=performer))
    with Kinect.open(transport) as kinect:
        take = capture_take(kinect, Tracker(kinect.intrinsics), performer.lead_in + walk.frame_count,
                            when_full="wait")
    kinect_xml.write_take(take, xml)
    truth = np.stack([walk.joints(i)[0] for i in range(walk.frame_count)])
    found = take.states[performer.lead_in:] != TrackingState.NOT_TRACKED
    error = np.linalg.norm(take.positions[performer.lead_in:] - truth, axis=-1)
    stream = take.meta["stream"]
    print(f"  {stream['frames']} depth frames over USB from a {take.meta['sensor']['model']} "
          f"(serial {take.meta['sensor']['serial']}, {stream['dropped_frames']} dropped), the "
          f"room empty in the first {performer.lead_in}")
    print(f"  against the walk it was rendered from: {found.mean():.0%} of joints found, "
          f"mean error {100 * error[found].mean():.1f} cm, {np.mean(found & (error <= 0.1)):.0%} "
          f"within 10 cm")


def run(args: argparse.Namespace) -> int:
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    print(f"kiosk-mocap demo: writing into {out}/")
    print(f"\n{LIVE_STEM}: the virtual Kinect (real USB protocol) streaming depth of a performer "
          f"rendered from the CMU walk 2.5 m away, tracked from depth by the skeleton tracker")
    capture_live(out / f"{LIVE_STEM}.xml")
    for stem, filename, what in ((LIVE_STEM, None, None),) + SAMPLES:
        xml = out / f"{stem}.xml"
        if filename is not None:
            source = _sample(filename)
            take = bvh_import.import_bvh(source) if source.suffix == ".bvh" else msrc12.read_msrc12(source)
            kinect_xml.write_take(take, xml)
            print(f"\n{stem}: {what}")
        summary = take_summary(kinect_xml.read_take(xml))
        tracked = np.mean([s["tracked"] for s in summary["tracking"].values()])
        print(f"  take {xml}: {summary['frames']} frames, {summary['duration_s']:.1f} s at "
              f"{summary['measured_fps']:.1f} fps, {tracked:.0%} of joints Tracked")
        for profile in PROFILES:
            bvh = out / f"{stem}.{profile}.bvh"
            report = convert_take(kinect_xml.read_take(xml), bvh, profile=profile)
            table = [row for row in report.joint_error_table() if row[1]]   # joints Tracked somewhere
            worst = max(table, key=lambda row: row[3])
            print(f"  {profile:<8} {bvh}: {report.frames_out} frames at {report.fps:g} fps; "
                  f"joint error mean {np.mean([row[2] for row in table]):.1f} mm, "
                  f"worst p95 {worst[3]:.1f} mm ({worst[0]})")
    print("\nThe error is how far the BVH's joints are from the take's Tracked joints: what giving"
          "\neach bone one fixed length costs (Kinect bones change length from frame to frame)."
          "\nOpen the .bvh files in Blender (File > Import > Motion Capture) or MotionBuilder;"
          "\n`kiosk-mocap convert TAKE.xml` prints the full per-joint table.")
    return 0

"""kiosk-mocap repair: close a take whose recorder was killed, keeping every complete frame."""

from __future__ import annotations

import argparse

from ..formats.kinect_xml import repair_take
from ..formats.sidecar import sidecar_path


def add_parser(subparsers, name):
    p = subparsers.add_parser(
        name, help="close a cut-off take (recorder killed, power lost), keeping its complete frames",
        description="Keep every complete frame of a take whose writer was killed, drop the "
                    "partial frame after them, close the XML document and rebuild the JSON "
                    "sidecar. The original is replaced only when the repaired take is valid; a "
                    "take that needs nothing is left as it is, so running it twice is safe.")
    p.add_argument("take", help="the take, TAKE.xml")
    return p


def run(args: argparse.Namespace) -> int:
    report = repair_take(args.take)
    if report.xml_rewritten:
        print(f"repaired {args.take}: kept {report.frames_kept} complete frames, dropped "
              f"{report.bytes_removed} bytes after the last one and closed the document")
    else:
        print(f"{args.take} needed no repair: {report.frames_kept} frames, the document is complete")
    if report.sidecar_note:
        print(f"  note: {report.sidecar_note}")
    if report.sidecar_written:
        print(f"  wrote the sidecar {sidecar_path(args.take)}")
    return 0

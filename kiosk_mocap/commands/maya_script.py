"""kiosk-mocap maya-script: write out the Maya script that imports takes (KinectXMLToMaya)."""

from __future__ import annotations

import argparse
import shutil
from pathlib import Path

from ..formats.atomic import atomic_output
from .arguments import refuse_to_overwrite

SCRIPT = Path(__file__).resolve().parents[1] / "handoff" / "maya" / "kinect_xml_to_maya.py"


def add_parser(subparsers, name):
    p = subparsers.add_parser(
        name, help="write the Maya script that imports takes as a keyed skeleton or spheres",
        description="Write KinectXMLToMaya for kiosk-mocap takes: run it in Maya's Script Editor "
                    "(a window: choose a take, a joint skeleton with HumanIK names or blue "
                    "spheres, Import) or as `mayapy SCRIPT [--spheres] TAKE.xml [OUT.ma]`. The "
                    "skeleton has the rest pose and rotations of `kiosk-mocap convert`'s BVH. It "
                    "needs only Maya's Python. To open a file instead, use "
                    "`kiosk-mocap convert TAKE.xml -o TAKE.ma`.")
    p.add_argument("-o", "--output", required=True, metavar="FILE", help="the script to write (.py)")
    p.add_argument("--force", action="store_true", help="overwrite an existing file")
    return p


def run(args: argparse.Namespace) -> int:
    out = Path(args.output)
    refuse_to_overwrite(out, args.force)
    with atomic_output(out, "wb") as stream, open(SCRIPT, "rb") as script:
        shutil.copyfileobj(script, stream)
    print(f"wrote {out}: in Maya, source it from the Script Editor, or run mayapy {out.name} [--spheres] TAKE.xml")
    return 0

"""kiosk-mocap verify-outputs: check published folders against their manifest.json."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..config import load_config
from ..errors import InputError
from ..jobs.commandline import add_common
from ..jobs.publish import MANIFEST, RESULTS, verify_folder
from ..jobs.settings import locations
from ..jobs.spool import Spool


def add_parser(subparsers, name):
    p = subparsers.add_parser(
        name, help="check published output folders against their manifests",
        description="DIR (default: the spool's outputs/) is one take's output folder "
                    "(outputs/DATE/ID) or any folder above "
                    "(outputs/, outputs/DATE): every folder with a manifest.json under it is "
                    "checked, file by file (present, size, SHA-256), and files the manifest "
                    "does not list are reported. Exit code 1 when anything is wrong.")
    p.add_argument("dir", nargs="?", help="the folder to check (default: the spool's outputs/)")
    add_common(p)
    return p


def run(args: argparse.Namespace) -> int:
    if args.dir is None:
        where = locations(load_config(args.config), args.spool)
        root = Spool(where.spool, where.shared).outputs
    else:
        root = Path(args.dir)
    if not root.is_dir():
        raise InputError("no such folder", root)
    folders = [root] if (root / MANIFEST).exists() else sorted(
        m.parent for m in root.rglob(MANIFEST)
        if not any(part.startswith(".") for part in m.relative_to(root).parts) and RESULTS not in m.parts)
    if not folders:
        raise InputError("no published folder (with a manifest.json) here", root,
                         hint="give outputs/ or a folder under it")
    bad = 0
    for folder in folders:
        problems = verify_folder(folder)
        if problems:
            bad += 1
            for problem in problems:
                print(f"FAIL {problem}")
        else:
            print(f"ok   {folder}")
    print(f"{len(folders) - bad} of {len(folders)} folders match their manifests")
    return 1 if bad else 0

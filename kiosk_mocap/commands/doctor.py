"""`kiosk-mocap doctor [--json]`: check this installation, one line a check, each ok, warn or
fail with what to do about it. Exit code 0 when nothing fails, 1 when something does.

Checks the sensor (a Kinect on USB, permissions on its device nodes, the udev rule, the gspca
driver, libusb), the config and the folders (spool, shared folder, state, free space), the
queue, a worker's heartbeat, the capture service on its socket, membership of the socket's
group, Blender and the clock. Run it as the user whose access matters (`sudo -u kiosk-mocap
kiosk-mocap doctor` for the services, plain for yourself over SSH).
"""

from __future__ import annotations

import argparse
import json
import sys

from ..doctor import FAIL, OK, WARN, Context, run_checks
from .arguments import add_location_arguments

MARKS = {OK: "ok  ", WARN: "warn", FAIL: "FAIL"}


def add_parser(subparsers, name: str) -> argparse.ArgumentParser:
    p = subparsers.add_parser(name, help="check the installation and say how to fix what is wrong",
                              description=__doc__,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--json", action="store_true", help="print the checks as one JSON object")
    add_location_arguments(p)
    return p


def run(args) -> int:
    context = Context.load(args.config, args.spool, args.socket)
    checks = run_checks(context)
    counts = {status: sum(c.status == status for c in checks) for status in (OK, WARN, FAIL)}
    if args.json:
        json.dump({"ok": counts[FAIL] == 0, "counts": counts, "user": context.user,
                   "checks": [c.as_dict() for c in checks]}, sys.stdout, indent=1)
        print()
    else:
        width = max(len(c.name) for c in checks)
        for check in checks:
            line = f"{MARKS[check.status]} {check.name:<{width}}  {check.message}"
            if check.fix and check.status != OK:
                line += f"; fix: {check.fix}"
            print(line)
        print(f"{counts[OK]} ok, {counts[WARN]} warnings, {counts[FAIL]} failed "
              f"(checked as {context.user})")
    return 1 if counts[FAIL] else 0

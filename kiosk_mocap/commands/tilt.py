"""`kiosk-mocap tilt DEGREES`: point the Kinect up or down (the motor allows +-31 degrees)."""

from __future__ import annotations

import argparse
import time

from ..errors import InputError
from ..sensor import protocol as P
from ..sensor.select import add_sensor_argument, choose_sensor
from .arguments import finite_number


def add_parser(subparsers, name: str) -> argparse.ArgumentParser:
    p = subparsers.add_parser(name, help="tilt the Kinect (degrees, + is up)",
                              description=__doc__)
    p.add_argument("degrees", type=finite_number, metavar="DEGREES",
                   help="angle from level, -31 to 31 (values beyond are clamped)")
    p.add_argument("--wait", type=float, default=3.0, metavar="SECONDS",
                   help="how long to wait for the motor to stop before reporting (default 3)")
    add_sensor_argument(p)
    return p


def run(args) -> int:
    if not 0 <= args.wait <= 30:
        raise InputError("--wait must be between 0 and 30 seconds")
    choice = choose_sensor(args.sensor)
    try:
        with choice.open() as kinect:
            angle = kinect.set_tilt(args.degrees)
            note = "" if angle == args.degrees else \
                f" (asked {args.degrees:g}, clamped to the motor's +-{P.TILT_LIMIT_DEG:g})"
            deadline = time.monotonic() + args.wait
            state = kinect.tilt_state()
            while state.status == P.TILT_STATUS_MOVING and time.monotonic() < deadline:
                time.sleep(0.1)
                state = kinect.tilt_state()
            gx, gy, gz = state.gravity
            print(f"{choice.description}: tilt set to {angle:g} degrees{note}; motor "
                  f"{state.status_name} at {state.tilt_degrees:g} degrees; gravity "
                  f"({gx:.2f}, {gy:.2f}, {gz:.2f}) m/s^2")
    finally:
        choice.close()
    return 0

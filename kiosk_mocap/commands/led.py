"""`kiosk-mocap led COLOUR`: set the Kinect's front LED."""

from __future__ import annotations

import argparse

from ..sensor import protocol as P
from ..sensor.select import add_sensor_argument, choose_sensor


def add_parser(subparsers, name: str) -> argparse.ArgumentParser:
    p = subparsers.add_parser(name, help="set the Kinect's LED", description=__doc__)
    p.add_argument("colour", choices=tuple(P.LED_COLOURS), metavar="COLOUR",
                   help="one of: " + ", ".join(P.LED_COLOURS))
    add_sensor_argument(p)
    return p


def run(args) -> int:
    choice = choose_sensor(args.sensor)
    try:
        with choice.open() as kinect:
            kinect.set_led(args.colour)
            note = ""
            if kinect.model != P.MODEL_1414 and args.colour in ("yellow", "blink-red-yellow"):
                note = (" (this model has no such LED state: it shows "
                        + ("solid green" if args.colour == "yellow" else "off") + ")")
            print(f"{choice.description}: LED set to {args.colour}{note}")
    finally:
        choice.close()
    return 0

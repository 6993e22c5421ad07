"""`kiosk-mocap record-depth --frames N -o DIR`: record raw depth as a fakenect recording
(replayable here with --sensor replay:DIR and in libfreenect's fakenect)."""

from __future__ import annotations

import argparse
import sys
import time

from ..errors import KioskError
from ..formats.fakenect import FakenectWriter
from ..sensor.motor import MotorUnavailable
from ..sensor.select import add_sensor_argument, choose_sensor
from ..sensor.transport import UsbError
from .arguments import whole_number

ACCEL_EVERY = 10          # frames between accelerometer snapshots
FRAME_TIMEOUT_S = 2.0


def add_parser(subparsers, name: str) -> argparse.ArgumentParser:
    p = subparsers.add_parser(name, help="record depth frames as a fakenect recording",
                              description=__doc__)
    p.add_argument("--frames", type=whole_number(1), required=True, metavar="N",
                   help="how many depth frames to record")
    p.add_argument("-o", "--output", required=True, metavar="DIR",
                   help="new folder for the recording (must not exist or be empty)")
    add_sensor_argument(p)
    return p


def run(args) -> int:
    choice = choose_sensor(args.sensor)
    try:
        with choice.open() as kinect:
            for w in kinect.warnings:
                print(f"warning: {w}", file=sys.stderr)
            if not kinect.motor_available:
                print(f"note: no accelerometer data will be recorded: {kinect.motor_problem}",
                      file=sys.stderr)
            with FakenectWriter(args.output, kinect.calibration) as writer, \
                    kinect.start_depth(max_queue=8) as stream:
                partial = 0
                for i in range(args.frames):
                    frame = stream.read(timeout=FRAME_TIMEOUT_S)
                    writer.write_depth(frame.raw, frame.timestamp, time.time())
                    partial += not frame.complete
                    if kinect.motor_available and i % ACCEL_EVERY == 0:
                        try:
                            writer.write_tilt(kinect.tilt_state(), frame.timestamp, time.time())
                        except (MotorUnavailable, UsbError) as exc:
                            print(f"note: accelerometer read failed ({exc}); continuing",
                                  file=sys.stderr)
                counts = stream.snapshot()
        print(f"recorded {args.frames} depth frames from {choice.description} into "
              f"{args.output} ({partial} with rows lost to dropped packets; "
              f"{counts.dropped_frames} frames dropped, {counts.lost_packets} packets lost)")
    except KioskError as exc:
        if exc.hint is None:
            exc.hint = "nothing was written"
        else:
            exc.hint += "; nothing was written"
        raise
    finally:
        choice.close()
    return 0

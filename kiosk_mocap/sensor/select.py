"""The shared `--sensor auto|kinect|virtual|replay:DIR` command-line option."""

from __future__ import annotations

import argparse
import os
import sys
from dataclasses import dataclass

from ..errors import InputError
from .kinect import Kinect, NoKinect, find_kinects
from .transport import Transport, UsbError, UsbUnavailable

SENSOR_HELP = ("where depth comes from: 'auto' (a real Kinect if one is plugged in, otherwise "
               "the virtual one), 'kinect', 'virtual' (the virtual Kinect watching a performer "
               "rendered from bundled motion capture), 'virtual:MOTION' (a performer doing a "
               "BVH clip or a take), 'virtual:pattern' (a test pattern) or 'replay:DIR' (the "
               "virtual Kinect replaying a fakenect recording)")
PATTERN = "pattern"


@dataclass(frozen=True)
class SensorSpec:
    kind: str                 # "auto", "kinect", "virtual" or "replay"
    path: str | None = None   # replay: the recording; virtual: a motion, PATTERN, or None (demo)

    def __str__(self) -> str:
        return self.kind if self.path is None else f"{self.kind}:{self.path}"


def parse_sensor_spec(text: str) -> SensorSpec:
    if text in ("auto", "kinect", "virtual"):
        return SensorSpec(text)
    for kind in ("replay", "virtual"):
        if text.startswith(kind + ":") and len(text) > len(kind) + 1:
            return SensorSpec(kind, text[len(kind) + 1:])
    raise argparse.ArgumentTypeError(
        f"{text!r} is not a sensor: use auto, kinect, virtual, virtual:MOTION, virtual:pattern "
        "or replay:DIR")


def add_sensor_argument(parser: argparse.ArgumentParser, default: str = "auto") -> None:
    parser.add_argument("--sensor", type=parse_sensor_spec, default=parse_sensor_spec(default),
                        metavar="auto|kinect|virtual[:MOTION]|replay:DIR", help=SENSOR_HELP)


@dataclass
class SensorChoice:
    transport: Transport
    kind: str                 # "kinect", "virtual" or "replay"
    description: str
    virtual: object | None = None      # the VirtualKinect, when it is one

    def open(self, **kwargs) -> Kinect:
        return Kinect.open(self.transport, **kwargs)

    def close(self) -> None:
        self.transport.close()


def _virtual(spec: SensorSpec, realtime: bool) -> SensorChoice:
    from .sources import FakenectSource, RenderedAhead, TestPattern
    from .virtual import VirtualKinect, VirtualTransport
    if spec.kind == "replay":
        if not os.path.isdir(spec.path):
            raise InputError("is not a folder, so there is nothing to replay", path=spec.path,
                             hint="give a fakenect recording folder (the one with INDEX.txt)")
        source = FakenectSource(spec.path)
        vk = VirtualKinect(source=source, realtime=realtime)
        return SensorChoice(VirtualTransport(vk), "replay",
                            f"the virtual Kinect replaying {spec.path}", vk)
    if spec.path == PATTERN:
        source, what = TestPattern(), "built-in test pattern"
    else:
        # Built before any device is opened, so a motion that cannot be used stops here (exit 2).
        from ..body.source import performer_source
        performer = performer_source(spec.path)
        source, what = RenderedAhead(performer), performer.name
    vk = VirtualKinect(source=source, realtime=realtime)
    return SensorChoice(VirtualTransport(vk), "virtual", f"the virtual Kinect ({what})", vk)


def choose_sensor(spec: SensorSpec, realtime: bool = True, say=None) -> SensorChoice:
    """Resolve --sensor. `auto` says plainly when it falls back to the virtual Kinect."""
    say = say or (lambda text: print(text, file=sys.stderr))
    if spec.kind in ("virtual", "replay"):
        return _virtual(spec, realtime)
    from .libusb import LibusbTransport
    transport = LibusbTransport()
    try:
        units = find_kinects(transport)
        problem = None if units else "no Kinect v1 was found on USB"
    except UsbUnavailable as exc:
        units, problem = [], exc.message
    except UsbError as exc:
        units, problem = [], exc.message
    if units:
        return SensorChoice(transport, "kinect", f"the Kinect at {units[0].camera.location}")
    transport.close()
    if spec.kind == "kinect":
        raise NoKinect(f"--sensor kinect: {problem}",
                       hint="plug the Kinect in (with its own power supply) and run "
                            "`kiosk-mocap devices`, or use --sensor virtual")
    choice = _virtual(SensorSpec("virtual"), realtime)
    say(f"{problem}; using {choice.description} instead")
    return choice

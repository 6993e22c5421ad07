"""`kiosk-mocap devices`: every Kinect v1 on USB, with model, serial, location, firmware state
and each problem with its fix."""

from __future__ import annotations

import argparse
import json

from ..sensor import protocol as P
from ..sensor.kinect import AUDIO_FIRMWARE_MISSING, KinectUnit, find_kinects
from ..sensor.transport import (DeviceGone, Transport, UsbAccessDenied, UsbBusy, UsbError,
                                UsbUnavailable)

UDEV_FIX = ("install the udev rule: sudo cp systemd/60-kinect.rules /etc/udev/rules.d/ && "
            "sudo udevadm control --reload-rules && sudo udevadm trigger, then replug the "
            "Kinect; users outside the local seat must be in the plugdev group")
GSPCA_FIX = ("the gspca_kinect kernel driver is bound to the camera; kiosk-mocap detaches it "
             "when it opens the camera, but to keep it away for good: sudo cp "
             "systemd/blacklist-gspca-kinect.conf /etc/modprobe.d/ && sudo modprobe -r "
             "gspca_kinect")


def add_parser(subparsers, name: str) -> argparse.ArgumentParser:
    p = subparsers.add_parser(name, help="list the Kinect v1 sensors on USB and their problems",
                              description=__doc__)
    p.add_argument("--json", action="store_true", help="print JSON instead of text")
    p.add_argument("--sensor", choices=("kinect", "virtual"), default="kinect",
                   help="look at the real USB bus (default) or at the virtual Kinect")
    return p


def _dev(info) -> dict | None:
    if info is None:
        return None
    return {"vendor_id": f"{info.vendor_id:04x}", "product_id": f"{info.product_id:04x}",
            "bcd_device": f"{info.bcd_device:04x}", "bus": info.bus, "address": info.address,
            "ports": ".".join(map(str, info.port_numbers)), "interfaces": info.num_interfaces}


def describe(transport: Transport, unit: KinectUnit) -> dict:
    """What `devices` prints for one sensor; opens the camera briefly to read the serial."""
    problems: list[dict] = []
    serial = None
    camera_serial = None
    try:
        h = transport.open(unit.camera)
        try:
            camera_serial = h.serial_number()
            if h.kernel_driver_active(0):
                problems.append({"problem": "busy", "fix": GSPCA_FIX})
        finally:
            h.close()
    except UsbAccessDenied:
        problems.append({"problem": "no permission to open the camera", "fix": UDEV_FIX})
    except UsbBusy:
        problems.append({"problem": "busy", "fix": GSPCA_FIX})
    except DeviceGone:
        problems.append({"problem": "unplugged while being looked at",
                         "fix": "plug it back in and run `kiosk-mocap devices` again"})
    except UsbError as exc:
        problems.append({"problem": exc.message, "fix": exc.hint or "replug the Kinect"})
    serial = camera_serial
    if (not serial or serial == P.ZERO_SERIAL) and unit.audio is not None:
        try:
            h = transport.open(unit.audio)
            try:
                serial = h.serial_number() or serial
            finally:
                h.close()
        except UsbAccessDenied:
            if not any(p["fix"] == UDEV_FIX for p in problems):
                problems.append({"problem": "no permission to open the audio device",
                                 "fix": UDEV_FIX})
        except UsbError:
            pass
    model = unit.model
    if model == P.MODEL_1414:
        firmware = "not needed (tilt, LED and accelerometer use the motor device)"
        if unit.motor is None:
            problems.append({"problem": "the motor device (045e:02b0) is missing",
                             "fix": "replug the Kinect; tilt and accelerometer are unavailable"})
    elif unit.audio is None:
        firmware = "unknown (no audio device found)"
        problems.append({"problem": "the audio device is missing, so tilt, LED and "
                                    "accelerometer are unavailable",
                         "fix": "replug the Kinect and its power supply"})
    elif unit.audio_firmware:
        firmware = "audio firmware running"
    else:
        firmware = "no audio firmware"
        problems.append({"problem": AUDIO_FIRMWARE_MISSING,
                         "fix": "nothing to do for depth capture; tilt the sensor by hand"})
    return {"model": model, "name": P.MODEL_NAMES[model], "serial": serial,
            "camera_serial": camera_serial, "bus": unit.camera.bus,
            "address": unit.camera.address, "firmware": firmware,
            "devices": {"camera": _dev(unit.camera), "motor": _dev(unit.motor),
                        "audio": _dev(unit.audio)},
            "problems": problems}


def survey(transport: Transport) -> dict:
    try:
        units = find_kinects(transport)
        others = transport.list_devices(P.VENDOR_MICROSOFT)
    except UsbUnavailable as exc:
        return {"kinects": [], "note": exc.message, "problems": []}
    problems = []
    pids = {d.product_id for d in others}
    if P.PID_KINECT_V2 in pids:
        problems.append({"problem": "a Kinect v2 (045e:02d9) is plugged in",
                         "fix": "kiosk-mocap drives the Kinect v1 only; use libfreenect2 for v2"})
    if not units and (pids & {P.PID_MOTOR, *P.AUDIO_PIDS}):
        problems.append({"problem": "a Kinect's motor or audio device is on USB but its camera "
                                    "is not",
                         "fix": "the camera only appears with the Kinect's own power supply "
                                "plugged in: connect it (the USB adapter's mains plug)"})
    return {"kinects": [describe(transport, u) for u in units],
            "note": None if units else "no Kinect v1 found", "problems": problems}


def run(args) -> int:
    if args.sensor == "virtual":
        from ..sensor.virtual import VirtualKinect, VirtualTransport
        transport: Transport = VirtualTransport(VirtualKinect())
    else:
        from ..sensor.libusb import LibusbTransport
        transport = LibusbTransport()
    try:
        report = survey(transport)
    finally:
        transport.close()
    if args.json:
        print(json.dumps(report, indent=2))
        return 0
    if not report["kinects"]:
        print(f"{report['note']}.")
    for i, k in enumerate(report["kinects"]):
        print(f"Kinect {i}: {k['name']}, serial {k['serial'] or 'unknown'}, "
              f"bus {k['bus']:03d} address {k['address']:03d}")
        print(f"  firmware: {k['firmware']}")
        for name, d in k["devices"].items():
            if d:
                print(f"  {name}: {d['vendor_id']}:{d['product_id']} (bcdDevice {d['bcd_device']}) "
                      f"bus {d['bus']:03d} address {d['address']:03d}")
        for p in k["problems"]:
            print(f"  problem: {p['problem']}\n    fix: {p['fix']}")
    for p in report["problems"]:
        print(f"problem: {p['problem']}\n  fix: {p['fix']}")
    return 0

"""Doctor's sensor checks: a Kinect on USB, its device nodes open to this user, the udev rule,
the gspca_kinect webcam driver kept away, and the bundled libusb loading."""

from __future__ import annotations

import ctypes
import glob
import os
from pathlib import Path

from ..sensor import protocol as P
from . import FAIL, OK, WARN, Check, Context

SYSFS_USB = Path("/sys/bus/usb/devices")
UDEV_RULE_DIRS = (Path("/etc/udev/rules.d"), Path("/run/udev/rules.d"), Path("/usr/lib/udev/rules.d"),
                  Path("/lib/udev/rules.d"))
MODPROBE_DIRS = (Path("/etc/modprobe.d"), Path("/run/modprobe.d"), Path("/usr/lib/modprobe.d"),
                 Path("/lib/modprobe.d"))
INSTALL = "sudo /opt/kiosk-mocap/bin/kiosk-mocap install-system"


def kinect_devices() -> list[dict]:
    """Microsoft Kinect v1 USB devices as sysfs lists them: product id, device node."""
    found = []
    kinect_pids = {P.PID_MOTOR, *P.CAMERA_PIDS, *P.AUDIO_PIDS}
    for device in sorted(SYSFS_USB.glob("*")):
        try:
            vendor = int((device / "idVendor").read_text(), 16)
            product = int((device / "idProduct").read_text(), 16)
            bus = int((device / "busnum").read_text())
            address = int((device / "devnum").read_text())
        except (OSError, ValueError):
            continue
        if vendor == P.VENDOR_MICROSOFT and product in kinect_pids:
            found.append({"product": product, "camera": product in P.CAMERA_PIDS,
                          "node": Path(f"/dev/bus/usb/{bus:03d}/{address:03d}"),
                          "sysfs": device})
    return found


def check_sensor(context: Context) -> Check:
    source = context.config.sensor.source
    cameras = [d for d in kinect_devices() if d["camera"]]
    if cameras:
        return Check("sensor", OK, f"{len(cameras)} Kinect v1 camera(s) on USB "
                                   f"({', '.join(str(d['node']) for d in cameras)})")
    if source.startswith(("virtual", "replay")):
        return Check("sensor", OK, f"no Kinect on USB; the config's sensor is {source!r}, "
                                   "so none is needed")
    status = FAIL if source == "kinect" else WARN
    fallback = "" if source == "kinect" else " (with sensor = \"auto\" the virtual Kinect stands in)"
    return Check("sensor", status, f"no Kinect v1 camera on USB{fallback}",
                 "plug the Kinect into USB 2.0 and its power adapter into the mains; "
                 "`kiosk-mocap devices` lists what is seen")


def check_usb_permissions(context: Context) -> Check:
    devices = kinect_devices()
    if not devices:
        return Check("usb-permissions", WARN, "no Kinect device node to check",
                     "plug the Kinect in and run doctor again")
    closed = [d["node"] for d in devices if not os.access(d["node"], os.R_OK | os.W_OK)]
    if not closed:
        return Check("usb-permissions", OK, f"{context.user} may open all {len(devices)} "
                                            "Kinect USB device nodes")
    in_plugdev = context.in_group("plugdev")
    fix = (f"add {context.user} to plugdev (`sudo usermod -aG plugdev {context.user}`) and log "
           "in again" if not in_plugdev else
           "install the udev rule (`" + INSTALL + "`), then replug the Kinect")
    return Check("usb-permissions", FAIL, f"{context.user} cannot open "
                 f"{', '.join(map(str, closed))} (read and write needed)", fix)


def check_udev_rule(context: Context) -> Check:
    for folder in UDEV_RULE_DIRS:
        for rule in sorted(folder.glob("*.rules")):
            try:
                text = rule.read_text(errors="replace")
            except OSError:
                continue
            if '"045e"' in text and '"02ae"' in text and "plugdev" in text:
                return Check("udev-rule", OK, f"{rule} gives plugdev the Kinect's devices")
    needed = FAIL if context.kiosk or kinect_devices() else WARN
    return Check("udev-rule", needed, "no udev rule for the Kinect (045e:02ae) is installed",
                 f"`{INSTALL}` (it installs 60-kinect.rules), then replug the Kinect")


def _blacklisted() -> Path | None:
    for folder in MODPROBE_DIRS:
        for conf in sorted(folder.glob("*.conf")):
            try:
                lines = conf.read_text(errors="replace").splitlines()
            except OSError:
                continue
            if any(line.split()[:2] == ["blacklist", "gspca_kinect"] for line in lines if line.strip()):
                return conf
    return None


def check_gspca(context: Context) -> Check:
    loaded = Path("/sys/module/gspca_kinect").exists()
    bound = glob.glob("/sys/bus/usb/drivers/gspca_kinect/*:*")
    blacklist = _blacklisted()
    if bound:
        return Check("gspca", WARN, "the gspca_kinect webcam driver holds the Kinect's camera "
                     "(kiosk-mocap detaches it at each start)",
                     "`sudo modprobe -r gspca_kinect`" + ("" if blacklist else f" and `{INSTALL}`"
                                                          " for the blacklist"))
    if blacklist:
        note = "; it is loaded but holds nothing" if loaded else ""
        return Check("gspca", OK, f"gspca_kinect is blacklisted ({blacklist}){note}")
    if loaded:
        return Check("gspca", WARN, "gspca_kinect is loaded and not blacklisted: it will take the "
                     "camera when the Kinect is plugged in", f"`{INSTALL}` (the blacklist), then "
                     "`sudo modprobe -r gspca_kinect`")
    return Check("gspca", WARN, "gspca_kinect is not loaded but not blacklisted either: it may "
                 "load when the Kinect is plugged in", f"`{INSTALL}` (it installs the blacklist)")


def check_libusb(context: Context) -> Check:
    from ..sensor.libusb import library_path
    path = library_path()
    if path is None:
        return Check("libusb", FAIL, "the bundled libusb (libusb-package) is not installed",
                     "reinstall kiosk-mocap: `pip install kiosk-mocap` brings libusb-package")
    try:
        library = ctypes.CDLL(path)
    except OSError as exc:
        return Check("libusb", FAIL, f"libusb at {path} does not load: {exc}",
                     "reinstall libusb-package: `pip install --force-reinstall libusb-package`")

    class Version(ctypes.Structure):
        _fields_ = [("major", ctypes.c_uint16), ("minor", ctypes.c_uint16),
                    ("micro", ctypes.c_uint16), ("nano", ctypes.c_uint16)]
    library.libusb_get_version.restype = ctypes.POINTER(Version)
    v = library.libusb_get_version().contents
    return Check("libusb", OK, f"libusb {v.major}.{v.minor}.{v.micro} loads ({path})")


CHECKS = [check_sensor, check_usb_permissions, check_udev_rule, check_gspca, check_libusb]

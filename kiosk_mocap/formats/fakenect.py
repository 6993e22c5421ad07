"""libfreenect's fakenect recordings: read and write, so recordings move both ways.

Layout (libfreenect fakenect/record.c): a directory with INDEX.txt (one file name per line, in
recording order) and one file per sample named `<type>-<walltime>-<timestamp>.<ext>`:
`d` depth (.pgm: the header line "P5 640 480 65535\\n", then 640x480 raw 11-bit disparities as
little-endian u16 — host order, not PGM's big-endian), `r` RGB (.ppm, "P6 640 480 255\\n" then
RGB24), `a` accelerometer (.dump: the raw 12-byte freenect_raw_tilt_state). walltime is
gettimeofday printed with %f, timestamp the 32-bit Kinect frame timestamp. device.json holds the
registration / zero-plane calibration (newer libfreenect only).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import struct
import tempfile
import time
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from ..errors import InputError, KioskError
from ..sensor.depth import (REG_INFO_FIELDS, DepthCalibration, PadInfo, ZeroPlane)
from ..sensor.state import TiltState

WIDTH, HEIGHT = 640, 480
DEPTH_HEADER = b"P5 640 480 65535\n"
RGB_HEADER = b"P6 640 480 255\n"
DEPTH_BYTES = WIDTH * HEIGHT * 2
RGB_BYTES = WIDTH * HEIGHT * 3
# int16 x, y, z; int8 tilt (half-degrees); pad; int32 status enum: the usual C ABI.
TILT_STRUCT = struct.Struct("<hhhbxi")
# fakenect reads the name with sscanf("%c-%lf-%u-%*s"), so the extension does not matter.
_NAME = re.compile(r"^([a-z])-([0-9]+(?:\.[0-9]*)?)-([0-9]+)(?:\.[A-Za-z0-9]+)?$")
# device.json writes every reg_info field except these (libfreenect write_device_info)
_JSON_REG_FIELDS = tuple(f for f in REG_INFO_FIELDS
                         if f not in ("dx_center", "rollout_blank", "rollout_size",
                                      "back_comp1", "back_comp2"))
_JSON_REG_ORDER = ("ax", "bx", "cx", "dx", "ay", "by", "cy", "dy", "dx_start", "dy_start",
                   "dx_beta_start", "dy_beta_start", "dx_beta_inc", "dy_beta_inc", "dxdx_start",
                   "dxdy_start", "dydx_start", "dydy_start", "dxdxdx_start", "dydxdx_start",
                   "dxdxdy_start", "dydxdy_start", "dydydx_start", "dydydy_start")
assert set(_JSON_REG_ORDER) == set(_JSON_REG_FIELDS)


@dataclass(frozen=True)
class Entry:
    kind: str          # "d", "r" or "a"
    walltime: float
    timestamp: int
    name: str
    line: int

    def path(self, directory: str) -> str:
        return os.path.join(directory, self.name)


def entry_name(kind: str, walltime: float, timestamp: int, ext: str) -> str:
    return f"{kind}-{walltime:f}-{timestamp & 0xFFFFFFFF:d}.{ext}"


def read_index(directory: str | os.PathLike) -> list[Entry]:
    directory = os.fspath(directory)
    index = os.path.join(directory, "INDEX.txt")
    if not os.path.isdir(directory):
        raise InputError("is not a fakenect recording folder (no such folder)", path=directory,
                         hint="give the folder that holds INDEX.txt")
    try:
        with open(index, "rb") as f:
            lines = f.read().split(b"\n")
    except FileNotFoundError:
        raise InputError("has no INDEX.txt, so it is not a fakenect recording", path=directory,
                         hint="record one with `kiosk-mocap record-depth` or fakenect-record")
    entries = []
    for number, raw in enumerate(lines, start=1):
        text = raw.decode("utf-8", "replace").strip()
        if not text:
            continue
        m = _NAME.match(text)
        if not m:
            raise InputError(f"index line {text!r} is not <type>-<walltime>-<timestamp>.<ext>",
                             path=index, line=number,
                             hint="the recording is damaged; re-record it or remove the line")
        timestamp = int(m.group(3))
        if timestamp > 0xFFFFFFFF:
            raise InputError(f"timestamp {timestamp} does not fit 32 bits", path=index,
                             line=number)
        entries.append(Entry(m.group(1), float(m.group(2)), timestamp, text, number))
    return entries


def read_depth(path: str | os.PathLike) -> np.ndarray:
    """One d-*.pgm -> (480, 640) uint16 raw disparities."""
    path = os.fspath(path)
    try:
        with open(path, "rb") as f:
            data = f.read()
    except FileNotFoundError:
        raise InputError("is listed in INDEX.txt but missing", path=path,
                         hint="the recording is incomplete; re-record it")
    newline = data.find(b"\n")
    header = data[:newline].split() if newline >= 0 else []
    if newline < 0 or header != [b"P5", b"640", b"480", b"65535"]:
        raise InputError("is not a fakenect depth frame (expected the header "
                         "'P5 640 480 65535')", path=path)
    body = data[newline + 1:]
    if len(body) < DEPTH_BYTES:
        raise InputError(f"depth frame is cut short: {len(body)} of {DEPTH_BYTES} bytes",
                         path=path, hint="the recording is damaged; re-record it")
    raw = np.frombuffer(body, dtype="<u2", count=WIDTH * HEIGHT).reshape(HEIGHT, WIDTH)
    if int(raw.max()) > 2047:
        raise InputError("holds values above 2047, so it is not 11-bit raw disparity "
                         "(a big-endian or millimetre PGM?)", path=path)
    return raw.astype(np.uint16)


def read_tilt(path: str | os.PathLike) -> TiltState | None:
    """An a-*.dump, or None when its size is not the 12-byte struct (fakenect ignores it too)."""
    with open(path, "rb") as f:
        data = f.read()
    if len(data) != TILT_STRUCT.size:
        return None
    x, y, z, tilt, status = TILT_STRUCT.unpack(data)
    return TiltState(x, y, z, tilt, status)


def read_device_json(directory: str | os.PathLike) -> DepthCalibration | None:
    path = os.path.join(os.fspath(directory), "device.json")
    try:
        with open(path, encoding="utf-8") as f:
            js = json.load(f)
    except FileNotFoundError:
        return None
    except (ValueError, UnicodeDecodeError) as exc:
        raise InputError(f"is not valid JSON ({exc})", path=path,
                         hint="delete it to replay with the fallback calibration")
    try:
        reg = js["reg_info"]
        zp = reg["zero_plane_info"]
        pad = reg.get("pad_info", {})
        zero_plane = ZeroPlane(float(zp["dcmos_emitter_distance"]),
                               float(zp["dcmos_rcmos_distance"]),
                               float(zp["reference_distance"]),
                               float(zp["reference_pixel_size"]))
        cal = DepthCalibration(
            zero_plane=zero_plane, const_shift=int(js["const_shift"]),
            pad_info=PadInfo(int(pad.get("start_lines", 0)), int(pad.get("end_lines", 0)),
                             int(pad.get("cropping_lines", 0))),
            reg_info={k: int(reg[k]) for k in _JSON_REG_ORDER if k in reg},
            source="recording")
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(f"lacks the calibration field {exc}", path=path,
                         hint="delete it to replay with the fallback calibration")
    if zero_plane.reference_distance == 0:
        return None        # libfreenect's own test for "no registration info"
    return cal


def device_json_text(cal: DepthCalibration) -> str:
    reg = {k: int(cal.reg_info.get(k, 0)) for k in _JSON_REG_ORDER}
    reg["pad_info"] = {"start_lines": cal.pad_info.start_lines,
                       "end_lines": cal.pad_info.end_lines,
                       "cropping_lines": cal.pad_info.cropping_lines}
    zp = cal.zero_plane
    reg["zero_plane_info"] = {"dcmos_emitter_distance": zp.dcmos_emitter_dist,
                              "dcmos_rcmos_distance": zp.dcmos_rcmos_dist,
                              "reference_distance": zp.reference_distance,
                              "reference_pixel_size": zp.reference_pixel_size}
    return json.dumps({"reg_info": reg, "const_shift": int(cal.const_shift)}, indent=4)


class FakenectReader:
    def __init__(self, directory: str | os.PathLike):
        self.directory = os.fspath(directory)
        self.entries = read_index(self.directory)
        self.calibration = read_device_json(self.directory)
        self.depth_entries = [e for e in self.entries if e.kind == "d"]
        if not self.depth_entries:
            raise InputError("holds no depth frames (no d-* lines in INDEX.txt)",
                             path=os.path.join(self.directory, "INDEX.txt"))

    def __len__(self) -> int:
        return len(self.depth_entries)

    def depth_frames(self) -> Iterator[tuple[Entry, np.ndarray]]:
        for e in self.depth_entries:
            yield e, read_depth(e.path(self.directory))

    def tilt_states(self) -> Iterator[tuple[Entry, TiltState]]:
        for e in self.entries:
            if e.kind == "a":
                state = read_tilt(e.path(self.directory))
                if state is not None:
                    yield e, state


class FakenectWriter:
    """Writes a recording that libfreenect's fakenect replays.

    Everything goes into a hidden folder beside the target, renamed into place by `close()`,
    so a failed or interrupted recording never leaves a half-written folder behind.
    """

    def __init__(self, directory: str | os.PathLike, calibration: DepthCalibration | None = None):
        self.directory = os.path.abspath(os.fspath(directory))
        parent = os.path.dirname(self.directory)
        if not os.path.isdir(parent):
            raise InputError(f"the folder {parent} does not exist", path=self.directory,
                             hint="create it first or choose another output path")
        if os.path.exists(self.directory) and (not os.path.isdir(self.directory)
                                               or os.listdir(self.directory)):
            raise InputError("already exists and is not empty", path=self.directory,
                             hint="choose a new folder name; recordings are never overwritten")
        self._tmp = tempfile.mkdtemp(prefix="." + os.path.basename(self.directory) + ".",
                                     suffix=".part", dir=parent)
        self._index = open(os.path.join(self._tmp, "INDEX.txt"), "w", encoding="ascii",
                           newline="\n")
        self.frames = 0
        self._done = False
        if calibration is not None:
            with open(os.path.join(self._tmp, "device.json"), "w", encoding="utf-8") as f:
                f.write(device_json_text(calibration))

    def _add(self, kind: str, walltime: float | None, timestamp: int, ext: str,
             payload: bytes) -> str:
        name = entry_name(kind, time.time() if walltime is None else walltime, timestamp, ext)
        with open(os.path.join(self._tmp, name), "wb") as f:
            f.write(payload)
        self._index.write(name + "\n")
        return name

    def write_depth(self, raw: np.ndarray, timestamp: int, walltime: float | None = None) -> str:
        raw = np.asarray(raw)
        if raw.shape != (HEIGHT, WIDTH):
            raise ValueError(f"depth frames are 640x480, not {raw.shape}")
        self.frames += 1
        return self._add("d", walltime, timestamp, "pgm",
                         DEPTH_HEADER + raw.astype("<u2").tobytes())

    def write_tilt(self, state: TiltState, timestamp: int, walltime: float | None = None) -> str:
        return self._add("a", walltime, timestamp, "dump",
                         TILT_STRUCT.pack(state.accel_x, state.accel_y, state.accel_z,
                                          state.tilt_half_degrees, state.status))

    def close(self) -> None:
        if self._done:
            return
        self._index.close()
        for name in os.listdir(self._tmp):
            with open(os.path.join(self._tmp, name), "rb") as f:
                os.fsync(f.fileno())
        if os.path.isdir(self.directory):
            os.rmdir(self.directory)          # empty, checked in __init__
        os.replace(self._tmp, self.directory)
        os.chmod(self.directory, 0o777 & ~_umask())
        self._done = True

    def abort(self) -> None:
        if not self._done:
            self._index.close()
            shutil.rmtree(self._tmp, ignore_errors=True)
            self._done = True

    def __enter__(self) -> "FakenectWriter":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            try:
                self.close()
            except OSError as err:
                self.abort()
                raise KioskError(f"could not finish the recording: {err}",
                                 path=self.directory) from err
        else:
            self.abort()


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask

"""Depth maths: 11-bit unpacking, disparity to millimetres, intrinsics, validity masks.

Pure functions over numpy arrays; nothing here knows about USB or threads.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from .protocol import HEIGHT, MM_MAX, RAW_NO_READING, WIDTH

_M11 = np.uint16(0x7FF)


def unpack_11bit(packed, width: int = WIDTH, height: int = HEIGHT) -> np.ndarray:
    """Packed 11-bit MSB-first disparity (11 bytes per 8 pixels) -> (height, width) uint16.

    One shift/or per output column over contiguous byte columns: the transpose copy costs less
    than the strided reads it saves, and no per-pixel Python runs.
    """
    n = width * height
    b = np.frombuffer(packed, dtype=np.uint8, count=n * 11 // 8)
    b = b.reshape(-1, 11).T.astype(np.uint16)          # (11, n/8), rows contiguous
    out = np.empty((8, n // 8), dtype=np.uint16)
    out[0] = (b[0] << 3) | (b[1] >> 5)
    out[1] = ((b[1] << 6) | (b[2] >> 2)) & _M11
    out[2] = ((b[2] << 9) | (b[3] << 1) | (b[4] >> 7)) & _M11
    out[3] = ((b[4] << 4) | (b[5] >> 4)) & _M11
    out[4] = ((b[5] << 7) | (b[6] >> 1)) & _M11
    out[5] = ((b[6] << 10) | (b[7] << 2) | (b[8] >> 6)) & _M11
    out[6] = ((b[8] << 5) | (b[9] >> 3)) & _M11
    out[7] = ((b[9] << 8) | b[10]) & _M11
    return out.T.reshape(height, width)


def pack_11bit(raw: np.ndarray) -> bytes:
    """(H, W) values 0..2047 -> the packed wire layout; the inverse of unpack_11bit."""
    p = np.asarray(raw, dtype=np.uint16).reshape(-1, 8).T
    if p.size and int(p.max()) > 0x7FF:
        raise ValueError("11-bit depth values must be 0..2047")
    b = np.empty((11, p.shape[1]), dtype=np.uint16)
    b[0] = p[0] >> 3
    b[1] = ((p[0] & 0x7) << 5) | (p[1] >> 6)
    b[2] = ((p[1] & 0x3F) << 2) | (p[2] >> 9)
    b[3] = (p[2] >> 1) & 0xFF
    b[4] = ((p[2] & 0x1) << 7) | (p[3] >> 4)
    b[5] = ((p[3] & 0xF) << 4) | (p[4] >> 7)
    b[6] = ((p[4] & 0x7F) << 1) | (p[5] >> 10)
    b[7] = (p[5] >> 2) & 0xFF
    b[8] = ((p[5] & 0x3) << 6) | (p[6] >> 5)
    b[9] = ((p[6] & 0x1F) << 3) | (p[7] >> 8)
    b[10] = p[7] & 0xFF
    return b.T.astype(np.uint8).tobytes()


def unpack_bits(packed, bits: int, count: int) -> np.ndarray:
    """Any MSB-first packed width (10-bit depth or IR): slower than unpack_11bit, but general."""
    nbytes = count * bits // 8
    stream = np.unpackbits(np.frombuffer(packed, dtype=np.uint8, count=nbytes))
    weights = (1 << np.arange(bits - 1, -1, -1)).astype(np.uint32)
    return (stream.reshape(count, bits).astype(np.uint32) @ weights).astype(np.uint16)


def pack_bits(values: np.ndarray, bits: int) -> bytes:
    v = np.asarray(values, dtype=np.uint32).ravel()
    shifts = np.arange(bits - 1, -1, -1, dtype=np.uint32)
    stream = ((v[:, None] >> shifts) & 1).astype(np.uint8)
    return np.packbits(stream.ravel()).tobytes()


@dataclass(frozen=True)
class ZeroPlane:
    """The 'fixed params' the camera reports (opcode 0x04); units as libfreenect keeps them."""
    dcmos_emitter_dist: float      # cm
    dcmos_rcmos_dist: float        # cm
    reference_distance: float      # mm (ZPD)
    reference_pixel_size: float    # mm (ZPPS)


@dataclass(frozen=True)
class PadInfo:
    start_lines: int = 0
    end_lines: int = 0
    cropping_lines: int = 0


REG_INFO_FIELDS = ("dx_center", "ax", "bx", "cx", "dx", "dx_start", "ay", "by", "cy", "dy",
                   "dy_start", "dx_beta_start", "dy_beta_start", "rollout_blank", "rollout_size",
                   "dx_beta_inc", "dy_beta_inc", "dxdx_start", "dxdy_start", "dydx_start",
                   "dydy_start", "dxdxdx_start", "dydxdx_start", "dxdxdy_start", "dydxdy_start",
                   "back_comp1", "dydydx_start", "back_comp2", "dydydy_start")


@dataclass(frozen=True)
class DepthCalibration:
    """What the conversion to millimetres needs, and where it came from."""
    zero_plane: ZeroPlane
    const_shift: int
    pad_info: PadInfo = PadInfo()
    reg_info: dict = field(default_factory=dict)
    source: str = "device"         # "device", "recording" or "fallback"

    def with_source(self, source: str) -> "DepthCalibration":
        return replace(self, source=source)


# The defaults hard-coded in libfreenect's OpenNI2 driver, used when a device (or an old
# fakenect recording without device.json) gives us nothing better.
FALLBACK_CALIBRATION = DepthCalibration(
    zero_plane=ZeroPlane(dcmos_emitter_dist=7.5, dcmos_rcmos_dist=2.4, reference_distance=120.0,
                         reference_pixel_size=0.1052),
    const_shift=200, source="fallback")

# libfreenect replaces the reported ~2.3 cm with OpenNI's 2.4; registration depends on it.
RCMOS_DIST_OVERRIDE = 2.4


def raw_to_mm_table(cal: DepthCalibration) -> np.ndarray:
    """The 2048-entry disparity -> millimetre table (libfreenect's freenect_raw_to_mm).

    Entries the formula cannot give a real distance for (behind the emitter singularity,
    negative, or beyond the 10 m range the sensor is specified for) are 0 = no reading, and
    2047 is always 0: a capped 10000 mm would look like a real wall.
    """
    zp = cal.zero_plane
    raw = np.arange(2048, dtype=np.float64)
    t = (raw - 4.0 * cal.const_shift) / 4.0 - 0.375
    m = t * zp.reference_pixel_size
    with np.errstate(divide="ignore", invalid="ignore"):
        mm = 10.0 * (m * zp.reference_distance / (zp.dcmos_emitter_dist - m)
                     + zp.reference_distance)
    ok = np.isfinite(mm) & (m < zp.dcmos_emitter_dist) & (mm > 0) & (mm <= MM_MAX)
    table = np.zeros(2048, dtype=np.uint16)
    table[ok] = np.trunc(mm[ok]).astype(np.uint16)   # C's double -> uint16 conversion truncates
    table[RAW_NO_READING] = 0
    return table


def raw_to_mm(raw: np.ndarray, table: np.ndarray) -> np.ndarray:
    return np.take(table, raw)


def mm_to_raw(mm: np.ndarray, table: np.ndarray) -> np.ndarray:
    """Nearest disparity whose table entry is closest to each distance; 0 mm -> 2047.

    Used by the virtual Kinect to put a millimetre frame (a rendered performer) on the wire.
    """
    valid_raw = np.flatnonzero(table)
    values = table[valid_raw].astype(np.int64)
    order = np.argsort(values, kind="stable")
    values, valid_raw = values[order], valid_raw[order]
    mm = np.asarray(mm)
    flat = mm.ravel().astype(np.int64)
    idx = np.clip(np.searchsorted(values, flat), 1, len(values) - 1)
    lower_closer = np.abs(flat - values[idx - 1]) <= np.abs(values[idx] - flat)
    idx = np.where(lower_closer, idx - 1, idx)
    out = valid_raw[idx].astype(np.uint16)
    out[(flat <= 0) | (flat < values[0] // 2) | (flat > MM_MAX)] = RAW_NO_READING
    return out.reshape(mm.shape)


@dataclass(frozen=True)
class DepthIntrinsics:
    """Pinhole model of the 640x480 depth image, in pixels."""
    fx: float
    fy: float
    cx: float
    cy: float
    width: int = WIDTH
    height: int = HEIGHT

    def unproject(self, depth_mm: np.ndarray) -> np.ndarray:
        """(H, W) mm -> (H, W, 3) metres in SDK camera space (+X sensor's left, +Y up, +Z out).

        Assumes the depth mirror register is off (the driver writes 0), so image columns grow
        towards the sensor's right: X is negated, and rows grow downwards: Y is negated.
        0 mm stays at the origin.
        """
        z = np.asarray(depth_mm, dtype=np.float64) / 1000.0
        v, u = np.mgrid[0:depth_mm.shape[0], 0:depth_mm.shape[1]]
        x = -(u - self.cx) * z / self.fx
        y = -(v - self.cy) * z / self.fy
        return np.stack([x, y, z], axis=-1)

    @property
    def horizontal_fov_deg(self) -> float:
        return math.degrees(2 * math.atan(self.width / 2 / self.fx))


def intrinsics_from_calibration(cal: DepthCalibration) -> DepthIntrinsics:
    """libfreenect's own model: the 640x480 image is the 1280x1024 sensor cropped and halved,
    so one pixel spans 2*ZPPS at the reference distance ZPD; principal point at the centre."""
    zp = cal.zero_plane
    f = zp.reference_distance / (2.0 * zp.reference_pixel_size)
    return DepthIntrinsics(fx=f, fy=f, cx=WIDTH / 2, cy=HEIGHT / 2)


# Nicolas Burrus's checkerboard calibration, as in libfreenect's glpclview example.
BURRUS_INTRINSICS = DepthIntrinsics(fx=594.21, fy=591.04, cx=339.5, cy=242.7)


def rows_touching_bytes(byte_ranges, bits: int = 11, width: int = WIDTH,
                        height: int = HEIGHT) -> np.ndarray:
    """Boolean (height,) mask of image rows with any pixel bit inside the given byte ranges.

    A packet boundary does not fall on a pixel boundary (1748 bytes is not a multiple of 11),
    so a pixel straddling a lost packet is wrong too: the whole row goes.
    """
    bad = np.zeros(height, dtype=bool)
    npix = width * height
    for start, stop in byte_ranges:
        if stop <= start:
            continue
        first = (8 * start) // bits          # first pixel whose last bit reaches `start`
        last = min(npix - 1, (8 * stop - 1) // bits)
        if first <= last:
            bad[first // width:last // width + 1] = True
    return bad

"""The Kinect v1 depth noise model: what the sensor makes of an ideal depth image.

Applied to a noise-free render (`scene.Render`), in this order; every parameter is a field of
`KinectNoise`:

1. **Range** — no reading closer than `min_depth_m` (0.5 m) or beyond `max_depth_m` (4.5 m).
   The Kinect's specified range is 0.8-4.0 m; it still reports from about 0.5 m, and past
   about 4.5 m the disparity steps are too coarse to be useful.
2. **Projector shadow** — the IR projector sits `baseline_m` (the calibration's
   dcmos_emitter_distance, 7.5 cm) to the sensor's right of the IR camera (libfreenect:
   the projector is the leftmost lens seen from the front). A surface point the camera sees
   but the projector cannot light gives no reading: on each image row a pixel is dark when a
   pixel to its right (nearer the projector) reaches its projector column u - f b / z first.
   This puts the band on the left of foreground objects in the (unmirrored) image, f b (1/z_fg
   - 1/z_bg) pixels wide, as in real Kinect frames. (Occluders narrower than their own shadow
   shadow slightly too much; bodies are wider.)
3. **Edges** — pixels next to a depth jump of more than `edge_jump_rel` x depth +
   `edge_jump_m` lose their reading with probability `edge_dropout` (the correlation window
   straddles two surfaces there).
4. **Grazing angles** — with θ the angle between the ray and the surface normal, the reading
   drops out with probability rising linearly in cos θ from 0 at `grazing_start_deg` (70°) to 1
   at `grazing_end_deg` (85°): the speckle pattern smears out and the correlation fails.
5. **Disparity quantisation and temporal noise** — the distance becomes a continuous raw
   disparity through the device calibration's own table (`sensor.depth.raw_to_mm_table`,
   libfreenect's formula), Gaussian noise of `disparity_sigma` (0.45) raw units is added, the
   result is rounded to an integer disparity and looked up in the table again. So every depth
   value is one the real sensor can report, and the step between neighbouring values grows
   with the square of the distance (3 mm at 1 m, 12 mm at 2 m, 47 mm at 4 m for the default
   calibration). The 0.45 is chosen so that the quantised result matches the axial noise
   Nguyen, Izadi and Lovell measured ("Modeling Kinect Sensor Noise for Improved 3D
   Reconstruction and Tracking", 3DIMPACT 2012): sigma_z = 1.2 mm + 1.9 mm (z/m - 0.4)^2,
   i.e. about half a disparity step at every distance from 1 to 4 m. Beyond 60° incidence their
   extra term 0.1 mm / sqrt(z/m) * θ² / (π/2 - θ)² is added (`angle_noise`).

The output is what the sensor sends: raw 11-bit disparities (2047 = no reading) and the
millimetres the calibration gives for them (0 = no reading).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..sensor.depth import FALLBACK_CALIBRATION, DepthCalibration, raw_to_mm_table
from ..sensor.protocol import RAW_NO_READING
from .camera import Camera


class DisparityModel:
    """A calibration's disparity <-> millimetre table, with its continuous inverse."""

    def __init__(self, calibration: DepthCalibration | None = None):
        self.calibration = calibration or FALLBACK_CALIBRATION
        self.table = raw_to_mm_table(self.calibration)
        raw = np.flatnonzero(self.table)
        mm = self.table[raw].astype(np.float64)
        # the increasing run of the table (the formula is monotone until it leaves the range)
        keep = np.concatenate([[True], np.diff(mm) > 0])
        raw, mm = raw[keep], mm[keep]
        # a truncated entry T(r) stands for a true distance in [T, T + 1): use the middle
        self._mm = mm + 0.5
        self._raw = raw.astype(np.float64)
        self.raw_min, self.raw_max = int(raw[0]), int(raw[-1])
        # fine lookup mm -> continuous raw, 1/4 mm apart, for the per-pixel hot path
        self._lut_scale = 4.0
        grid = np.arange(0, 10001 * 4 + 2) / self._lut_scale
        self._lut = np.interp(grid, self._mm, self._raw).astype(np.float32)

    def disparity(self, mm: np.ndarray) -> np.ndarray:
        """Continuous raw disparity for distances in mm (within the table's range)."""
        x = np.clip(np.asarray(mm, dtype=np.float32), 0, 10000) * np.float32(self._lut_scale)
        i = x.astype(np.int32)
        f = x - i
        lo = self._lut[i]
        return lo + f * (self._lut[i + 1] - lo)

    def step_mm(self, mm: np.ndarray) -> np.ndarray:
        """Depth step between neighbouring disparities at these distances."""
        r = np.clip(np.rint(self.disparity(mm)).astype(np.int64), self.raw_min, self.raw_max - 1)
        return (self.table[r + 1].astype(np.float64) - self.table[r]).clip(min=0.0)

    def to_mm(self, raw: np.ndarray) -> np.ndarray:
        return self.table[raw]


@dataclass(frozen=True)
class KinectNoise:
    min_depth_m: float = 0.5
    max_depth_m: float = 4.5
    shadow: bool = True
    baseline_m: float | None = None      # None: the calibration's emitter distance
    edge_jump_rel: float = 0.04
    edge_jump_m: float = 0.02
    edge_dropout: float = 0.3
    grazing_start_deg: float = 70.0
    grazing_end_deg: float = 85.0
    disparity_sigma: float = 0.45
    angle_noise: bool = True

    def as_dict(self) -> dict:
        return dict(self.__dict__)


NO_NOISE = None     # pass noise=None for ideal depth (range limits and quantisation only)


@dataclass
class SensorDepth:
    raw: np.ndarray      # (H, W) uint16 disparity, 2047 = no reading
    mm: np.ndarray       # (H, W) uint16 millimetres, 0 = no reading

    @property
    def valid(self) -> np.ndarray:
        return self.mm > 0


def projector_shadow(depth_m: np.ndarray, fx: float, baseline_m: float) -> np.ndarray:
    """(H, W) bool: pixels the projector, baseline_m to the sensor's right, cannot light.

    depth_m: ideal depth, inf (or any non-finite / non-positive value) where nothing is.
    """
    h, w = depth_m.shape
    z = np.asarray(depth_m, dtype=np.float32)
    with np.errstate(divide="ignore", invalid="ignore"):
        shift = np.where(np.isfinite(z) & (z > 0), np.float32(fx * baseline_m) / z, 0.0)
    up = np.arange(w, dtype=np.float32)[None, :] - shift
    # running minimum of the projector column over the pixels strictly to the right
    right = np.minimum.accumulate(up[:, ::-1], axis=1)[:, ::-1]
    beyond = np.empty_like(right)
    beyond[:, :-1] = right[:, 1:]
    beyond[:, -1] = np.inf
    return (up >= beyond) & (shift > 0)


def depth_edges(depth_m: np.ndarray, rel: float, absolute: float) -> np.ndarray:
    """(H, W) bool: pixels with a 4-neighbour more than rel * depth + absolute away."""
    z = np.where(np.isfinite(depth_m), depth_m, np.float32(1e3)).astype(np.float32)
    edge = np.zeros(z.shape, dtype=bool)
    for a, b in (((slice(None), slice(1, None)), (slice(None), slice(None, -1))),
                 ((slice(1, None), slice(None)), (slice(None, -1), slice(None)))):
        za, zb = z[a], z[b]
        jump = np.abs(za - zb) > np.minimum(za, zb) * rel + absolute
        edge[a] |= jump
        edge[b] |= jump
    return edge


def sense(depth_m: np.ndarray, cos: np.ndarray | None, camera: Camera,
          model: DisparityModel, noise: KinectNoise | None,
          rng: np.random.Generator | None = None) -> SensorDepth:
    """The sensor's reading of an ideal depth image (see the module docstring).

    noise=None: range limits and disparity rounding only (no shadow, dropouts or noise).
    """
    z = np.asarray(depth_m, dtype=np.float32)
    params = noise or KinectNoise()
    valid = np.isfinite(z) & (z >= params.min_depth_m) & (z <= params.max_depth_m)
    mm = z * np.float32(1000.0)
    if noise is not None:
        if rng is None:
            raise ValueError("a noise model needs a random generator")
        if noise.shadow:
            b = noise.baseline_m
            if b is None:
                b = model.calibration.zero_plane.dcmos_emitter_dist / 100.0
            valid &= ~projector_shadow(z, camera.intrinsics.fx, b)
        if noise.edge_dropout > 0:
            candidates = np.flatnonzero(depth_edges(z, noise.edge_jump_rel, noise.edge_jump_m)
                                        & valid)
            drop = candidates[rng.random(candidates.size) < noise.edge_dropout]
            valid.ravel()[drop] = False
        if cos is not None:
            c0 = math.cos(math.radians(noise.grazing_start_deg))
            c1 = math.cos(math.radians(noise.grazing_end_deg))
            grazing = np.flatnonzero(valid & (cos < c0))
            p = np.clip((c0 - cos.ravel()[grazing]) / (c0 - c1), 0.0, 1.0)
            valid.ravel()[grazing[rng.random(grazing.size) < p]] = False
    pix = np.flatnonzero(valid)
    disparity = model.disparity(mm.ravel()[pix])
    if noise is not None and noise.disparity_sigma > 0:
        sigma = np.full(pix.size, noise.disparity_sigma, dtype=np.float32)
        if noise.angle_noise and cos is not None:
            steep = np.flatnonzero(cos.ravel()[pix] < 0.5)          # beyond 60°
            if steep.size:
                theta = np.arccos(np.clip(cos.ravel()[pix[steep]], 0.0, 1.0))
                zs = z.ravel()[pix[steep]]
                extra_mm = 0.1 / np.sqrt(zs) * theta ** 2 / np.maximum(np.pi / 2 - theta, 1e-3) ** 2
                step = np.maximum(model.step_mm(mm.ravel()[pix[steep]]), 1e-3)
                sigma[steep] = np.sqrt(sigma[steep] ** 2 + (extra_mm / step) ** 2)
        disparity = disparity + sigma * rng.standard_normal(pix.size, dtype=np.float32)
    raw_values = np.clip(np.rint(disparity), model.raw_min, model.raw_max).astype(np.uint16)
    raw = np.full(z.shape, RAW_NO_READING, dtype=np.uint16)
    raw.ravel()[pix] = raw_values
    out_mm = model.table[raw]
    return SensorDepth(raw, out_mm)

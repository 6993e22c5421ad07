"""A played take seen from an orbiting camera: a small software 3D projection to the grid.

Points come in camera space (metres; +X the sensor's left, +Y up, +Z out of the sensor, as
takes store them). The orbit camera looks at a target point from `distance_m` away; with yaw and
pitch 0 it looks along +Z as the sensor does, so a played take first appears as it was seen.
Yaw turns about the vertical through the target, pitch raises the camera (looking down).
Projection is a pinhole with the Kinect depth camera's field of view onto a grid of square
pixels: x across, y down, as in `drawing`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..skeleton import JOINT_INDEX, TrackingState

FOV_DEG = 58.5                 # the Kinect v1 depth camera's horizontal field of view
NEAR_M = 0.1                   # nothing closer to the camera than this is drawn
FEET = (JOINT_INDEX["FootLeft"], JOINT_INDEX["FootRight"], JOINT_INDEX["AnkleLeft"],
        JOINT_INDEX["AnkleRight"])


@dataclass(frozen=True)
class Orbit:
    """Where the camera is, around the target."""

    yaw_deg: float = 0.0
    pitch_deg: float = 10.0
    distance_m: float = 3.0

    MIN_DISTANCE = 0.8
    MAX_DISTANCE = 12.0

    def turned(self, yaw_deg: float = 0.0, pitch_deg: float = 0.0) -> "Orbit":
        return replace(self, yaw_deg=(self.yaw_deg + yaw_deg + 180.0) % 360.0 - 180.0,
                       pitch_deg=min(max(self.pitch_deg + pitch_deg, -80.0), 80.0))

    def zoomed(self, factor: float) -> "Orbit":
        """Closer for a factor below 1."""
        return replace(self, distance_m=min(max(self.distance_m * factor, self.MIN_DISTANCE),
                                            self.MAX_DISTANCE))


def rotation(orbit: Orbit) -> np.ndarray:
    """(3, 3): camera space offsets from the target to view space (yaw, then pitch)."""
    y, p = math.radians(orbit.yaw_deg), math.radians(orbit.pitch_deg)
    yaw = np.array([[math.cos(y), 0.0, math.sin(y)], [0.0, 1.0, 0.0], [-math.sin(y), 0.0, math.cos(y)]])
    # Raising the camera: what lies beyond the target rises on the screen.
    pitch = np.array([[1.0, 0.0, 0.0], [0.0, math.cos(p), math.sin(p)], [0.0, -math.sin(p), math.cos(p)]])
    return pitch @ yaw


def to_view(points: np.ndarray, target: np.ndarray, orbit: Orbit) -> np.ndarray:
    """(..., 3) camera space -> (..., 3) view space: +Z away from the orbit camera."""
    with np.errstate(invalid="ignore", over="ignore"):     # NaN stays NaN: "not there"
        view = (np.asarray(points, dtype=np.float64) - target) @ rotation(orbit).T
    view[..., 2] += orbit.distance_m
    return view


def focal_px(width_px: int, fov_deg: float = FOV_DEG) -> float:
    return width_px / 2 / math.tan(math.radians(fov_deg) / 2)


def project_view(view: np.ndarray, width_px: int, height_px: int) -> np.ndarray:
    """(..., 3) view space -> (..., 2) pixel (x, y); NaN for points nearer than NEAR_M."""
    f = focal_px(width_px)
    z = view[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        x = width_px / 2 - f * view[..., 0] / z
        y = height_px / 2 - f * view[..., 1] / z
    out = np.stack([x, y], axis=-1)
    out[z < NEAR_M] = np.nan
    return out


def project(points: np.ndarray, target: np.ndarray, orbit: Orbit, width_px: int,
            height_px: int) -> tuple[np.ndarray, np.ndarray]:
    """(N, 3) camera space -> ((N, 2) pixel positions, (N,) distance from the camera)."""
    view = to_view(points, target, orbit)
    return project_view(view, width_px, height_px), view[..., 2]


def project_segments(segments: np.ndarray, target: np.ndarray, orbit: Orbit, width_px: int,
                     height_px: int) -> np.ndarray:
    """(K, 2, 3) segments in camera space -> (K, 2, 2) pixel end points, each cut at the near
    plane so a floor line that passes beside the camera is still drawn up to it (NaN when
    all of a segment is behind it)."""
    view = to_view(segments, target, orbit)
    a, b = view[:, 0].copy(), view[:, 1].copy()
    za, zb = a[:, 2], b[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        s = (NEAR_M - za) / (zb - za)
    cut_a = (za < NEAR_M) & (zb >= NEAR_M)
    cut_b = (zb < NEAR_M) & (za >= NEAR_M)
    a[cut_a] = a[cut_a] + (b[cut_a] - a[cut_a]) * s[cut_a, None]
    b[cut_b] = a[cut_b] + (b[cut_b] - a[cut_b]) * s[cut_b, None]
    a[cut_a, 2] = NEAR_M
    b[cut_b, 2] = NEAR_M
    return np.stack([project_view(a, width_px, height_px), project_view(b, width_px, height_px)], axis=1)


def floor_height(positions: np.ndarray, states: np.ndarray) -> float:
    """The floor's Y in camera space: a low percentile of the seen feet and ankles (a foot
    lifted in a step does not lift the floor). positions (N, 20, 3), states (N, 20)."""
    seen = states[:, FEET] != TrackingState.NOT_TRACKED
    heights = positions[:, FEET, 1][seen]
    if heights.size == 0:
        seen_any = states != TrackingState.NOT_TRACKED
        return float(positions[..., 1][seen_any].min() if seen_any.any() else -1.0)
    return float(np.percentile(heights, 5))


def floor_grid(centre: np.ndarray, floor_y: float, half_size_m: float = 1.5,
               step_m: float = 0.75) -> np.ndarray:
    """(K, 2, 3) the lines of a square floor grid around `centre` (x, z) at height `floor_y`."""
    ticks = np.arange(-half_size_m, half_size_m + 1e-9, step_m)
    cx, cz = float(centre[0]), float(centre[2])
    lines = []
    for t in ticks:
        lines.append([[cx + t, floor_y, cz - half_size_m], [cx + t, floor_y, cz + half_size_m]])
        lines.append([[cx - half_size_m, floor_y, cz + t], [cx + half_size_m, floor_y, cz + t]])
    return np.array(lines, dtype=np.float64)


def take_centre(positions: np.ndarray) -> np.ndarray:
    """Where the orbit camera looks: the median HipCenter of a take, (N, 20, 3) -> (3,)."""
    hips = positions[:, JOINT_INDEX["HipCenter"]]
    seen = np.all(np.isfinite(hips), axis=1) & np.any(hips != 0, axis=1)
    return np.median(hips[seen], axis=0) if seen.any() else np.array([0.0, 0.0, 2.5])

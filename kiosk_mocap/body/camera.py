"""The Kinect v1 depth camera as a pinhole in a room.

Room (world) frame: metres, origin on the floor straight below the sensor, +Y up, +Z the
horizontal direction the sensor faces, +X to the sensor's left (so the camera frame at zero
tilt is the world frame lifted by the sensor height). Camera frame: the SDK's skeleton space
(docs/conventions.md): +Z out of the lens, +Y up, +X to the sensor's left. A positive tilt pitches the
sensor up, as the motor's positive angles do.

Pixels follow `kiosk_mocap.sensor.depth.DepthIntrinsics.unproject`: column u grows to the
sensor's right, row v downwards, x = -(u - cx) z / fx, y = -(v - cy) z / fy, and a depth value is
the camera-frame Z (not the distance along the ray), as the Kinect reports it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..sensor.depth import (FALLBACK_CALIBRATION, DepthCalibration, DepthIntrinsics,
                            intrinsics_from_calibration)

FULL_WIDTH, FULL_HEIGHT = 640, 480
RESOLUTIONS = ((640, 480), (320, 240))


def kinect_intrinsics(width: int = FULL_WIDTH, calibration: DepthCalibration | None = None
                      ) -> DepthIntrinsics:
    """The depth intrinsics of a Kinect v1 at 640x480 or the 320x240 mode.

    640x480 is libfreenect's model of the calibration (f = ZPD / (2 ZPPS), principal point at
    the centre, `intrinsics_from_calibration`); 320x240 bins 2x2 pixels, so focal lengths halve
    and pixel centres move: c' = (c + 0.5) / 2 - 0.5. Smaller sizes (160x120, for quick tests)
    bin the same way.
    """
    base = intrinsics_from_calibration(calibration or FALLBACK_CALIBRATION)
    if width == FULL_WIDTH:
        return base
    if width <= 0 or FULL_WIDTH % width:
        raise ValueError(f"the width must divide 640 (640, 320, 160, ...), not {width}")
    k = width / FULL_WIDTH
    height = int(round(FULL_HEIGHT * k))
    return DepthIntrinsics(fx=base.fx * k, fy=base.fy * k, cx=(base.cx + 0.5) * k - 0.5,
                           cy=(base.cy + 0.5) * k - 0.5, width=width, height=height)


@dataclass(frozen=True)
class Camera:
    intrinsics: DepthIntrinsics
    height_m: float = 0.8       # lens above the floor
    tilt_deg: float = 0.0       # pitch, up positive

    @property
    def width(self) -> int:
        return self.intrinsics.width

    @property
    def shape(self) -> tuple[int, int]:
        return (self.intrinsics.height, self.intrinsics.width)

    @cached_property
    def rotation(self) -> np.ndarray:
        """Columns: the camera's x, y, z axes in the world frame."""
        t = math.radians(self.tilt_deg)
        c, s = math.cos(t), math.sin(t)
        return np.array([[1.0, 0.0, 0.0], [0.0, c, s], [0.0, -s, c]])

    @property
    def position(self) -> np.ndarray:
        return np.array([0.0, self.height_m, 0.0])

    def world_to_camera(self, points: np.ndarray) -> np.ndarray:
        return (np.asarray(points, dtype=np.float64) - self.position) @ self.rotation

    def camera_to_world(self, points: np.ndarray) -> np.ndarray:
        return np.asarray(points, dtype=np.float64) @ self.rotation.T + self.position

    @cached_property
    def ray_x(self) -> np.ndarray:
        """(W,) camera-frame x of the ray through each column at z = 1."""
        i = self.intrinsics
        return (-(np.arange(i.width) - i.cx) / i.fx)

    @cached_property
    def ray_y(self) -> np.ndarray:
        """(H,) camera-frame y of the ray through each row at z = 1."""
        i = self.intrinsics
        return (-(np.arange(i.height) - i.cy) / i.fy)

    def project(self, points_camera: np.ndarray) -> np.ndarray:
        """(..., 3) camera-frame points -> (..., 2) pixel (u, v); points behind give nan."""
        p = np.asarray(points_camera, dtype=np.float64)
        z = np.where(p[..., 2] > 1e-9, p[..., 2], np.nan)
        i = self.intrinsics
        return np.stack([i.cx - i.fx * p[..., 0] / z, i.cy - i.fy * p[..., 1] / z], axis=-1)

    def floor_plane(self) -> np.ndarray:
        """(a, b, c, d) with a x + b y + c z + d = height above the floor, camera frame."""
        up = self.rotation[1]          # world +Y in camera coordinates
        return np.array([up[0], up[1], up[2], self.height_m])


def camera_for(width: int = 320, height_m: float = 0.8, tilt_deg: float = 0.0,
               calibration: DepthCalibration | None = None) -> Camera:
    return Camera(kinect_intrinsics(width, calibration), height_m, tilt_deg)

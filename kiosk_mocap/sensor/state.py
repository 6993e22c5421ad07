"""Motor / accelerometer state as the sensor reports it."""

from __future__ import annotations

import math
from dataclasses import dataclass

from .protocol import COUNTS_PER_G, STANDARD_GRAVITY, TILT_STATUS_LIMIT, TILT_STATUS_MOVING

TILT_STATUS_NAMES = {0: "stopped", TILT_STATUS_LIMIT: "at limit", TILT_STATUS_MOVING: "moving"}


@dataclass(frozen=True)
class TiltState:
    """libfreenect's freenect_raw_tilt_state: accelerometer counts, tilt in half-degrees."""
    accel_x: int
    accel_y: int
    accel_z: int
    tilt_half_degrees: int
    status: int = 0
    counts_per_g: float = COUNTS_PER_G

    @property
    def tilt_degrees(self) -> float:
        return self.tilt_half_degrees / 2.0

    @property
    def acceleration(self) -> tuple[float, float, float]:
        """What the accelerometer reads, m/s^2 in the sensor's frame (libfreenect's
        freenect_get_mks_accel): at rest the push of the stand, +Y (up) on a level sensor."""
        k = STANDARD_GRAVITY / self.counts_per_g
        return (self.accel_x * k, self.accel_y * k, self.accel_z * k)

    @property
    def gravity(self) -> tuple[float, float, float]:
        """The way things fall, m/s^2 in the sensor's frame: the reading at rest turned round,
        (0, -9.8, 0) on a level sensor, as the Kinect SDK's AccelerometerGetCurrentReading
        reports it (in g) and as a take's gravity is kept."""
        return tuple(0.0 - a for a in self.acceleration)

    @property
    def status_name(self) -> str:
        return TILT_STATUS_NAMES.get(self.status, f"status {self.status}")

    @property
    def pitch_from_gravity_deg(self) -> float:
        x, y, z = self.acceleration
        return math.degrees(math.atan2(z, y)) if (y or z) else 0.0

"""A virtual Kinect v1 behind the USB transport seam.

It enumerates as the real sensor's USB devices (camera, motor on a 1414, audio), answers the
camera command protocol byte for byte (framing, tags, register writes and reads, calibration
replies), streams depth as isochronous packets with the real headers, flags, sequence numbers
and 60 MHz timestamps, keeps motor / LED / accelerometer state, and injects faults on demand.
Behaviour the protocol notes do not pin down is modelled, and marked so where it is modelled.

- `devices`: the camera, motor and audio devices and their replies;
- `kinect`: `VirtualKinect` (one sensor: its devices, state, faults and depth schedule),
  `Faults`, `VirtualStats`;
- `bus`: `VirtualTransport`, `VirtualHandle` and the isochronous stream (the host's side).
"""

from __future__ import annotations

from .bus import VirtualHandle, VirtualTransport
from .devices import ISO_STATUS_ERROR, STATUS_FAIL
from .kinect import REALISTIC_CALIBRATION, Faults, VirtualKinect, VirtualStats

__all__ = ["ISO_STATUS_ERROR", "REALISTIC_CALIBRATION", "STATUS_FAIL", "Faults", "VirtualHandle",
           "VirtualKinect", "VirtualStats", "VirtualTransport"]

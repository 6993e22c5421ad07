"""The 20 Kinect v1 joints, their hierarchy, tracking states and the Take value.

Joint order is the Kinect SDK v1 (NUI) order and is used as the array index everywhere.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Any

import numpy as np

JOINT_NAMES: tuple[str, ...] = (
    "HipCenter", "Spine", "ShoulderCenter", "Head",
    "ShoulderLeft", "ElbowLeft", "WristLeft", "HandLeft",
    "ShoulderRight", "ElbowRight", "WristRight", "HandRight",
    "HipLeft", "KneeLeft", "AnkleLeft", "FootLeft",
    "HipRight", "KneeRight", "AnkleRight", "FootRight",
)
JOINT_COUNT = len(JOINT_NAMES)
JOINT_INDEX: dict[str, int] = {name: i for i, name in enumerate(JOINT_NAMES)}

# Parent of each joint; -1 for the root (HipCenter).
PARENTS = np.array([-1, 0, 1, 2, 2, 4, 5, 6, 2, 8, 9, 10, 0, 12, 13, 14, 0, 16, 17, 18])
CHILDREN: tuple[tuple[int, ...], ...] = tuple(
    tuple(int(c) for c in np.flatnonzero(PARENTS == j)) for j in range(JOINT_COUNT)
)
# Bone i joins PARENTS[BONE_CHILD[i]] to BONE_CHILD[i]; one bone per non-root joint.
BONE_CHILD = np.arange(1, JOINT_COUNT)
BONE_PARENT = PARENTS[1:]

# The joint on the other side of the body (itself for joints on the midline).
MIRROR = np.array([JOINT_INDEX[n.replace("Left", "\0").replace("Right", "Left").replace("\0", "Right")]
                   for n in JOINT_NAMES])


class TrackingState(enum.IntEnum):
    """As the Kinect SDK's JointTrackingState."""

    NOT_TRACKED = 0
    INFERRED = 1
    TRACKED = 2


@dataclass
class Take:
    """A recorded motion: per frame a time and 20 joint positions with tracking states.

    times      (N,)        float64 seconds from the first frame
    positions  (N, 20, 3)  float64 metres, camera space (see docs/conventions.md)
    states     (N, 20)     uint8 TrackingState values
    meta       what the XML cannot hold (sensor, gravity, dropped frames, source, ...);
               it travels in the JSON sidecar.
    """

    times: np.ndarray
    positions: np.ndarray
    states: np.ndarray
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.times = np.asarray(self.times, dtype=np.float64)
        self.positions = np.asarray(self.positions, dtype=np.float64)
        self.states = np.asarray(self.states, dtype=np.uint8)
        n = len(self.times)
        if self.times.shape != (n,):
            raise ValueError(f"times must be 1-D, got shape {self.times.shape}")
        if self.positions.shape != (n, JOINT_COUNT, 3):
            raise ValueError(f"positions must be ({n}, {JOINT_COUNT}, 3), got {self.positions.shape}")
        if self.states.shape != (n, JOINT_COUNT):
            raise ValueError(f"states must be ({n}, {JOINT_COUNT}), got {self.states.shape}")

    def __len__(self) -> int:
        return len(self.times)

    @property
    def duration(self) -> float:
        return float(self.times[-1] - self.times[0]) if len(self) else 0.0

    def gravity(self) -> np.ndarray | None:
        """The measured gravity direction in camera space, if the take has one."""
        g = self.meta.get("gravity")
        return None if g is None else np.asarray(g, dtype=np.float64)

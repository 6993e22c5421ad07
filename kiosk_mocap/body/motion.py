"""Motions for the performer: any take (BVH through the importer, or a Kinect XML take) turned
into a 30 Hz sequence of poses in a performer frame, scaled to a body and placed in a room.

Performer frame: metres, +Y up, the floor at y = 0 (the lowest the body's soles get over the
clip), the clip's average root position straight above the origin, the performer facing -Z
as a person facing the sensor does in camera space (both the BVH importer and a Kinect take
leave them that way). Room placement turns them by `yaw` about the vertical (positive: to
their left, counter-clockwise seen from above) and moves them to (x, 0, distance).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..motion.rest_pose import fill_untracked
from ..motion.space import levelling_rotation
from ..skeleton import JOINT_COUNT, JOINT_INDEX, JOINT_NAMES, MIRROR, Take, TrackingState
from .model import BodyShape, build_body, lowest_point, skeleton_stature

FRAME_RATE = 30.0
_FLOOR_SAMPLES = 240


def load_motion(path: str | os.PathLike) -> Take:
    """A take from a BVH file (through the importer) or a Kinect XML take."""
    from ..formats import detect
    fmt = detect.detect_format(path)
    if fmt == "bvh":
        from ..formats.bvh_import import import_bvh
        return import_bvh(path)
    if fmt == "kinect-xml":
        from ..formats.kinect_xml import read_take
        return read_take(path)
    raise InputError(f"is a {fmt} file; render reads BVH or Kinect XML takes", path,
                     hint=f"turn it into a take first: kiosk-mocap import {os.fspath(path)}")


def complete_positions(take: Take, source: str | os.PathLike | None = None) -> np.ndarray:
    """(N, 20, 3) positions with NotTracked joints filled in time; an InputError when a joint
    is never seen (the body cannot be built without it) or positions are not finite."""
    if len(take) == 0:
        raise InputError("the motion has no frames", source)
    positions = take.positions.copy()
    never = fill_untracked(take.times, positions, take.states)
    if never.size:
        names = ", ".join(JOINT_NAMES[j] for j in never)
        raise InputError(f"cannot build a body: joint{'s' if never.size > 1 else ''} {names} "
                         f"never tracked in the motion", source,
                         hint="render needs every one of the 20 Kinect joints")
    if not np.isfinite(positions).all():
        raise InputError("the motion has positions that are not finite numbers", source)
    return positions


def resample(times: np.ndarray, positions: np.ndarray, rate: float = FRAME_RATE
             ) -> tuple[np.ndarray, np.ndarray]:
    """Linear interpolation of positions (N, 20, 3) at `rate` Hz from the first time."""
    times = np.asarray(times, dtype=np.float64)
    if len(times) == 1:
        return np.zeros(1), positions[:1].copy()
    if np.any(np.diff(times) < 0):
        raise InputError("the motion's frame times go backwards")
    t0 = times[0]
    count = int(math.floor((times[-1] - t0) * rate + 1e-9)) + 1
    out_t = np.arange(count) / rate
    idx = np.clip(np.searchsorted(times - t0, out_t, side="right") - 1, 0, len(times) - 2)
    span = times[idx + 1] - times[idx]
    w = np.where(span > 0, (out_t + t0 - times[idx]) / np.where(span > 0, span, 1.0), 0.0)
    w = np.clip(w, 0.0, 1.0)[:, None, None]
    return out_t, positions[idx] * (1 - w) + positions[idx + 1] * w


def mirror_positions(positions: np.ndarray) -> np.ndarray:
    """The mirror-image motion (x -> -x, left and right joints swapped): another performer."""
    out = positions[..., MIRROR, :].copy()
    out[..., 0] *= -1.0
    return out


def rotation_y(degrees: float) -> np.ndarray:
    a = math.radians(degrees)
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


@dataclass
class Motion:
    """A motion at 30 Hz in the performer frame, at the size of its own performer."""
    times: np.ndarray           # (F,)
    positions: np.ndarray       # (F, 20, 3)
    stature: float              # the performer's standing height, metres
    source: str | None = None

    def __len__(self) -> int:
        return len(self.times)

    @classmethod
    def from_take(cls, take: Take, source: str | os.PathLike | None = None,
                  rate: float = FRAME_RATE) -> "Motion":
        positions = complete_positions(take, source)
        level = levelling_rotation(take.gravity())
        positions = positions @ level.T
        times, positions = resample(take.times, positions, rate)
        root = positions[:, JOINT_INDEX["HipCenter"]]
        positions = positions - np.array([root[:, 0].mean(), 0.0, root[:, 2].mean()])
        stature = skeleton_stature(positions)
        if not (0.5 < stature < 3.0):
            raise InputError(f"the motion's skeleton is {stature:.2f} m tall, which is no person; "
                             "are its units right?", source)
        motion = cls(times, positions, stature, None if source is None else os.fspath(source))
        # put the soles (of an average body of this performer's size) on the floor
        shape = BodyShape(height=float(np.clip(stature, 1.0, 2.3)))
        positions[..., 1] -= motion._floor(shape, positions)
        return motion

    @classmethod
    def load(cls, path: str | os.PathLike) -> "Motion":
        return cls.from_take(load_motion(path), path)

    @staticmethod
    def _floor(shape: BodyShape, positions: np.ndarray) -> float:
        up = np.array([0.0, 1.0, 0.0])
        frames = np.unique(np.linspace(0, len(positions) - 1,
                                       min(len(positions), _FLOOR_SAMPLES)).astype(int))
        lows = [lowest_point(build_body(positions[f], shape), up) for f in frames]
        return float(np.percentile(lows, 2)) if len(lows) > 3 else float(min(lows))

    def scaled_to(self, height: float) -> np.ndarray:
        """Positions (F, 20, 3) of this motion performed by someone `height` tall: scaled about
        the performer origin, so feet stay on the floor."""
        return self.positions * (height / self.stature)

    def mirrored(self) -> "Motion":
        return Motion(self.times, mirror_positions(self.positions), self.stature, self.source)


@dataclass
class Placement:
    """Where and how a performer stands in the room, and when their motion starts."""
    distance: float = 2.5       # along the room's +Z, metres from the sensor
    x: float = 0.0              # to the sensor's left, metres
    yaw_deg: float = 0.0
    time_offset: int = 0        # frames into the motion at the first output frame
    loop: bool = False          # wrap around the motion (extra people) instead of ending

    def world(self, positions: np.ndarray) -> np.ndarray:
        """Performer-frame positions (..., 3) -> room frame."""
        return positions @ rotation_y(self.yaw_deg).T + np.array([self.x, 0.0, self.distance])


@dataclass
class Performer:
    motion: Motion
    shape: BodyShape
    placement: Placement

    def __post_init__(self) -> None:
        scaled = self.motion.scaled_to(self.shape.height)
        scaled[..., 1] -= Motion._floor(self.shape, scaled)     # soles of this body on the floor
        self._room = self.placement.world(scaled)

    @property
    def frame_count(self) -> int:
        return len(self.motion)

    def room_positions(self) -> np.ndarray:
        return self._room

    def pose(self, frame: int) -> np.ndarray | None:
        """Room-frame joints (20, 3) at output frame `frame`, or None when the motion is over."""
        f = frame + self.placement.time_offset
        n = len(self._room)
        if self.placement.loop:
            f %= n
        elif not 0 <= f < n:
            return None
        return self._room[f]


def truth_take(times: np.ndarray, positions_camera: np.ndarray | None, meta: dict) -> Take:
    """The ground-truth take: every joint Tracked (or, with no performer, NotTracked at 0)."""
    n = len(times)
    if positions_camera is None:
        return Take(times, np.zeros((n, JOINT_COUNT, 3)),
                    np.full((n, JOINT_COUNT), TrackingState.NOT_TRACKED, np.uint8), meta)
    return Take(times, positions_camera,
                np.full((n, JOINT_COUNT), TrackingState.TRACKED, np.uint8), meta)

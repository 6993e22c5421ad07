"""Setting a scene from a few options: the performer, extra people, furniture, the sensor.

Used by `kiosk-mocap render` and by the virtual Kinect's performer source, so both place
people the same way:

- the performer stands `distance` metres in front of the sensor (their average root
  position), turned by `yaw` degrees, with a body of `body` ("average" or a seed);
- each further person (people - 1 of them) performs the same motion, mirrored for every
  other one, started a share of the clip later and looped, with a body drawn from `seed`,
  in a lane beside and behind the performer (lanes alternate sides, 1.1 m apart, each pair
  0.8 m farther back), so bodies never meet;
- `boxes` boxes of furniture (sizes and places drawn from `seed`) stand where nobody's path
  comes within 0.6 m;
- the back wall stands 0.5 m behind the farthest anyone gets (at least 4 m away) unless
  given.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from ..skeleton import JOINT_INDEX
from .camera import Camera, kinect_intrinsics
from .model import BodyShape
from .motion import Motion, Performer, Placement
from .noise import KinectNoise
from .scene import Box, Room
from .sequence import Sequence


@dataclass
class StageOptions:
    distance: float = 2.5
    yaw_deg: float = 0.0
    x: float = 0.0
    sensor_height: float = 0.8
    tilt_deg: float = 0.0
    body: str | int = "average"
    people: int = 1
    boxes: int = 0
    wall: float | None | str = "auto"     # metres, None (no wall) or "auto"
    noise: bool = True
    seed: int = 0
    width: int = 640
    calibration: object | None = None

    def check(self) -> None:
        if not (math.isfinite(self.distance) and self.distance > 0):
            raise InputError(f"the distance must be a positive number of metres, not {self.distance}")
        if not (math.isfinite(self.sensor_height) and self.sensor_height > 0):
            raise InputError(f"the sensor height must be above the floor, not {self.sensor_height} m")
        if not (math.isfinite(self.tilt_deg) and abs(self.tilt_deg) <= 60):
            raise InputError(f"the tilt must be within -60..60 degrees, not {self.tilt_deg}")
        if not math.isfinite(self.yaw_deg) or not math.isfinite(self.x):
            raise InputError("the heading and position must be finite numbers")
        if not 0 <= self.people <= 6:
            raise InputError(f"--people must be 0..6 (the Kinect tracks up to 6), not {self.people}")
        if not 0 <= self.boxes <= 12:
            raise InputError(f"--boxes must be 0..12, not {self.boxes}")


def body_shape(body: str | int, rng: np.random.Generator | None = None) -> BodyShape:
    if body == "average":
        return BodyShape.average()
    try:
        seed = int(body)
    except (TypeError, ValueError):
        raise InputError(f"--body must be 'average' or a whole number (a seed), not {body!r}")
    return BodyShape.random(seed)


def extra_placement(i: int, main: Placement, frames: int, people: int) -> Placement:
    lane = (i + 1) // 2
    side = 1.0 if i % 2 else -1.0
    return Placement(distance=main.distance + 0.8 * lane, x=main.x + side * 1.1 * lane,
                     yaw_deg=main.yaw_deg,
                     time_offset=(i * frames) // max(people, 1), loop=True)


def build_performers(motion: Motion, options: StageOptions) -> list[Performer]:
    rng = np.random.default_rng(options.seed)
    main = Placement(distance=options.distance, x=options.x, yaw_deg=options.yaw_deg)
    performers = []
    if options.people >= 1:
        performers.append(Performer(motion, body_shape(options.body), main))
    for i in range(1, options.people):
        m = motion.mirrored() if i % 2 else motion
        performers.append(Performer(m, BodyShape.random(rng), extra_placement(i, main, len(motion),
                                                                            options.people)))
    return performers


def _paths(performers: list[Performer], motion: Motion, options: StageOptions) -> np.ndarray:
    """(N, 2) room (x, z) positions anyone's root passes through (the performer's path even
    with nobody on stage, so furniture does not depend on --people)."""
    pts = [p.room_positions()[:, JOINT_INDEX["HipCenter"]][:, [0, 2]] for p in performers]
    if not pts:
        main = Placement(distance=options.distance, x=options.x, yaw_deg=options.yaw_deg)
        pts = [main.world(motion.positions)[:, JOINT_INDEX["HipCenter"]][:, [0, 2]]]
    return np.concatenate(pts)


def place_boxes(count: int, paths: np.ndarray, wall: float, rng: np.random.Generator,
                clearance: float = 0.6) -> tuple[Box, ...]:
    boxes = []
    for _ in range(count * 40):
        if len(boxes) == count:
            break
        w, d, h = rng.uniform((0.3, 0.3, 0.3), (1.2, 0.8, 1.2))
        x = rng.uniform(-2.2, 2.2)
        z = rng.uniform(1.2, max(wall - d / 2 - 0.05, 1.3))
        yaw = rng.uniform(-30, 30)
        reach = math.hypot(w, d) / 2 + clearance
        if np.min(np.hypot(paths[:, 0] - x, paths[:, 1] - z)) < reach:
            continue
        if any(math.hypot(b.x - x, b.z - z) < (math.hypot(b.width, b.depth) + math.hypot(w, d)) / 2
               for b in boxes):
            continue
        boxes.append(Box(float(x), float(z), float(w), float(d), float(h), float(yaw)))
    return tuple(boxes)


def build_room(performers: list[Performer], motion: Motion, options: StageOptions) -> Room:
    paths = _paths(performers, motion, options)
    if options.wall == "auto":
        far = max([float(p.room_positions()[..., 2].max()) for p in performers]
                  + [float(paths[:, 1].max())])
        wall = max(4.0, far + 0.5)
    else:
        wall = options.wall
    rng = np.random.default_rng([options.seed, 7])
    boxes = place_boxes(options.boxes, paths, wall if wall is not None else 5.0, rng)
    return Room(wall=wall, floor=True, boxes=boxes)


def build_sequence(motion: Motion, options: StageOptions) -> Sequence:
    options.check()
    performers = build_performers(motion, options)
    room = build_room(performers, motion, options)
    camera = Camera(kinect_intrinsics(options.width, options.calibration), options.sensor_height,
                    options.tilt_deg)
    noise = KinectNoise() if options.noise else None
    return Sequence(camera, room, performers, noise=noise, seed=options.seed,
                    calibration=options.calibration, frame_count=len(motion))


@dataclass
class ViewReport:
    frames: int
    partly_out: int                 # frames with some joint outside the view or range
    wholly_out: list[int] = field(default_factory=list)   # frames with no joint in view


def check_view(sequence: Sequence, performer: int = 0, min_m: float = 0.5,
               max_m: float = 4.5) -> ViewReport:
    """Which frames show the performer: a joint is in view when it projects inside the image
    and lies within the sensor's range."""
    cam = sequence.camera
    p = sequence.performers[performer]
    joints = cam.world_to_camera(p.room_positions())             # (F, 20, 3)
    uv = cam.project(joints)
    h, w = cam.shape
    inside = (joints[..., 2] >= min_m) & (joints[..., 2] <= max_m) & \
        (uv[..., 0] >= 0) & (uv[..., 0] < w) & (uv[..., 1] >= 0) & (uv[..., 1] < h)
    inside &= np.isfinite(uv).all(axis=-1)
    frames = min(len(joints), sequence.frame_count)
    inside = inside[:frames]
    return ViewReport(frames, int((~inside.all(axis=1)).sum()),
                      [int(f) for f in np.flatnonzero(~inside.any(axis=1))])

"""A room seen by the Kinect: floor, back wall, boxes for furniture, and people.

The static part (floor, wall, boxes) is cast once per camera (`Background`); each frame then
casts the people's solids against it, so occlusion between body parts, between people and
between people and furniture is the z-test of one depth buffer.

`Render` holds the ideal (noise-free) result: depth in metres (inf where the ray meets
nothing), the cosine between each ray and the surface normal it meets (for the noise model's
grazing-angle dropouts), the person at each pixel (1, 2, ...; 0 = not a person) and the
body-part label (`parts`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .camera import Camera
from .model import BodyShape, Solids, build_body
from .raycast import NEAR, draw_solids, surface

KIND_NONE, KIND_FLOOR, KIND_WALL, KIND_BOX = 0, 1, 2, 3


@dataclass(frozen=True)
class Box:
    """A box standing on the floor: centre (x, z) in the room frame, size in metres, turned
    by yaw degrees about the vertical."""
    x: float
    z: float
    width: float
    depth: float
    height: float
    yaw_deg: float = 0.0

    def __post_init__(self) -> None:
        if not all(math.isfinite(v) for v in (self.x, self.z, self.yaw_deg)) or \
                not all(math.isfinite(v) and v > 0 for v in (self.width, self.depth, self.height)):
            raise ValueError(f"a box needs finite position and positive size: {self}")


@dataclass(frozen=True)
class Room:
    """floor: whether there is one (y = 0); wall: distance of the back wall (a vertical plane
    facing the sensor) along the room's +Z, or None for none."""
    wall: float | None = 4.0
    floor: bool = True
    boxes: tuple[Box, ...] = ()


@dataclass
class Render:
    depth: np.ndarray     # (H, W) float32 metres, inf = nothing
    cos: np.ndarray       # (H, W) float32 |cos| of the incidence angle
    person: np.ndarray    # (H, W) uint8, 0 = no one, k = the k-th person (1-based)
    part: np.ndarray      # (H, W) uint8 body-part label, 0 = not a body
    kind: np.ndarray      # (H, W) uint8 KIND_* of the surface (KIND_BOX + i: box i)


@dataclass
class Background:
    camera: Camera
    depth: np.ndarray
    cos: np.ndarray
    kind: np.ndarray


def _cast_planes(camera: Camera, room: Room):
    h, w = camera.shape
    x = camera.ray_x[None, :]
    y = camera.ray_y[:, None]
    depth = np.full((h, w), np.inf)
    cos = np.zeros((h, w))
    kind = np.zeros((h, w), dtype=np.uint8)
    norm = np.sqrt(x * x + y * y + 1.0)
    rot = camera.rotation
    if room.floor:
        a, b, c, d = camera.floor_plane()          # height = n.p + H, rays p = t d
        nd = a * x + b * y + c
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(nd < -1e-9, -d / nd, np.inf)
        hit = (t > NEAR) & (t < depth)
        depth[hit] = t[hit]
        cos = np.where(hit, np.abs(nd) / norm, cos)
        kind[hit] = KIND_FLOOR
    if room.wall is not None:
        n = rot[2]                                 # world +Z in camera coordinates
        nd = n[0] * x + n[1] * y + n[2]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(nd > 1e-9, room.wall / nd, np.inf)   # camera at world z = 0
        hit = (t > NEAR) & (t < depth)
        depth[hit] = t[hit]
        cos = np.where(hit, np.abs(nd) / norm, cos)
        kind[hit] = KIND_WALL
    for i, box in enumerate(room.boxes):
        _cast_box(camera, box, depth, cos, kind, KIND_BOX + i)
    return depth, cos, kind


def _cast_box(camera: Camera, box: Box, depth, cos, kind, label: int) -> None:
    """Slab test in the box's own frame (yawed about the vertical, centre at half height)."""
    yaw = math.radians(box.yaw_deg)
    cy_, sy_ = math.cos(yaw), math.sin(yaw)
    box_axes = np.array([[cy_, 0.0, sy_], [0.0, 1.0, 0.0], [-sy_, 0.0, cy_]])  # columns
    centre = np.array([box.x, box.height / 2, box.z])
    half = np.array([box.width, box.height, box.depth]) / 2
    to_box = box_axes.T @ camera.rotation           # camera direction -> box frame
    origin = box_axes.T @ (camera.position - centre)
    x = camera.ray_x[None, :]
    y = camera.ray_y[:, None]
    dirs = [to_box[k, 0] * x + to_box[k, 1] * y + to_box[k, 2] for k in range(3)]
    t_near = np.full(depth.shape, -np.inf)
    t_far = np.full(depth.shape, np.inf)
    axis = np.zeros(depth.shape, dtype=np.int8)
    with np.errstate(divide="ignore", invalid="ignore"):
        for k in range(3):
            d = np.broadcast_to(dirs[k], depth.shape)
            t1 = (-half[k] - origin[k]) / d
            t2 = (half[k] - origin[k]) / d
            lo = np.minimum(t1, t2)
            hi = np.maximum(t1, t2)
            parallel = np.abs(d) < 1e-12
            inside = abs(origin[k]) <= half[k]
            lo = np.where(parallel, -np.inf if inside else np.inf, lo)
            hi = np.where(parallel, np.inf if inside else -np.inf, hi)
            axis = np.where(lo > t_near, k, axis)
            t_near = np.maximum(t_near, lo)
            t_far = np.minimum(t_far, hi)
    hit = (t_near <= t_far) & (t_near > NEAR) & (t_near < depth)
    norm = np.sqrt(x * x + y * y + 1.0)
    d_axis = np.choose(axis, [np.broadcast_to(d, depth.shape) for d in dirs])
    depth[hit] = t_near[hit]
    cos[hit] = (np.abs(d_axis) / norm)[hit]
    kind[hit] = label


def render_background(camera: Camera, room: Room) -> Background:
    depth, cos, kind = _cast_planes(camera, room)
    return Background(camera, depth.astype(np.float32), cos.astype(np.float32), kind)


def render_people(background: Background, bodies: list[Solids]) -> Render:
    """People (one Solids per person, in the camera frame) in front of the background."""
    camera = background.camera
    depth = background.depth.copy()
    cos = background.cos.copy()
    kind = background.kind.copy()
    index = np.full(depth.shape, -1, dtype=np.int32)
    solids = Solids.concatenate(bodies)
    draw_solids(camera, solids, depth, index)
    person = np.zeros(depth.shape, dtype=np.uint8)
    part = np.zeros(depth.shape, dtype=np.uint8)
    pix, c, labels = surface(camera, solids, depth, index)
    if pix.size:
        cos.ravel()[pix] = c
        part.ravel()[pix] = labels
        person.ravel()[pix] = solids.person[index.ravel()[pix]] + 1
        kind.ravel()[pix] = KIND_NONE
    return Render(depth, cos, person, part, kind)


def render(camera: Camera, room: Room, poses_camera: list[np.ndarray],
           shapes: list[BodyShape], background: Background | None = None) -> Render:
    """One frame: bodies of `shapes` in poses (20, 3) given in the camera frame."""
    bg = background if background is not None else render_background(camera, room)
    bodies = [build_body(p, s, person=i) for i, (p, s) in enumerate(zip(poses_camera, shapes))]
    return render_people(bg, bodies)

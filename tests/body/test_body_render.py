"""The renderer against geometry computed independently: spheres, capsules, planes, boxes."""

import math
from pathlib import Path

import numpy as np
import pytest

from kiosk_mocap.body.camera import Camera, camera_for, kinect_intrinsics
from kiosk_mocap.body.model import _Builder
from kiosk_mocap.body.raycast import draw_solids, surface
from kiosk_mocap.body.scene import (KIND_BOX, KIND_FLOOR, KIND_WALL, Box, Room,
                                    render_background, render_people)
from kiosk_mocap.sensor.depth import FALLBACK_CALIBRATION, intrinsics_from_calibration


def _solids(*specs):
    """specs: (a, b, radius) round capsules (a == b: a sphere), one person each."""
    out = []
    for i, (a, b, r) in enumerate(specs):
        builder = _Builder()
        builder.add(np.array(a, float), np.array(b, float), (r, r, r), np.array([1.0, 0, 0]),
                    [(1, 2)])
        out.append(builder.solids(i))
    return out


def _points(camera, depth):
    """Unproject with the sensor package's own model (x = -(u - cx) z / fx ...)."""
    mm = np.where(np.isfinite(depth), depth * 1000.0, 0.0)
    return camera.intrinsics.unproject(mm)


def _ray_distance(camera, centre):
    """Per pixel, the distance from `centre` to the pixel's ray through the origin."""
    x = camera.ray_x[None, :]
    y = camera.ray_y[:, None]
    d = np.stack(np.broadcast_arrays(x, y, np.ones_like(x * y)), axis=-1)
    d = d / np.linalg.norm(d, axis=-1, keepdims=True)
    c = np.asarray(centre)
    along = d @ c
    return np.sqrt(np.maximum(c @ c - along ** 2, 0))


def test_intrinsics_are_the_calibrations_and_halve_for_320():
    full = kinect_intrinsics(640)
    assert full == intrinsics_from_calibration(FALLBACK_CALIBRATION)
    assert full.fx == pytest.approx(120 / (2 * 0.1052))          # f = ZPD / (2 ZPPS)
    half = kinect_intrinsics(320)
    assert (half.width, half.height) == (320, 240)
    assert half.fx == pytest.approx(full.fx / 2)
    # the 2x2 block (2j, 2j+1) of the full image is pixel j: same ray through its middle
    assert (half.cx - (-0.5 + (full.cx + 0.5) / 2)) == pytest.approx(0)
    with pytest.raises(ValueError):
        kinect_intrinsics(300)


@pytest.mark.parametrize("width", [160, 320, 640])
def test_sphere_depth_is_analytic(width):
    cam = camera_for(width)
    centre, r = (0.21, -0.13, 1.9), 0.27
    depth = np.full(cam.shape, np.inf, np.float32)
    index = np.full(cam.shape, -1, np.int32)
    draw_solids(cam, _solids((centre, centre, r))[0], depth, index)
    hit = np.isfinite(depth)
    dist = _ray_distance(cam, centre)
    # the silhouette is exactly the rays passing within r (pixels right at the rim may go
    # either way in float32)
    assert np.array_equal(hit[np.abs(dist - r) > 1e-4], (dist < r)[np.abs(dist - r) > 1e-4])
    pts = _points(cam, depth)[hit]
    assert np.abs(np.linalg.norm(pts - centre, axis=1) - r).max() < 2e-5
    # the nearer of the two intersections: every point faces the camera
    assert np.all(np.einsum("ij,ij->i", pts - centre, pts) < 1e-6)


def test_capsule_surface_and_normals():
    cam = camera_for(320)
    a, b, r = np.array([-0.3, 0.4, 2.2]), np.array([0.35, -0.2, 2.6]), 0.08
    s = _solids((a, b, r))[0]
    depth = np.full(cam.shape, np.inf, np.float32)
    index = np.full(cam.shape, -1, np.int32)
    draw_solids(cam, s, depth, index)
    hit = np.isfinite(depth)
    assert hit.sum() > 1500
    pts = _points(cam, depth)[hit]
    seg = b - a
    t = np.clip((pts - a) @ seg / (seg @ seg), 0, 1)
    closest = a + t[:, None] * seg
    assert np.abs(np.linalg.norm(pts - closest, axis=1) - r).max() < 2e-5
    # the incidence cosine is the ray against (point - closest point on the axis)
    pix, cos, _ = surface(cam, s, depth, index)
    p = _points(cam, depth).reshape(-1, 3)[pix]
    t = np.clip((p - a) @ seg / (seg @ seg), 0, 1)
    n = p - (a + t[:, None] * seg)
    expect = np.abs(np.einsum("ij,ij->i", n, p)) / (np.linalg.norm(n, axis=1) * np.linalg.norm(p, axis=1))
    assert np.abs(cos - expect).max() < 1e-4


def test_occlusion_between_people_is_the_nearer_surface():
    cam = camera_for(320)
    near = ((0.0, 0.0, 1.5), (0.0, 0.0, 1.5), 0.2)
    far = ((0.15, 0.05, 2.5), (0.15, 0.05, 2.5), 0.4)
    bg = render_background(cam, Room(wall=None, floor=False))
    r = render_people(bg, _solids(near, far))
    d_near = _ray_distance(cam, near[0]) < near[2] - 1e-4
    d_far = (_ray_distance(cam, far[0]) < far[2] - 1e-4) & ~(_ray_distance(cam, near[0]) < near[2] + 1e-4)
    assert np.all(r.person[d_near] == 1)
    assert np.all(r.person[d_far] == 2)
    assert d_near.sum() > 500 and d_far.sum() > 500
    assert np.all(r.person[~np.isfinite(r.depth)] == 0)


@pytest.mark.parametrize("height,tilt", [(0.8, 0.0), (1.2, -15.0), (0.5, 12.0)])
def test_floor_and_wall_lie_where_the_room_puts_them(height, tilt):
    cam = camera_for(320, height, tilt)
    bg = render_background(cam, Room(wall=3.7))
    world = cam.camera_to_world(_points(cam, bg.depth))
    floor = bg.kind == KIND_FLOOR
    wall = bg.kind == KIND_WALL
    assert floor.sum() > 1000 and wall.sum() > 1000
    assert np.abs(world[floor][:, 1]).max() < 1e-4
    assert np.abs(world[wall][:, 2] - 3.7).max() < 1e-4
    # the floor meets the wall: no floor beyond the wall, no wall under the floor
    assert world[floor][:, 2].max() <= 3.7 + 1e-4
    assert world[wall][:, 1].min() >= -1e-4


def test_box_faces():
    cam = camera_for(320, 0.8, -10.0)
    box = Box(x=0.3, z=2.4, width=0.8, depth=0.5, height=0.7, yaw_deg=25.0)
    bg = render_background(cam, Room(wall=4.0, boxes=(box,)))
    on = bg.kind == KIND_BOX
    assert on.sum() > 1500
    world = cam.camera_to_world(_points(cam, bg.depth))[on]
    yaw = math.radians(box.yaw_deg)
    # into the box's frame: rotate back about +Y
    dx, dz = world[:, 0] - box.x, world[:, 2] - box.z
    lx = dx * math.cos(yaw) - dz * math.sin(yaw)
    lz = dx * math.sin(yaw) + dz * math.cos(yaw)
    ly = world[:, 1] - box.height / 2
    half = np.array([box.width, box.height, box.depth]) / 2
    local = np.abs(np.stack([lx, ly, lz], 1)) / half
    # every point is on the surface: inside the box with one coordinate on a face
    assert local.max() < 1 + 1e-4
    assert np.abs(local.max(axis=1) - 1).max() < 1e-3

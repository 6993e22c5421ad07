"""The played take's orbit projection, against the depth camera's own unprojection and by hand."""

import math

import numpy as np
import pytest

from kiosk_mocap.sensor.depth import DepthIntrinsics
from kiosk_mocap.skeleton import JOINT_COUNT, JOINT_INDEX, TrackingState
from kiosk_mocap.tui.orbit import (NEAR_M, Orbit, floor_grid, floor_height, focal_px, project,
                                   project_segments, take_centre)

W, H = 640, 480


def test_from_the_start_the_orbit_camera_sees_what_the_sensor_saw():
    # Depth pixels unprojected by the sensor model, then projected again from the orbit
    # camera sitting where the sensor sits: every point lands on its own pixel.
    f = focal_px(W)
    intrinsics = DepthIntrinsics(fx=f, fy=f, cx=W / 2, cy=H / 2)
    depth = np.full((H, W), 2500.0)
    depth[::7] = 1800.0
    points = intrinsics.unproject(depth)[::37, ::41].reshape(-1, 3)
    target = np.array([0.0, 0.0, 2.5])
    xy, distance = project(points, target, Orbit(yaw_deg=0, pitch_deg=0, distance_m=2.5), W, H)
    v, u = np.mgrid[0:H:37, 0:W:41]
    np.testing.assert_allclose(xy, np.stack([u.ravel(), v.ravel()], axis=1), atol=1e-9)
    np.testing.assert_allclose(distance, points[:, 2])


def test_half_a_turn_shows_the_sensors_left_on_the_right():
    target = np.array([0.2, 0.1, 3.0])
    point = target + [0.5, 0.0, 0.0]                 # half a metre to the sensor's left
    f = focal_px(W)
    front, _ = project(point[None], target, Orbit(0, 0, 3.0), W, H)
    back, _ = project(point[None], target, Orbit(180, 0, 3.0), W, H)
    assert front[0, 0] == pytest.approx(W / 2 - f * 0.5 / 3.0)
    assert back[0, 0] == pytest.approx(W / 2 + f * 0.5 / 3.0)
    assert front[0, 1] == pytest.approx(H / 2) and back[0, 1] == pytest.approx(H / 2)


def test_raising_the_camera_lifts_what_is_beyond_the_target():
    target = np.array([0.0, 0.0, 2.0])
    xy, distance = project((target + [0, 0, 1.0])[None], target, Orbit(0, 30, 2.0), W, H)
    assert distance[0] == pytest.approx(2.0 + math.cos(math.radians(30)))
    assert xy[0, 1] == pytest.approx(H / 2 - focal_px(W) * 0.5 / distance[0])


def test_turning_wraps_and_pitch_and_zoom_stay_in_range():
    o = Orbit(170, 75, 3.0).turned(20, 20)
    assert o.yaw_deg == pytest.approx(-170) and o.pitch_deg == 80
    assert Orbit(distance_m=1.0).zoomed(0.1).distance_m == Orbit.MIN_DISTANCE
    assert Orbit(distance_m=10).zoomed(4).distance_m == Orbit.MAX_DISTANCE


def test_points_behind_the_camera_are_not_drawn_and_segments_are_cut_at_the_near_plane():
    target = np.array([0.0, 0.0, 2.0])
    view = Orbit(0, 0, 2.0)
    xy, _ = project(np.array([[0.0, 0.0, -0.5]]), target, view, W, H)
    assert np.isnan(xy).all()
    # From 1 m behind the camera to 2 m in front, at floor height: cut at NEAR_M.
    segment = np.array([[[0.0, -1.0, -1.0], [0.0, -1.0, 2.0]]])
    ends = project_segments(segment, target, view, W, H)
    assert ends[0, 0, 1] == pytest.approx(H / 2 + focal_px(W) * 1.0 / NEAR_M)
    assert ends[0, 1, 1] == pytest.approx(H / 2 + focal_px(W) * 1.0 / 2.0)
    behind = np.array([[[0.0, -1.0, -2.0], [0.0, -1.0, -1.0]]])
    assert np.isnan(project_segments(behind, target, view, W, H)).all()


def test_the_floor_grid_is_a_square_of_lines_at_floor_height():
    grid = floor_grid(np.array([1.0, 0.5, 3.0]), -0.9, half_size_m=1.0, step_m=0.5)
    assert grid.shape == (10, 2, 3)                  # 5 lines each way
    assert (grid[..., 1] == -0.9).all()
    assert grid[..., 0].min() == 0.0 and grid[..., 0].max() == 2.0
    assert grid[..., 2].min() == 2.0 and grid[..., 2].max() == 4.0


def test_the_floor_is_under_the_feet_even_when_one_is_lifted():
    n = 100
    positions = np.zeros((n, JOINT_COUNT, 3))
    positions[..., 1] = 0.2
    feet = [JOINT_INDEX[j] for j in ("FootLeft", "FootRight", "AnkleLeft", "AnkleRight")]
    positions[:, feet, 1] = -0.95
    positions[::3, JOINT_INDEX["FootLeft"], 1] = -0.6              # a step
    positions[:, JOINT_INDEX["HipCenter"]] = [0.1, 0.0, 2.4]
    states = np.full((n, JOINT_COUNT), TrackingState.TRACKED, np.uint8)
    assert floor_height(positions, states) == pytest.approx(-0.95)
    np.testing.assert_allclose(take_centre(positions), [0.1, 0.0, 2.4])

"""Lines, discs, silhouettes and skeletons on the pixel grid."""

import math

import numpy as np
import pytest

from kiosk_mocap.skeleton import JOINT_COUNT, JOINT_INDEX, TrackingState
from kiosk_mocap.tui.cells import UNICODE, VT, Canvas
from kiosk_mocap.tui.drawing import (clip_segment, draw_disc, draw_line, draw_lines, draw_skeleton,
                                     draw_spheres, line_glyph, paint_mask, sample_line)
from kiosk_mocap.tui.palette import Code


@pytest.mark.parametrize("p0, p1", [((0, 0), (9, 3)), ((5, 5), (1, 9)), ((2, 7), (2, 0)),
                                    ((0.4, 0.4), (7.6, 7.6))])
def test_a_line_has_no_gaps_and_reaches_both_ends(p0, p1):
    xs, ys = sample_line(*p0, *p1)
    assert (xs[0], ys[0]) == (math.floor(p0[0]), math.floor(p0[1]))
    assert (xs[-1], ys[-1]) == (math.floor(p1[0]), math.floor(p1[1]))
    steps = np.maximum(np.abs(np.diff(xs)), np.abs(np.diff(ys)))
    assert steps.max() <= 1          # 8-connected


def test_a_line_off_the_grid_is_clipped_and_a_nan_end_draws_nothing():
    grid = np.zeros((4, 4), np.uint8)
    draw_line(grid, (-3, 1), (10, 1), 7)
    assert grid[1].tolist() == [7, 7, 7, 7] and grid.sum() == 28
    draw_line(grid, (0, 0), (np.nan, 3), 9)
    assert not (grid == 9).any()


def test_several_segments_drawn_at_once_by_hand():
    grid = np.zeros((4, 6), np.uint8)
    # Across the top; down column 5 (y 3.5, 2.675, 1.85, 1.025, 0.2); a NaN end: nothing.
    draw_lines(grid, np.array([[0, 0], [5.5, 3.5], [-2, 1]]),
               np.array([[3, 0], [5.5, 0.2], [np.nan, 1]]), 1)
    assert grid.tolist() == [[1, 1, 1, 1, 0, 1],
                             [0, 0, 0, 0, 0, 1],
                             [0, 0, 0, 0, 0, 1],
                             [0, 0, 0, 0, 0, 1]]


def test_segments_are_clipped_to_the_box_by_hand():
    assert clip_segment((-5, 2), (15, 2), 10, 4) == ((0.0, 2.0), (10.0, 2.0))
    assert clip_segment((2, 2), (3, 3), 10, 4) == ((2.0, 2.0), (3.0, 3.0))
    (a, b) = clip_segment((-10, -10), (20, 20), 10, 10)
    assert a == pytest.approx((0, 0)) and b == pytest.approx((10, 10))
    assert clip_segment((-5, -1), (15, -1), 10, 4) is None           # passes above
    assert clip_segment((0, 0), (np.inf, 1), 10, 4) is None
    assert clip_segment((1, 1), (1e300, 1), 10, 4) == ((1.0, 1.0), (10.0, 1.0))


def test_a_disc_covers_about_pi_r_squared():
    grid = np.zeros((40, 40), np.uint8)
    draw_disc(grid, (20.0, 20.0), 8.0, 1)
    assert abs(grid.sum() - math.pi * 64) < 0.05 * math.pi * 64
    tiny = np.zeros((5, 5), np.uint8)
    draw_disc(tiny, (2.5, 2.5), 0.1, 1)
    assert tiny.sum() == 1 and tiny[2, 2] == 1
    # Partly or wholly off the grid (a sphere near the orbit camera's edge): clipped.
    for centre in ((-30.0, 2.0), (2.0, 90.0), (-1.0, -1.0), (4.9, 0.0)):
        draw_disc(tiny, centre, 3.0, 2)
    assert tiny[0, 0] == 2 and tiny[0, 4] == 2 and tiny[4, 0] == 0
    draw_disc(tiny, (2.0, 2.0), 1e9, 3)             # zoomed in onto a joint: the whole grid
    assert (tiny == 3).all()


@pytest.mark.parametrize("dx, dy, char", [(5, 0, "─"), (0, 5, "│"), (3, -3, "╱"), (3, 3, "╲"),
                                          (-5, 1, "─"), (1, -6, "│")])
def test_line_glyphs_follow_the_slope(dx, dy, char):
    assert line_glyph(dx, dy, UNICODE) == char


def test_the_mask_is_stretched_over_the_grid():
    grid = np.zeros((4, 6), np.uint8)
    mask = np.zeros((2, 3), bool)
    mask[1, 2] = True
    paint_mask(grid, mask, Code.PERSON)
    assert np.argwhere(grid).tolist() == [[2, 4], [2, 5], [3, 4], [3, 5]]


def standing_points():
    """A skeleton, by hand, on a 20 x 40 pixel grid (10 x 20 cells)."""
    p = np.full((JOINT_COUNT, 2), np.nan)
    for name, (x, y) in {"HipCenter": (10, 20), "Spine": (10, 14), "ShoulderCenter": (10, 8),
                         "Head": (10, 3), "HipLeft": (12, 21), "KneeLeft": (12, 30)}.items():
        p[JOINT_INDEX[name]] = (x + 0.5, y + 0.5)
    return p


def test_the_skeleton_marks_each_joint_by_its_state_and_draws_bones_under_them():
    canvas = Canvas(20, 20)
    states = np.full(JOINT_COUNT, TrackingState.TRACKED, np.uint8)
    states[JOINT_INDEX["Head"]] = TrackingState.INFERRED
    states[JOINT_INDEX["KneeLeft"]] = TrackingState.NOT_TRACKED
    draw_skeleton(canvas, standing_points(), states)
    chars = canvas.cells()[0]
    assert chr(chars[10, 10]) == "●"            # HipCenter: pixel row 20 -> cell row 10
    assert chr(chars[1, 10]) == "○"             # Head, inferred
    assert chr(chars[15, 12]) == "×"            # KneeLeft, not tracked
    # The spine is a pixel line between hip and shoulders; joints left out draw nothing.
    assert (canvas.pixels[9:20, 10] == Code.BONE).all()
    assert (canvas.glyphs != 0).sum() == 6


def test_without_colour_bones_are_line_characters():
    canvas = Canvas(20, 20)
    states = np.full(JOINT_COUNT, TrackingState.TRACKED, np.uint8)
    draw_skeleton(canvas, standing_points(), states, plain=True, glyphs=VT)
    chars = canvas.cells(plain=True, glyphs=VT)[0]
    assert chr(chars[6, 10]) == "|" and chr(chars[13, 12]) == "|" and chr(chars[10, 10]) == "O"
    assert not (canvas.pixels == Code.BONE).any()


def test_a_bone_between_two_not_tracked_joints_is_left_out():
    canvas = Canvas(20, 20)
    states = np.full(JOINT_COUNT, TrackingState.NOT_TRACKED, np.uint8)
    draw_skeleton(canvas, standing_points(), states)
    assert not (canvas.pixels == Code.BONE).any()


def test_spheres_take_the_thesis_colours_and_the_nearest_is_on_top():
    canvas = Canvas(20, 20)
    points = standing_points()
    draw_spheres(canvas, points, 2.0)
    assert canvas.pixels[20, 10] == Code.SPHERE_ROOT
    assert canvas.pixels[3, 10] == Code.SPHERE_END            # the head
    assert canvas.pixels[14, 10] == Code.SPHERE_INNER         # the spine
    # Two spheres in one place: the nearer (smaller depth) wins.
    both = Canvas(5, 5)
    pts = np.full((JOINT_COUNT, 2), np.nan)
    pts[JOINT_INDEX["HipCenter"]] = pts[JOINT_INDEX["Head"]] = (2.5, 5.0)
    depth = np.full(JOINT_COUNT, 3.0)
    depth[JOINT_INDEX["Head"]] = 2.0
    draw_spheres(both, pts, 1.5, depth)
    assert both.pixels[5, 2] == Code.SPHERE_END
    depth[JOINT_INDEX["Head"]] = 4.0
    draw_spheres(both, pts, 1.5, depth)
    assert both.pixels[5, 2] == Code.SPHERE_ROOT

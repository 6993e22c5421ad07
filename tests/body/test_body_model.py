"""Body model on real motion capture: parts around every joint, shape parameters, stature."""

import numpy as np
import pytest

from kiosk_mocap.body.camera import camera_for
from kiosk_mocap.body.model import (HEIGHT_RANGE, BodyShape, build_body, lowest_point)
from kiosk_mocap.body.motion import Motion, Performer, Placement, mirror_positions
from kiosk_mocap.body.parts import JOINT_PART_LABELS, MIRROR_PART, PART_COUNT, PART_NAMES
from kiosk_mocap.body.scene import Room, render_background, render_people
from kiosk_mocap.skeleton import JOINT_INDEX, JOINT_NAMES, MIRROR
from realdata import DATA

WALK = DATA / "cmu" / "cmu_08_01.bvh"


@pytest.fixture(scope="module")
def walk():
    return Motion.load(WALK)


def test_part_list_is_shotton_like():
    assert PART_COUNT == 31 and len(set(PART_NAMES)) == 32
    for quarter in ("head", "torso"):
        assert {f"{quarter}_{s}_{h}" for s in ("left", "right") for h in ("upper", "lower")} \
            <= set(PART_NAMES)
    assert all(JOINT_PART_LABELS[j] for j in range(20))
    # mirroring swaps sides and is its own inverse
    assert all(MIRROR_PART[MIRROR_PART[i]] == i for i in range(32))
    assert PART_NAMES[MIRROR_PART[PART_NAMES.index("hand_left")]] == "hand_right"


def test_every_joint_has_its_parts_around_it_in_a_render(walk):
    """A standing CMU frame, facing the sensor: near each joint's projection the label image
    holds that joint's parts, and the performer's left is on the image's right."""
    cam = camera_for(320)
    performer = Performer(walk, BodyShape(), Placement(distance=2.2))
    joints = cam.world_to_camera(performer.pose(10))
    r = render_people(render_background(cam, Room(wall=None)), [build_body(joints, BodyShape())])
    uv = cam.project(joints)
    v, u = np.mgrid[0:240, 0:320]
    for j, name in enumerate(JOINT_NAMES):
        radius = 0.13 * cam.intrinsics.fx / joints[j, 2]
        near = (u - uv[j, 0]) ** 2 + (v - uv[j, 1]) ** 2 < radius ** 2
        found = set(np.unique(r.part[near])) & set(JOINT_PART_LABELS[j])
        assert found, f"no part of {name} near it"
    left = np.isin(r.part, [PART_NAMES.index(p) for p in PART_NAMES if "_left" in p])
    right = np.isin(r.part, [PART_NAMES.index(p) for p in PART_NAMES if "_right" in p])
    assert u[left].mean() > u[right].mean() + 5


def test_shapes_span_the_range_and_differ():
    shapes = [BodyShape.random(s) for s in range(60)]
    heights = np.array([s.height for s in shapes])
    assert HEIGHT_RANGE[0] <= heights.min() < 1.55 and 1.85 < heights.max() <= HEIGHT_RANGE[1]
    assert len({(s.height, s.girth, s.limb) for s in shapes}) == 60
    assert BodyShape.random(7) == BodyShape.random(7)
    with pytest.raises(ValueError):
        BodyShape(height=0.3)
    with pytest.raises(ValueError):
        BodyShape(girth=float("nan"))


@pytest.mark.parametrize("height", [1.45, 1.70, 1.95])
def test_body_stands_as_tall_as_asked_on_the_floor(walk, height):
    """Top of the head to the soles, measured on the solids themselves (support function),
    for a frame of walking: within 4 % of the asked height; the soles touch the floor."""
    shape = BodyShape(height=height)
    p = Performer(walk, shape, Placement())
    up = np.array([0.0, 1.0, 0.0])
    tops, lows = [], []
    for f in range(0, p.frame_count, 5):
        s = build_body(p.pose(f), shape)
        tops.append(-lowest_point(s, -up))
        lows.append(lowest_point(s, up))
    assert min(lows) == pytest.approx(0.0, abs=0.02)
    assert np.median(tops) == pytest.approx(height, rel=0.04)


def test_girth_and_limbs_thicken_the_body(walk):
    cam = camera_for(320)
    joints = cam.world_to_camera(Performer(walk, BodyShape(), Placement(distance=2.0)).pose(5))
    bg = render_background(cam, Room(wall=None))
    area = {}
    for g, l in ((1.0, 1.0), (1.3, 1.0), (1.0, 1.25)):
        area[(g, l)] = (render_people(bg, [build_body(joints, BodyShape(1.7, g, l))]).person > 0).sum()
    assert area[(1.3, 1.0)] > 1.04 * area[(1.0, 1.0)]
    assert area[(1.0, 1.25)] > 1.04 * area[(1.0, 1.0)]


def test_mirrored_motion_swaps_sides(walk):
    m = mirror_positions(walk.positions)
    assert np.allclose(m[:, JOINT_INDEX["HandLeft"], 0], -walk.positions[:, JOINT_INDEX["HandRight"], 0])
    assert np.allclose(mirror_positions(m), walk.positions)

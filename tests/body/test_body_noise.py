"""The Kinect noise model against the disparity formula and the projector geometry."""

import numpy as np
import pytest

from kiosk_mocap.body.camera import camera_for
from kiosk_mocap.body.model import _Builder
from kiosk_mocap.body.noise import DisparityModel, KinectNoise, projector_shadow, sense
from kiosk_mocap.body.scene import Room, render_background, render_people
from kiosk_mocap.sensor.depth import FALLBACK_CALIBRATION
from kiosk_mocap.sensor.virtual import REALISTIC_CALIBRATION


def formula_mm(raw, cal):
    """libfreenect's freenect_raw_to_mm, typed from the protocol notes (section 4)."""
    zp = cal.zero_plane
    t = (raw - 4.0 * cal.const_shift) / 4.0 - 0.375
    m = t * zp.reference_pixel_size
    return 10.0 * (m * zp.reference_distance / (zp.dcmos_emitter_dist - m) + zp.reference_distance)


def formula_raw(mm, cal):
    """The same formula solved for raw by hand: mm = 10 ZPD E / (E - m)."""
    zp = cal.zero_plane
    m = zp.dcmos_emitter_dist - 10.0 * zp.reference_distance * zp.dcmos_emitter_dist / mm
    return 4.0 * (m / zp.reference_pixel_size + 0.375) + 4.0 * cal.const_shift


def _slanted_wall_depth(cam, z0):
    """An ideal plane through (0, 0, z0), slanted so depth runs z0 +- 4 % across the image."""
    x = cam.ray_x[None, :]
    y = cam.ray_y[:, None]
    k = 0.04 / np.abs(cam.ray_x).max()
    # plane z = z0 (1 + k x_c / z_c ...): points t (x, y, 1) with t = z0 / (1 - k x)
    return (z0 / (1.0 - k * x) + 0.0 * y).astype(np.float32)


@pytest.mark.parametrize("cal", [FALLBACK_CALIBRATION, REALISTIC_CALIBRATION])
@pytest.mark.parametrize("z", [1.0, 2.0, 3.0, 4.0])
def test_depth_steps_follow_the_disparity_formula(z, cal):
    cam = camera_for(640)
    model = DisparityModel(cal)
    depth = _slanted_wall_depth(cam, z)
    seen = sense(depth, None, cam, model, None)
    values = np.unique(seen.mm[seen.mm > 0]).astype(np.float64)
    assert values.size >= 6
    steps = np.diff(values)
    middle = values[:-1] + steps / 2
    near = np.abs(middle - z * 1000) < 0.02 * z * 1000
    # consecutive rendered depths are consecutive disparities: their gap is the formula's
    raw = np.rint(formula_raw(values[:-1][near] + 0.5, cal))
    expect = np.trunc(formula_mm(raw + 1, cal)) - np.trunc(formula_mm(raw, cal))
    assert np.array_equal(steps[near], expect)
    # and the step grows with the square of the distance: dz/draw = z^2 ZPPS / (40 ZPD E)
    zp = cal.zero_plane
    slope = (z * 1000) ** 2 * zp.reference_pixel_size / (40 * zp.reference_distance * zp.dcmos_emitter_dist)
    assert np.median(steps[near]) == pytest.approx(slope, rel=0.1, abs=1.0)
    # every rendered depth is one the sensor can report, from the raw it would send
    assert np.array_equal(model.table[seen.raw], seen.mm)


def test_range_limits():
    cam = camera_for(160)
    model = DisparityModel()
    for z, readable in ((0.45, False), (0.6, True), (4.4, True), (4.7, False)):
        d = np.full(cam.shape, z, np.float32)
        seen = sense(d, np.ones(cam.shape, np.float32), cam, model, KinectNoise(),
                     np.random.default_rng(0))
        assert (seen.mm > 0).mean() == (pytest.approx(1.0, abs=0.01) if readable else 0.0)


@pytest.mark.parametrize("width", [320, 640])
def test_projector_shadow_band_left_of_a_foreground_object(width):
    """A sphere at 1.5 m before a wall at 3.5 m: the band left of it is f b (1/1.5 - 1/3.5) px
    wide, nothing on its right."""
    cam = camera_for(width)
    b = FALLBACK_CALIBRATION.zero_plane.dcmos_emitter_dist / 100.0
    builder = _Builder()
    c = np.array([0.0, 0.0, 1.5])
    builder.add(c, c, (0.2, 0.2, 0.2), np.array([1.0, 0, 0]), [(1, 1)])
    r = render_people(render_background(cam, Room(wall=3.5, floor=False)), [builder.solids(0)])
    dark = projector_shadow(r.depth, cam.intrinsics.fx, b)
    row = cam.shape[0] // 2 + (0 if width == 640 else 0)
    body = np.flatnonzero(r.person[row] > 0)
    band = np.flatnonzero(dark[row])
    expect = cam.intrinsics.fx * b * (1 / 1.5 - 1 / 3.5)
    assert band.max() < body.min()                  # left of the sphere, touching it
    assert band.max() == body.min() - 1
    assert abs(band.size - expect) <= 1.5
    assert not dark[:, body.max() + 1:].any()


def test_temporal_noise_matches_nguyen_and_grazing_drops():
    cam = camera_for(160)
    model = DisparityModel()
    rng = np.random.default_rng(3)
    z = 2.5
    d = _slanted_wall_depth(cam, z)
    frames = np.stack([sense(d, np.ones(cam.shape, np.float32), cam, model, KinectNoise(
        edge_dropout=0.0), rng).mm for _ in range(40)]).astype(float)
    sigma = frames.std(axis=0).mean()
    nguyen = 1.2 + 1.9 * (z - 0.4) ** 2            # mm, Nguyen, Izadi & Lovell 2012
    assert nguyen / 1.6 < sigma < nguyen * 1.6
    assert sigma > 0
    # 80 degrees: two thirds of the way along the 70-85 degree ramp (linear in cos)
    cos80 = np.full(cam.shape, np.cos(np.radians(80)), np.float32)
    seen = sense(d, cos80, cam, model, KinectNoise(), rng)
    c0, c1 = np.cos(np.radians(70)), np.cos(np.radians(85))
    expect = (c0 - np.cos(np.radians(80))) / (c0 - c1)
    assert (seen.mm == 0).mean() == pytest.approx(expect, abs=0.03)
    ok = sense(d, np.ones(cam.shape, np.float32), cam, model, KinectNoise(), rng)
    assert (ok.mm == 0).mean() < 0.01

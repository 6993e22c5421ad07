"""The segmentation's compiled passes against its numpy reference (`Segmenter(reference=True)`):
the same player images, players and tracked player, and the same state carried from frame to
frame (the background, its band, what was revealed and grown into), to the bit, on real Kinect
depth (the legs cut off too) and on a render that takes the rarer paths (two people crossing
behind furniture: pieces, absorbed background, growing); and the labelling against scipy's."""

import numpy as np
from scipy import ndimage

from kiosk_mocap.body.camera import camera_for
from kiosk_mocap.body.model import BodyShape
from kiosk_mocap.body.motion import Motion, Performer, Placement
from kiosk_mocap.body.noise import KinectNoise
from kiosk_mocap.body.scene import Box, Room
from kiosk_mocap.body.sequence import Sequence
from kiosk_mocap.sensor.depth import DepthIntrinsics
from kiosk_mocap.tracking.segmentation import Segmenter
from kiosk_mocap.tracking.segmentation import compiled, grow
from realdata import DATA, full_set

# the compiled passes
KERNELS = ("candidates", "regions_of", "region_pixels", "people_pixels", "write_players",
           "follow_thresholds", "player_sums", "label4", "reattach", "jumps", "free_regions",
           "extent", "border_pairs", "background_contact", "touching")
# the state a frame leaves for the next
STATE = ("background", "_lower", "_upper", "_floor_limit", "_revealed_at", "_suspect",
         "_released", "_previous")


def _same_segmentations(intrinsics, frames) -> int:
    """Run both segmenters over the frames, asserting the same results and state in every
    frame; the number of frames with a tracked player. The frames ran only what `warm_up`
    compiled (a pass compiled or loaded anew in a frame would stall it)."""
    fast, ref = Segmenter(intrinsics), Segmenter(intrinsics, reference=True)
    ready = {name: len(getattr(compiled, name).signatures) for name in KERNELS}
    tracked = 0
    for k, frame in enumerate(frames):
        a, b = fast.update(frame), ref.update(frame)
        np.testing.assert_array_equal(a.players, b.players, err_msg=f"frame {k}")
        assert a.tracked == b.tracked and a.people == b.people, f"frame {k}"
        assert fast.players == ref.players and fast.floor == ref.floor, f"frame {k}"
        for name in STATE:
            x, y = getattr(fast, name), getattr(ref, name)
            assert x.dtype == y.dtype, name
            np.testing.assert_array_equal(x, y, err_msg=f"{name}, frame {k}")
        tracked += a.tracked > 0
    assert {name: len(getattr(compiled, name).signatures) for name in KERNELS} == ready
    return tracked


def _utd(name):
    with np.load(full_set("utdmhad") / f"{name}.npz") as z:
        depth = z["depth_mm"]
        intrinsics = DepthIntrinsics(fx=float(z["fx"]), fy=float(z["fy"]), cx=float(z["cx"]),
                                     cy=float(z["cy"]), width=depth.shape[2],
                                     height=depth.shape[1])
    return depth, intrinsics


def test_label4_numbers_regions_as_scipy_does():
    assert compiled._NEAR == grow._NEAR_OFFSETS           # the border pairs' neighbours
    rng = np.random.default_rng(5)
    masks = [np.zeros((3, 4), bool), np.ones((3, 4), bool), np.ones((1, 7), bool),
             np.eye(6, dtype=bool), np.ones((6, 1), bool)]
    masks += [rng.uniform(size=rng.integers(1, 40, 2)) < rng.uniform(0.1, 0.9)
              for _ in range(150)]
    spiral = np.zeros((15, 15), bool)        # one region whose runs meet from every side
    spiral[::2, 1:] = True
    spiral[1::4, -1] = spiral[3::4, 1] = True
    masks.append(spiral)
    for mask in masks:
        labels, count = compiled.label4(mask)
        expected, expected_count = ndimage.label(mask)
        assert count == expected_count
        np.testing.assert_array_equal(labels, expected)


def test_the_same_segmentation_on_real_kinect_depth_and_with_the_legs_cut_off():
    """Real depth, the background removed, the person there from the first frame; then the
    same with every row below the hips blanked (a desk or the image's edge)."""
    depth, intrinsics = _utd("a9_s1_t2")
    assert _same_segmentations(intrinsics, depth[:45]) > 30
    rows = np.flatnonzero((depth[0] > 0).any(axis=1))
    upper = depth[:45].copy()
    upper[:, (rows[0] + rows[-1]) // 2:] = 0
    assert _same_segmentations(intrinsics, upper) > 30


def test_the_same_segmentation_of_two_people_crossing_behind_furniture():
    """An empty room first, two walkers at 2.5 and 3.3 m crossing each other (who is whom
    where they touch, seen past an occluder, back after it) past two boxes."""
    walk = Motion.load(DATA / "cmu" / "cmu_08_02.bvh")
    other = Motion.load(DATA / "cmu" / "cmu_08_05.bvh").mirrored()
    room = Room(wall=4.3, boxes=(Box(1.9, 1.7, 0.5, 0.4, 0.6, 10),
                                 Box(-1.6, 3.9, 0.9, 0.5, 0.8, -20)))
    performers = [Performer(walk, BodyShape.random(1), Placement(distance=2.5, yaw_deg=90)),
                  Performer(other, BodyShape.random(2),
                            Placement(distance=3.3, x=0.6, yaw_deg=-90))]
    cam = camera_for(320, 0.8, 0.0)
    seq = Sequence(cam, room, performers, KinectNoise(), seed=1, frame_count=70)
    assert _same_segmentations(cam.intrinsics, [seq.frame(k).mm for k in range(70)]) > 40

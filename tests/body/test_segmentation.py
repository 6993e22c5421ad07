"""Segmentation against the renderer's ground truth on noisy renders of real motion capture."""

from dataclasses import replace

import numpy as np
import pytest

from kiosk_mocap.body.camera import camera_for
from kiosk_mocap.body.model import BodyShape
from kiosk_mocap.body.motion import Motion, Performer, Placement
from kiosk_mocap.body.scene import KIND_BOX, Box, Room, render_background, render_people
from kiosk_mocap.body.noise import DisparityModel, KinectNoise, sense
from kiosk_mocap.body.sequence import Sequence
from kiosk_mocap.tracking.segmentation import Segmenter, fit_floor
from realdata import DATA

DATA = DATA / "cmu"
LEARN = 12


def _motion(name, cache={}):
    if name not in cache:
        cache[name] = Motion.load(DATA / f"{name}.bvh")
    return cache[name]


def _evaluate(seq, frames, first=LEARN, min_pixels=150):
    """Per frame from `first`: the tracked player's IoU against the performer it covers most;
    player indices of both people constant while both are in view; furniture never anyone's;
    and the tracked player one and the same index from the first frame anyone is tracked."""
    seg = Segmenter(seq.camera.intrinsics)
    ious, mapping, both, tracked_ids = [], {}, 0, set()
    for k in range(frames):
        f = seq.frame(k)
        s = seg.update(f.mm)
        if k < first:
            continue
        on_box = (s.players > 0) & (f.ideal.kind >= KIND_BOX)
        assert on_box.sum() <= 0.01 * max((s.players > 0).sum(), 100), \
            f"frame {k}: {on_box.sum()} pixels of a box taken for a person"
        if s.tracked:
            tracked_ids.add(s.tracked)
        present = [g for g in range(1, len(seq.performers) + 1) if (f.person == g).sum() >= min_pixels]
        found = {}
        for g in present:
            votes = np.bincount(s.players[f.person == g], minlength=7)
            votes[0] = 0
            if votes.any():
                found[g] = int(np.argmax(votes))
        if len(present) == 2 and len(found) == 2:
            both += 1
            for g, p in found.items():
                assert mapping.setdefault(g, p) == p, f"frame {k}: person {g} became player {p}"
            assert found[1] != found[2]
        if s.tracked:
            tracked = s.players == s.tracked
            if not tracked.any():
                # the tracked player is out of sight for a moment (held, not dropped)
                assert seg.frame - seg.players[s.tracked].last_seen <= \
                    seg.config.track_grace_frames
                continue
            votes = np.bincount(f.person[tracked], minlength=8)
            votes[0] = 0
            truth = f.person == int(np.argmax(votes))
            if truth.mean() < 0.02:
                continue           # a sliver at the edge of the view, walking in or out
            ious.append((k, (tracked & truth).sum() / (tracked | truth).sum()))
    assert len(tracked_ids) <= 1, f"the tracked player changed: {sorted(tracked_ids)}"
    return ious, both


def _standing_at(motion, shape, placement, frames):
    """`placement` moved so that the performer's hips average its distance (and, facing the
    sensor, its x) over output frames [0, frames): Placement centres the whole clip, and a
    stretch of a clip can be half a metre away from that."""
    perf = Performer(motion, shape, placement)
    hips = np.array([pose[0] for pose in (perf.pose(k) for k in range(frames)) if pose is not None])
    x = placement.x if placement.yaw_deg else 2 * placement.x - hips[:, 0].mean()
    return replace(placement, distance=2 * placement.distance - hips[:, 2].mean(), x=x)


def _sequence(motion, placements, shapes, room, width=320, seed=1, frames=None):
    cam = camera_for(width, 0.8, 0.0)
    performers = [Performer(m, s, p) for m, s, p in zip(motion, shapes, placements)]
    return Sequence(cam, room, performers, KinectNoise(), seed=seed, frame_count=frames)


def test_two_walkers_crossing_behind_furniture_at_2_5_and_3_3_m():
    walk = _motion("cmu_08_02")
    other = _motion("cmu_08_05").mirrored()
    room = Room(wall=4.3, boxes=(Box(1.9, 1.7, 0.5, 0.4, 0.6, 10), Box(-1.6, 3.9, 0.9, 0.5, 0.8, -20)))
    seq = _sequence([walk, other],
                    [Placement(distance=2.5, yaw_deg=90), Placement(distance=3.3, x=0.6, yaw_deg=-90)],
                    [BodyShape.random(1), BodyShape.random(2)], room, frames=75)
    ious, both = _evaluate(seq, 75)
    assert len(ious) > 40 and both > 30
    worst = min(ious, key=lambda x: x[1])
    assert worst[1] >= 0.95, f"tracked IoU {worst[1]:.3f} at frame {worst[0]}"


@pytest.mark.parametrize("distance", [1.5, 2.5, 3.5])
def test_tracked_person_at_1_5_to_3_5_m(distance):
    """A performer on the spot (playground clip, moving about; hips averaging `distance` over
    the frames) who is there from the first frame, all through the learning of the
    background, as a kiosk user who walks up before it starts; a walker entering after the
    learning, passing 1.1 m behind (up to 2.5 m) or in front (at 3.5 m: they hide most of the
    performer for a few frames), and a box.

    Required: the performer is found (once they move) within 20 frames of the end of the
    learning, whole, not only what moved (IoU >= 0.95 in every frame where at least 2 % of
    the image is them), and keeps one index throughout: through the occlusion (nothing of
    them is measured while less than 2 % is visible, but they must come back as themselves)."""
    frames = 60 + LEARN
    play = _motion("cmu_01_03")
    walk = _motion("cmu_08_03")
    shapes = [BodyShape.random(3), BodyShape.random(4)]
    room = Room(wall=4.4, boxes=(Box(-1.5, 2.0, 0.6, 0.5, 0.7, 15),))
    placements = [Placement(distance=distance, x=0.2, time_offset=300 - LEARN),
                  Placement(distance=distance + (1.1 if distance < 3.0 else -1.1), yaw_deg=-90,
                            x=0.3, time_offset=-LEARN)]
    placements = [_standing_at(m, sh, pl, frames) for m, sh, pl in zip([play, walk], shapes, placements)]
    seq = _sequence([play, walk], placements, shapes, room, frames=frames)
    assert (seq.frame(0).person == 1).sum() > 1000           # there from the start
    ious, both = _evaluate(seq, frames)
    assert len(ious) >= 40 and ious[0][0] <= LEARN + 20
    assert both > 15
    worst = min(ious, key=lambda x: x[1])
    assert worst[1] >= 0.95, f"tracked IoU {worst[1]:.3f} at frame {worst[0]}"


def test_the_background_does_not_swallow_someone_standing_still_from_the_start():
    """Someone standing still all through the learning frames is in the background model;
    when they move an arm they are found, whole, and then stay found while they stand still
    again: the slow update never learns a person. A box beside them is never theirs."""
    cam = camera_for(320, 0.8, 0.0)
    room = Room(wall=4.2, boxes=(Box(-0.9, 2.3, 0.6, 0.5, 0.8, 0),))
    walk = _motion("cmu_08_02")
    bg = render_background(cam, room)
    from kiosk_mocap.body.model import build_body
    shape = BodyShape.random(5)
    perf = Performer(walk, shape, Placement(distance=2.3, x=0.2))
    room_pose = perf.pose(perf.frame_count // 2).copy()
    room_pose[:, [0, 2]] += np.array([0.2, 2.3]) - room_pose[0, [0, 2]]   # hips at x 0.2, 2.3 m
    stand = cam.world_to_camera(room_pose)
    rng = np.random.default_rng(3)
    model = DisparityModel()
    seg = Segmenter(cam.intrinsics)
    still, waved = [], []
    for k in range(200):
        pose = stand.copy()
        if 20 <= k < 35:                         # lean 0.3 m to one side and back, feet still
            lean = np.sin(np.pi * (k - 20) / 15) * 0.3
            pose[:, 0] += lean * np.clip((pose[:, 1] - pose[[15, 19], 1].min()) /
                                         (pose[3, 1] - pose[[15, 19], 1].min()), 0, 1)
        r = render_people(bg, [build_body(pose, shape)])
        f = sense(r.depth, r.cos, cam, model, KinectNoise(), rng)
        s = seg.update(f.mm)
        truth = (r.person == 1) & (f.mm > 0)
        on_box = (s.players > 0) & (r.kind >= KIND_BOX) & (f.mm > 0)
        assert on_box.sum() == 0
        if k < 20:
            still.append(s.tracked)
            continue
        if k >= 40:
            m = s.mask()
            waved.append((m & truth).sum() / max((m | truth).sum(), 1))
    assert not any(still[LEARN:])          # nothing has moved yet: there is no one to find
    assert min(waved) >= 0.95, f"worst IoU {min(waved):.3f} while standing still again"


def test_empty_scene_has_no_players_and_the_floor_is_found():
    cam = camera_for(320, 1.1, -12.0)
    room = Room(wall=4.0, boxes=(Box(0.8, 2.5, 0.7, 0.5, 0.9, 0),))
    bg = render_background(cam, room)
    r = render_people(bg, [])
    model = DisparityModel()
    rng = np.random.default_rng(0)
    seg = Segmenter(cam.intrinsics)
    for _ in range(40):
        s = seg.update(sense(r.depth, r.cos, cam, model, KinectNoise(), rng).mm)
        assert not s.players.any() and s.tracked == 0
    floor = seg.floor
    assert floor is not None
    truth = cam.floor_plane()                         # height = n . p + H
    assert np.degrees(np.arccos(np.dot(floor.normal, truth[:3]))) < 1.0
    assert floor.offset == pytest.approx(truth[3], abs=0.02)


def test_fit_floor_none_without_a_floor():
    cam = camera_for(160)
    d = np.full(cam.shape, 2000, np.uint16)          # a wall facing the sensor: no floor
    assert fit_floor(d, cam.intrinsics) is None


def test_wrong_frame_size_is_refused():
    seg = Segmenter(camera_for(320).intrinsics)
    with pytest.raises(ValueError):
        seg.update(np.zeros((480, 640), np.uint16))


# UTD-MHAD sequences (real Kinect v1 depth, the background removed by the dataset's authors:
# every reading is the person), two of each of the four subjects
REAL_IN_VIEW = ("a1_s1_t1", "a9_s1_t2", "a16_s2_t1", "a24_s2_t2", "a5_s3_t1", "a13_s3_t2",
                "a21_s4_t1", "a27_s4_t2")


def test_a_real_person_in_view_from_the_first_frame_with_the_background_removed():
    """Real depth where only the person has readings (no floor, no room), the person there
    from the first frame: they are found, whole, from the first frames on (once something
    of them moved off where it was: an empty box of no reading is never a person) and kept.
    Before: the background learned them, and a quarter of the frames had anyone."""
    from realdata import full_set
    from kiosk_mocap.sensor.depth import DepthIntrinsics
    folder = full_set("utdmhad")
    found, frames, first_found = 0, 0, []
    for name in REAL_IN_VIEW:
        with np.load(folder / f"{name}.npz") as data:
            depth = data["depth_mm"]
            intrinsics = DepthIntrinsics(fx=float(data["fx"]), fy=float(data["fy"]),
                                         cx=float(data["cx"]), cy=float(data["cy"]),
                                         width=320, height=240)
        seg = Segmenter(intrinsics)
        first = None
        for k, frame in enumerate(depth):
            s = seg.update(frame)
            person = frame > 0
            whole = s.tracked and (s.mask() & person).sum() >= 0.95 * person.sum()
            assert not (s.players > 0)[~person].any()
            if whole and first is None:
                first = k
            if first is not None:
                frames += 1
                found += bool(whole)
        assert seg.floor is None                     # legs and feet are not a floor
        first_found.append(first)
    assert all(f is not None and f <= 15 for f in first_found), first_found
    assert found == frames, f"whole in {found} of {frames} frames once found"


def test_someone_in_view_from_the_first_frame_in_a_room_is_found_at_once_and_a_box_never():
    """A walker in the room from the first frame (no empty room first) and a box beside the
    path: the walker is found within a fifth of a second (once what they uncover shows they
    are not furniture), whole (IoU >= 0.95) three frames later and from then on; the box,
    which stands out like them but never moves, is never anyone's."""
    walk = _motion("cmu_08_02")
    shape = BodyShape.random(6)
    room = Room(wall=4.6, boxes=(Box(-1.2, 2.2, 0.6, 0.5, 0.9, 10),))
    placement = _standing_at(walk, shape, Placement(distance=2.7, x=0.1), 40)
    seq = _sequence([walk], [placement], [shape], room, frames=40)
    assert (seq.frame(0).person == 1).sum() > 1000
    ious, _ = _evaluate(seq, 40, first=0)
    assert ious and ious[0][0] <= 6, ious[:1]
    whole = [(k, iou) for k, iou in ious if k >= ious[0][0] + 3]
    worst = min(whole, key=lambda x: x[1])
    assert len(whole) >= 30 and worst[1] >= 0.95, f"IoU {worst[1]:.3f} at frame {worst[0]}"

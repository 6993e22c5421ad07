"""The compiled forest walk, mean shift and segmentation passes against the numpy
implementation they replaced (kept as the reference, `reference=True`): the same
probabilities and player images bit for bit, the same modes to float rounding, and the same
skeletons, on real Kinect depth and on renders."""

import numpy as np
import pytest

from kiosk_mocap.body.motion import Motion
from kiosk_mocap.body.stage import StageOptions, build_sequence
from kiosk_mocap.sensor.depth import DepthIntrinsics
from kiosk_mocap.tracking import compiled, fused
from kiosk_mocap.tracking import proposals as proposals_mod
from kiosk_mocap.tracking.features import BACKGROUND_M, person_depth, pixel_points
from kiosk_mocap.tracking.prior import predict, skeleton_prior
from kiosk_mocap.tracking.model import TrackerModel
from kiosk_mocap.tracking.proposals import mean_shift
from kiosk_mocap.tracking.segmentation import Segmenter
from kiosk_mocap.tracking.segmentation.regions import cuts
from kiosk_mocap.tracking.segmentation.config import SegmenterConfig
from kiosk_mocap.tracking.tracker import Tracker

from realdata import DATA, full_set

CLIP = DATA / "cmu" / "cmu_08_02.bvh"


@pytest.fixture(scope="module")
def model():
    return TrackerModel.load()


def utd(name):
    with np.load(full_set("utdmhad") / f"{name}.npz") as z:
        depth = z["depth_mm"]
        intr = DepthIntrinsics(fx=float(z["fx"]), fy=float(z["fy"]), cx=float(z["cx"]),
                               cy=float(z["cy"]), width=depth.shape[2], height=depth.shape[1])
    return depth, intr


def test_forest_walk_equals_the_numpy_walk_on_real_depth(model):
    depth, intr = utd("a10_s1_t1")
    for frame in depth[::18]:
        mask = frame > 0
        rows, cols = np.nonzero(mask)
        dm = person_depth(frame, mask)
        # every pixel, the image's edges included (probes off the image read as background)
        for forest in (model.forest, model.cut_forest):
            fast = forest.predict(dm, rows, cols, intr.fx)
            np.testing.assert_array_equal(fast, forest.predict_reference(dm, rows, cols,
                                                                         intr.fx))
        assert fast.shape == (len(rows), forest.classes)
        np.testing.assert_allclose(fast.sum(axis=1), 1.0, atol=1e-3)   # float16 leaves


def test_forest_walk_on_probes_off_the_image_and_no_pixels(model):
    rng = np.random.default_rng(0)
    dm = rng.uniform(0.8, 4.0, (24, 32)).astype(np.float32)
    rows = np.array([0, 0, 23, 23, 12])
    cols = np.array([0, 31, 0, 31, 16])
    f = model.forest
    np.testing.assert_array_equal(f.predict(dm, rows, cols, 285.0),
                                  f.predict_reference(dm, rows, cols, 285.0))
    empty = f.predict(dm, rows[:0], cols[:0], 285.0)
    assert empty.shape == (0, f.classes)


def test_forest_walk_of_nodes_in_any_order_and_a_tree_too_large():
    # two trees whose nodes are numbered breadth first, children before parents in the
    # second: the walk's table renumbers them depth first and walks the same paths
    from kiosk_mocap.tracking.forest import Forest, leaf_numbers
    rng = np.random.default_rng(3)
    #            0   1   2   3   4 | 5   6   7   8   9  10  11
    feature = np.array([0, 1, -1, -1, -1, -1, -1, -1, 2, 3, -1, 1], np.int32)
    left = np.array([1, 3, -1, -1, -1, -1, -1, -1, 6, 10, -1, 5], np.int32)
    right = np.array([2, 4, -1, -1, -1, -1, -1, -1, 9, 7, -1, 8], np.int32)
    forest = Forest(pool=rng.uniform(-0.3, 0.3, (4, 4)).astype(np.float32), feature=feature,
                    threshold=rng.uniform(-0.2, 0.2, 12), left=left, right=right,
                    leaf=leaf_numbers(feature),
                    leaf_probs=rng.dirichlet(np.ones(5), 7).astype(np.float32),
                    roots=np.array([0, 11], np.int32), depth=3)
    dm = rng.uniform(0.8, 3.0, (30, 40)).astype(np.float32)
    rows, cols = np.nonzero(rng.uniform(size=dm.shape) < 0.5)
    np.testing.assert_array_equal(forest.predict(dm, rows, cols, 285.0),
                                  forest.predict_reference(dm, rows, cols, 285.0))
    # with 31 bits for the feature, one is left for a right child's offset from its root:
    # depth first the first tree runs 0, 1, 3, 4, 2, and node 4 comes 3 after the root
    _, _, too_far = compiled.preorder_table(feature, np.zeros(12, np.int32), left, right,
                                            forest.leaf, forest.roots, 31)
    assert too_far == 3


def test_mean_shift_equals_the_numpy_one_with_ties_and_rows_of_every_size():
    rng = np.random.default_rng(1)
    pts = rng.normal(0, 0.3, (400, 3)) + [0, 0, 2.5]
    w = rng.uniform(0, 1, (12, 400))
    w[w < 0.6] = 0                                  # ~160 points a row
    w[1, 10:] = 0                                   # 10 points
    w[2, 3:] = 0                                    # fewer points than seeds
    w[3] = 0                                        # none
    w[4, :300] = 0.5                                # ties: the heaviest rank in index order
    w[5] = np.where(rng.uniform(size=400) < 0.02, 1.0, 0.0)
    bw = rng.uniform(0.05, 0.12, 12)
    share = np.where(np.arange(12) % 2 == 0, 1.0, 0.0)
    for seeds in (2, 4):
        ma, da = mean_shift(pts, w, bw, seeds=seeds, every_seed=True, seed_share=share)
        mb, db = mean_shift(pts, w, bw, seeds=seeds, every_seed=True, seed_share=share,
                            reference=True)
        assert ma.shape == (12, seeds, 3)
        np.testing.assert_array_equal(np.isnan(ma), np.isnan(mb))
        np.testing.assert_allclose(ma, mb, rtol=0, atol=1e-9)
        np.testing.assert_allclose(da, db, rtol=1e-9)
        assert np.isnan(ma[3]).all() and (da[3] == 0).all()


def test_segmenter_gives_the_reference_player_images(model):
    depth, intr = utd("a10_s1_t1")
    seq = build_sequence(Motion.load(CLIP), StageOptions(distance=2.5, body=12, seed=3,
                                                         width=320))
    renders = [seq.frame(k).mm for k in range(0, 45, 3)]
    # real depth with the background removed (someone there from the first frame), then
    # a render of a room with a floor
    for intrinsics, frames in ((intr, list(depth[:30])), (seq.camera.intrinsics, renders)):
        fast, ref = Segmenter(intrinsics), Segmenter(intrinsics, reference=True)
        tracked = 0
        for frame in frames:
            a, b = fast.update(frame), ref.update(frame)
            np.testing.assert_array_equal(a.players, b.players)
            assert a.tracked == b.tracked and a.people == b.people
            tracked += a.tracked > 0
        assert tracked > len(frames) // 2


def test_depth_jump_cuts_equal_the_numpy_ones_on_every_kind_of_reading():
    rng = np.random.default_rng(2)
    depth = rng.integers(400, 4500, (40, 50)).astype(np.uint16)
    depth[rng.uniform(size=depth.shape) < 0.2] = 0                  # no reading
    depth[:5, :5] = 40000                                           # wraps as int16
    for div in (32, 20):
        c = SegmenterConfig(jump_div=div)
        for a, b in zip(cuts(depth, c), cuts(depth, c, reference=True)):
            assert a.dtype == b.dtype
            np.testing.assert_array_equal(a, b)


def _same_skeletons(fast, ref):
    assert len(fast) == len(ref)
    tracked = 0
    for a, b in zip(fast, ref):
        np.testing.assert_array_equal(a.states, b.states)
        np.testing.assert_array_equal(np.isnan(a.positions), np.isnan(b.positions))
        np.testing.assert_allclose(a.positions, b.positions, rtol=0, atol=1e-6)
        np.testing.assert_allclose(a.smoothed, b.smoothed, rtol=0, atol=1e-6)
        tracked += int((a.states == 2).sum())
    return tracked


def _track(tracker, frames):
    return [tracker.update(f) for f in frames]


def test_tracker_gives_the_reference_skeletons_on_real_kinect_depth(model):
    depth, intr = utd("a1_s2_t1")
    # half a second of the empty (background removed) room first, then the person
    frames = [np.zeros_like(depth[0])] * 15 + list(depth[:40])
    fast = _track(Tracker(intr, model), frames)
    ref = _track(Tracker(intr, model, reference=True), frames)
    assert _same_skeletons(fast, ref) > 100               # Tracked joints to compare


def test_tracker_gives_the_reference_skeletons_on_a_640x480_render(model):
    seq = build_sequence(Motion.load(CLIP), StageOptions(distance=2.2, body=13, seed=4,
                                                         width=640))
    frames = [seq.frame(k).mm for k in range(0, 60, 3)]
    fast = _track(Tracker(seq.camera.intrinsics, model), frames)
    ref = _track(Tracker(seq.camera.intrinsics, model, reference=True), frames)
    assert _same_skeletons(fast, ref) > 0
    # the frames ran the kernels `warm_up` compiled: none was compiled (or loaded) anew in
    # a frame, which would stall it
    for kernel in (compiled.forest_probabilities, compiled.mean_shift_rows, compiled.support,
                   compiled.part_weights, compiled.framed_image, fused.person_depth,
                   fused.weigh_parts, fused.bone_exponents, fused.reweigh_limbs,
                   fused.after_shift, fused.joint_filter, fused.pixel_points):
        assert len(kernel.signatures) == 1, kernel.signatures


def test_the_mean_shifts_exp_is_maths_to_the_last_place():
    xs = np.concatenate([-np.geomspace(1e-12, 699.0, 1500), -np.linspace(0.0, 40.0, 1501)])
    ours = np.array([compiled.exp_nonpositive(x) for x in xs])
    exact = np.exp(xs)
    assert (np.abs(ours - exact) <= np.spacing(exact)).all()       # one unit, at most
    assert compiled.exp_nonpositive(-701.0) == 0.0 and compiled.exp_nonpositive(0.0) == 1.0


def test_the_fused_glue_gives_the_numpy_glues_numbers_bit_for_bit(model):
    seq = build_sequence(Motion.load(CLIP), StageOptions(distance=2.2, body=13, seed=4,
                                                         width=640))
    tracker = Tracker(seq.camera.intrinsics, model, reference=True)
    for k in range(0, 30, 3):
        tracker.update(seq.frame(k).mm)
    d = tracker.tracking_frame(seq.frame(33).mm)
    mask = tracker.segmenter.update(d).mask() & (d > 0)
    np.testing.assert_array_equal(fused.person_depth(d, mask, BACKGROUND_M),
                                  person_depth(d, mask))
    points, probs, step = tracker.classify(d, mask)
    rows, cols = np.nonzero(mask[::step, ::step])
    i = tracker.intrinsics
    np.testing.assert_array_equal(fused.pixel_points(d, rows * step, cols * step, i.cx, i.cy,
                                                     i.fx, i.fy),
                                  pixel_points(d, rows * step, cols * step, i))
    dm = person_depth(d, mask)
    for cut_off in (False, True):                # the cut-off forest's share blended in
        np.testing.assert_array_equal(
            model.part_probabilities(dm, rows * step, cols * step, tracker.intrinsics.fx,
                                     cut_off),
            model.part_probabilities(dm, rows * step, cols * step, tracker.intrinsics.fx,
                                     cut_off, reference=True))
    skeleton = predict(tracker.fit.previous, tracker.fit.earlier)
    assert np.isfinite(skeleton).all()
    prior = skeleton_prior(points, probs, skeleton)
    np.testing.assert_array_equal(prior, skeleton_prior(points, probs, skeleton,
                                                        reference=True))
    assert not np.array_equal(prior, probs)
    # the bookkeeping after the mean shift, both ways from the same modes
    m = model
    pooled = prior @ proposals_mod.pooling_matrix(prior.shape[1])
    pooled = np.concatenate([pooled, prior @ proposals_mod._boundary_matrix(prior.shape[1])],
                            axis=1)
    area = (points[:, 2] / tracker.intrinsics.fx * step) ** 2
    lm, rm = proposals_mod._pair_matrices(prior.shape[1])
    every, wl, wr = compiled.part_weights(pooled, prior @ lm, prior @ rm, area,
                                          np.float32(0.14))
    pair_bw = 0.5 * (m.bandwidth[proposals_mod.PAIRS] + m.bandwidth[proposals_mod.PAIR_RIGHT])
    bw = np.concatenate([m.bandwidth, np.repeat(m.bandwidth[proposals_mod._BOUNDARY_JOINTS], 2),
                         pair_bw])
    share = np.concatenate([np.zeros(len(pooled[0])), np.ones(len(proposals_mod.PAIRS))])
    modes, dens = mean_shift(points, every, bw, every_seed=True, seed_share=share)
    push = tracker.push_m()
    for blend in (m.blend, None):
        ours = proposals_mod._compiled_after_shift(points, every, wl, wr, modes, dens,
                                                   m.bandwidth, pair_bw, push, blend)
        theirs = proposals_mod.after_shift(points, every, wl, wr, modes, dens, m.bandwidth,
                                           pair_bw, push, blend)
        # the support's sums (near, pair_conf, pair_left) run in another order
        # (`proposals.support`), the rest is the same arithmetic
        for k, (a, b) in enumerate(zip(ours, theirs)):
            if k in (1, 5, 6):
                np.testing.assert_allclose(a, b, rtol=1e-12, atol=0)
            else:
                np.testing.assert_array_equal(a, b)
    assert np.isfinite(ours[0]).all() and np.isfinite(ours[4]).any()


def test_the_compiled_joint_filter_gives_the_numpy_ones_numbers():
    from kiosk_mocap.tracking.smoothing import PRESETS, JointFilter
    rng = np.random.default_rng(5)
    walk = np.cumsum(rng.normal(0, 0.02, (60, 20, 3)), axis=0) + [0, 0, 2.5]
    states = rng.choice([0, 1, 2], (60, 20), p=[0.1, 0.2, 0.7]).astype(np.uint8)
    walk[rng.uniform(size=(60, 20)) < 0.05] = 0.0          # lost joints read as zeros
    for params in PRESETS.values():
        ours, theirs = JointFilter(params), JointFilter(params, reference=True)
        for k, (pos, st) in enumerate(zip(walk, states)):
            if k == 30:
                ours.reset()
                theirs.reset()
            np.testing.assert_array_equal(ours.update(pos, st), theirs.update(pos, st))
        np.testing.assert_array_equal(ours.count, theirs.count)

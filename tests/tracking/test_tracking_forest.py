"""Depth-comparison features and the forest (compiled and numpy), against hand values and
scikit-learn."""

import numpy as np
import pytest

from kiosk_mocap.errors import InputError
from kiosk_mocap.tracking import forest as forest_mod
from kiosk_mocap.tracking.features import (BACKGROUND_M, depth_features, feature_matrix,
                                           person_depth, random_pool, top_cut_width)
from kiosk_mocap.tracking.forest import forest_from_sklearn
from kiosk_mocap.tracking.model import TrackerModel


def _scene(z=2.0):
    """A 60x80 image: a wall at z, a 20x20 block 0.3 m nearer at rows 20..39, cols 30..49."""
    d = np.full((60, 80), int(z * 1000), np.uint16)
    d[20:40, 30:50] = int((z - 0.3) * 1000)
    d[0, 0] = 0                                    # no reading
    return d


def test_feature_hand_values_and_depth_scaling():
    depth_mm = _scene(2.0)
    mask = np.ones_like(depth_mm, bool)
    dm = person_depth(depth_mm, mask)
    assert dm[0, 0] == BACKGROUND_M and dm[5, 5] == pytest.approx(2.0)
    focal = 100.0
    # pixel (30, 40) on the block, d = 1.7: u = (0.17, 0) lands 0.17*100/1.7 = 10 px right
    # (col 50, the wall at 2.0); v = (0, -0.17) lands 10 px up (row 20, still the block)
    off = np.array([[0.17, 0.0, 0.0, -0.17]], np.float32)
    f = depth_features(dm, np.array([30]), np.array([40]), off, focal)
    assert f[0] == pytest.approx(2.0 - 1.7, abs=1e-6)
    # the same body twice as far (and half the size in pixels) gives the same feature:
    far = np.full((60, 80), 4000, np.uint16)
    far[25:35, 35:45] = 3700                      # the block, but at twice the distance
    dmf = person_depth(far, np.ones_like(far, bool))
    off2 = np.array([[0.37, 0.0, 0.0, 0.0]], np.float32)     # 0.37*100/3.7 = 10 px
    g = depth_features(dmf, np.array([30]), np.array([40]), off2, focal)
    h = depth_features(dm, np.array([30]), np.array([40]),
                       np.array([[0.34, 0.0, 0.0, 0.0]], np.float32), focal)  # 20 px at 1.7
    assert g[0] == pytest.approx(h[0]) == pytest.approx(0.3, abs=1e-6)


def test_probes_off_the_person_or_image_read_background():
    depth_mm = _scene(2.0)
    mask = np.zeros_like(depth_mm, bool)
    mask[20:40, 30:50] = True                      # only the block is the person
    dm = person_depth(depth_mm, mask)
    off = np.array([[0.17, 0.0, 0.0, 0.0], [0.0, 0.0, 100.0, 0.0]], np.float32)
    f = depth_features(dm, np.array([30, 30]), np.array([40, 40]), off, 100.0)
    assert f[0] == pytest.approx(BACKGROUND_M - 1.7)         # col 50: not the person
    assert f[1] == pytest.approx(1.7 - BACKGROUND_M)         # far outside the image


def test_feature_matrix_equals_one_feature_at_a_time():
    rng = np.random.default_rng(1)
    depth_mm = (rng.uniform(1500, 2500, (40, 50))).astype(np.uint16)
    mask = rng.uniform(size=depth_mm.shape) < 0.8
    dm = person_depth(depth_mm, mask)
    rows, cols = np.nonzero(mask)
    pool = random_pool(30, rng)
    x = feature_matrix(dm, rows, cols, pool, 120.0)
    for k in range(len(pool)):
        one = depth_features(dm, rows, cols, np.broadcast_to(pool[k], (len(rows), 4)), 120.0)
        np.testing.assert_array_equal(x[:, k], one)


def _fitted(rng, trees=3, depth=12):
    sklearn = pytest.importorskip("sklearn.ensemble")
    depth_mm = (rng.uniform(1500, 2600, (60, 80))).astype(np.uint16)
    depth_mm[:, :40] -= 400                         # some structure to learn
    mask = rng.uniform(size=depth_mm.shape) < 0.9
    dm = person_depth(depth_mm, mask)
    rows, cols = np.nonzero(mask)
    labels = (cols // 10 + 1).astype(np.int64)     # labels 1..8, never 0 or 9..31
    pool = random_pool(50, rng, reach=0.4)
    x = feature_matrix(dm, rows, cols, pool, 100.0)
    rf = sklearn.RandomForestClassifier(n_estimators=trees, max_depth=depth, max_features=10,
                                        random_state=0).fit(x, labels)
    return rf, dm, rows, cols, x, pool


def trees_of(rf):
    return len(rf.estimators_)


def test_path_only_inference_equals_sklearn():
    rng = np.random.default_rng(2)
    rf, dm, rows, cols, x, pool = _fitted(rng)
    forest = forest_from_sklearn(rf.estimators_, [rf.classes_] * trees_of(rf), 32, pool)
    ours = forest.predict(dm, rows, cols, 100.0)
    theirs = rf.predict_proba(x)
    assert ours.shape == (len(rows), 32)
    np.testing.assert_allclose(ours[:, rf.classes_], theirs, atol=1e-6)
    assert np.all(ours[:, [0, 9, 31]] == 0)
    # the numpy walk is the same arithmetic: the same float32 probabilities, bit for bit
    np.testing.assert_array_equal(forest.predict_reference(dm, rows, cols, 100.0), ours)
    # tree by tree: the leaf each pixel reaches is sklearn's apply()
    leaves = forest.leaves(dm, rows, cols, 100.0)
    for t, est in enumerate(rf.estimators_):
        np.testing.assert_array_equal(leaves[t] - forest.roots[t], est.apply(x))


def test_inference_evaluates_only_the_features_on_the_path(monkeypatch):
    rng = np.random.default_rng(3)
    rf, dm, rows, cols, x, pool = _fitted(rng, trees=2, depth=6)
    forest = forest_from_sklearn(rf.estimators_, [rf.classes_] * trees_of(rf), 32, pool)
    evaluated = []
    real = forest_mod.probe_features

    def counting(flat, shape, r, *rest):
        evaluated.append(len(r))
        return real(flat, shape, r, *rest)
    monkeypatch.setattr(forest_mod, "probe_features", counting)
    forest.predict_reference(dm, rows, cols, 100.0)
    # one feature per pixel per level per tree at most: the decision path lengths
    path = sum(int(est.decision_path(x).sum()) - len(rows) for est in rf.estimators_)
    assert sum(evaluated) == path
    assert sum(evaluated) <= 2 * 6 * len(rows) < len(rows) * len(pool)


def test_model_round_trip_and_bad_files(tmp_path):
    rng = np.random.default_rng(4)
    rf, dm, rows, cols, x, pool = _fitted(rng, trees=2, depth=5)
    forest = forest_from_sklearn(rf.estimators_, [rf.classes_] * trees_of(rf), 32, pool, {"note": "test"})
    model = TrackerModel(forest, np.linspace(0.01, 0.1, 20))
    path = tmp_path / "m.npz"
    model.save(path)
    back = TrackerModel.load(path)
    np.testing.assert_array_equal(back.forest.feature, forest.feature)
    # the file holds the walk's float32 thresholds: every pixel reaches the same leaves
    with np.load(path) as z:
        assert z["threshold"].dtype == np.float32
    np.testing.assert_array_equal(back.forest.leaves(dm, rows, cols, 100.0),
                                  forest.leaves(dm, rows, cols, 100.0))
    # a file of before (float64 thresholds, leaf numbers stored) loads to the same forest
    with np.load(path) as z:
        older = dict({k: z[k] for k in z.files}, threshold=forest.threshold, leaf=forest.leaf)
    np.savez_compressed(tmp_path / "older.npz", **older)
    old = TrackerModel.load(tmp_path / "older.npz").forest
    np.testing.assert_array_equal(old.node_table.view(np.int32),
                                  back.forest.node_table.view(np.int32))
    np.testing.assert_array_equal(old.leaf, forest.leaf)
    np.testing.assert_allclose(back.forest.predict(dm, rows, cols, 100.0),
                               forest.predict(dm, rows, cols, 100.0), atol=2e-3)
    np.testing.assert_allclose(back.push_m, model.push_m)
    assert np.isnan(back.pelvis_width_m)         # none learned: the same push for every body
    assert back.meta["note"] == "test"
    np.testing.assert_array_equal(back.part_weight, np.ones(32))     # none given: ones
    # part weights: each probability times its part's weight, rows summing to 1 again
    weight = np.ones(32)
    weight[[3, 7]] = 4.0, 0.5
    model.part_weight = weight
    model.save(path)
    back = TrackerModel.load(path)
    np.testing.assert_array_equal(back.part_weight, weight)
    p = back.forest.predict(dm, rows, cols, 100.0).astype(np.float64)
    expect = p * weight / (p * weight).sum(axis=1, keepdims=True)
    np.testing.assert_allclose(back.part_probabilities(dm, rows, cols, 100.0), expect,
                               rtol=1e-5, atol=1e-7)
    model.part_weight = np.ones(5)
    model.save(path)
    with pytest.raises(InputError, match="part weights"):
        TrackerModel.load(path)
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a model")
    with pytest.raises(InputError) as err:
        TrackerModel.load(bad)
    assert "allow_pickle" not in str(err.value)          # no advice to load it unsafely
    # a good model cut short, and one with bytes of a member damaged
    model.part_weight = weight
    model.save(path)
    whole = path.read_bytes()
    bad.write_bytes(whole[:len(whole) // 2])
    with pytest.raises(InputError, match="not a complete .npz"):
        TrackerModel.load(bad)
    damaged = bytearray(whole)
    mid = len(damaged) // 2
    damaged[mid:mid + 400] = bytes(b ^ 0x5A for b in damaged[mid:mid + 400])
    bad.write_bytes(bytes(damaged))
    with pytest.raises(InputError, match="not a complete .npz"):
        TrackerModel.load(bad)
    # a leaf distribution missing: the leaves would be read off by one
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    np.savez(bad, **dict(arrays, leaf_probs=arrays["leaf_probs"][:-1]))
    with pytest.raises(InputError, match="not as many leaf distributions as leaves"):
        TrackerModel.load(bad)
    # the pelvis width the push-in was learned for comes back; one no body has is refused
    model.pelvis_width_m = 0.21
    model.save(path)
    assert TrackerModel.load(path).pelvis_width_m == 0.21
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    np.savez(bad, **dict(arrays, pelvis_width_m=np.float64(-1.0)))
    with pytest.raises(InputError, match="pelvis width"):
        TrackerModel.load(bad)
    with pytest.raises(InputError):
        TrackerModel.load(tmp_path / "missing.npz")
    np.savez(tmp_path / "other.npz", a=np.zeros(3))
    with pytest.raises(InputError):
        TrackerModel.load(tmp_path / "other.npz")


def test_node_table_threshold_decides_float32_features_as_the_float64_one():
    # sklearn compares a float32 feature with a float64 threshold; the node table holds a
    # float32 threshold, which must send every float32 value the same way
    thresholds = np.array([0.1, -0.3, 1 / 3, 2.0, 0.5, -1e-9])
    n = len(thresholds)
    forest = forest_mod.Forest(
        pool=np.zeros((1, 4), np.float32), feature=np.zeros(n, np.int32),
        threshold=thresholds, left=np.zeros(n, np.int32), right=np.zeros(n, np.int32),
        leaf=np.full(n, -1, np.int32), leaf_probs=np.ones((1, 32), np.float32) / 32,
        roots=np.zeros(1, np.int32), depth=1)
    t32 = forest.node_table[:, 4]
    for th, t in zip(thresholds, t32):
        near = np.float32(th)
        values = np.array([np.nextafter(near, np.float32(-np.inf)), near,
                           np.nextafter(near, np.float32(np.inf))], np.float32)
        np.testing.assert_array_equal(values <= t, values.astype(np.float64) <= th)


def test_part_weights_by_hand():
    from kiosk_mocap.tracking.training import part_weights
    counts = np.array([0, 10, 30, 60])
    # shares 0.1, 0.3, 0.6; to the power -1: 10, 3.33, 1.67, mean 5; an unseen part keeps 1
    np.testing.assert_allclose(part_weights(counts, balance=1.0), [1.0, 2.0, 2 / 3, 1 / 3])
    np.testing.assert_allclose(part_weights(counts, balance=0.0), 1.0)
    half = part_weights(counts, balance=0.5)
    np.testing.assert_allclose(half[1:] / half[1:].mean(), half[1:])
    np.testing.assert_allclose(half[1] / half[3], np.sqrt(6.0))


def test_top_cut_width_by_hand():
    mask = np.zeros((4, 12), bool)
    depth = np.zeros((4, 12), np.uint16)
    assert top_cut_width(mask, depth, 100.0) == 0.0
    mask[1:, :] = True                                  # the person below the first row only
    depth[:] = 2000
    assert top_cut_width(mask, depth, 100.0) == 0.0
    # two runs along the first row: 2 pixels at 2 m (0.04 m) and 4 pixels at 3 m whose last
    # has no reading, so 3 pixels at a median 3 m: 3 * 3 / 100 = 0.09 m
    mask[0] = False
    mask[0, 1:3] = True
    mask[0, 5:9] = True
    depth[0] = 0
    depth[0, 1:3] = 2000
    depth[0, 5:9] = (3000, 3000, 4000, 0)
    assert top_cut_width(mask, depth, 100.0) == pytest.approx(0.09)


def test_model_with_a_cut_off_forest_round_trips(tmp_path):
    rng = np.random.default_rng(5)
    rf, dm, rows, cols, x, pool = _fitted(rng, trees=2, depth=5)
    forest = forest_from_sklearn(rf.estimators_, [rf.classes_] * trees_of(rf), 32, pool)
    cut = forest_from_sklearn(rf.estimators_[1:], [rf.classes_], 32, pool)  # one tree alone
    weight = np.linspace(0.5, 2.0, 32)
    model = TrackerModel(forest, np.linspace(0.01, 0.1, 20), part_weight=weight,
                         cut_forest=cut)
    path = tmp_path / "m.npz"
    model.save(path)
    back = TrackerModel.load(path)
    assert back.cut_forest.trees == 1 and back.cut_forest.depth == cut.depth
    np.testing.assert_array_equal(back.cut_forest.leaves(dm, rows, cols, 100.0),
                                  cut.leaves(dm, rows, cols, 100.0))
    # cut off: the two forests' probabilities, each weighted and renormalised, averaged
    # over their three trees (two in the forest, one cut-off)
    def weighted(p):
        p = p.astype(np.float64) * weight
        return p / p.sum(axis=1, keepdims=True)
    main = weighted(back.forest.predict(dm, rows, cols, 100.0))
    other = weighted(back.cut_forest.predict(dm, rows, cols, 100.0))
    np.testing.assert_allclose(back.part_probabilities(dm, rows, cols, 100.0), main,
                               rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(back.part_probabilities(dm, rows, cols, 100.0, cut_off=True),
                               (2 * main + other) / 3, rtol=1e-5, atol=1e-7)
    assert not np.allclose(main, other)
    # without one, cut_off changes nothing
    plain = TrackerModel(back.forest, back.push_m, part_weight=weight)
    np.testing.assert_array_equal(plain.part_probabilities(dm, rows, cols, 100.0, True),
                                  plain.part_probabilities(dm, rows, cols, 100.0))


@pytest.mark.parametrize("top_rows, top_cols, width, cut_off", [
    (slice(10, 160), slice(100, 200), None, False),  # the person below the top of the image
    (slice(0, 160), slice(100, 200), None, True),    # a torso cut off: 100 px at 2 m, 0.7 m
    (slice(0, 20), slice(145, 160), None, False),    # a head's 15 px (0.105 m): not for a
    (slice(0, 20), slice(145, 160), 0.10, True),     # model of 0.25 m cuts, but for 0.10 m
    (slice(0, 20), slice(150, 160), 0.10, False),    # a hand's 10 px (0.07 m): for neither
])
def test_tracker_adds_the_cut_off_forest_where_the_top_cuts_the_person_off(top_rows, top_cols,
                                                                           width, cut_off):
    from kiosk_mocap.body.camera import kinect_intrinsics
    from kiosk_mocap.tracking.tracker import Tracker
    rf, _, _, _, _, pool = _fitted(np.random.default_rng(5), trees=2, depth=5)
    # a model that does not record its cut width is one of the first, grown on 0.25 m cuts
    meta = {} if width is None else {"options": {"cut_width_m": width}}
    model = TrackerModel(
        forest_from_sklearn(rf.estimators_[:1], [rf.classes_], 32, pool),
        np.zeros(20), meta=meta,
        cut_forest=forest_from_sklearn(rf.estimators_[1:], [rf.classes_], 32, pool))
    assert model.cut_width_m == (0.25 if width is None else width)
    intr = kinect_intrinsics(320)
    depth = np.full((240, 320), 3500, np.uint16)
    mask = np.zeros(depth.shape, bool)
    mask[20:, 100:200] = True        # down to the image's last row: no cut there to continue
    mask[top_rows, top_cols] = True
    depth[mask] = 2000
    assert (top_cut_width(mask, depth, intr.fx) >= model.cut_width_m) == cut_off
    tracker = Tracker(intr, model)
    points, probs, step = tracker.classify(depth, mask)
    rows, cols = np.nonzero(mask[::step, ::step])
    expect = model.part_probabilities(person_depth(depth, mask), rows * step, cols * step,
                                      intr.fx, cut_off=cut_off)
    np.testing.assert_array_equal(probs, expect)
    other = model.part_probabilities(person_depth(depth, mask), rows * step, cols * step,
                                     intr.fx, cut_off=not cut_off)
    assert not np.allclose(probs, other)

"""Weighted mean shift and joint proposals."""

import numpy as np
import pytest

from kiosk_mocap.body.parts import JOINT_PART_LABELS, PART
from kiosk_mocap.skeleton import JOINT_INDEX
from kiosk_mocap.tracking.proposals import (PAIRS, mean_shift, pelvis_width, pooling_matrix,
                                           propose, quantiles, side_axis)


def _blob(rng, centre, n, sigma=0.02):
    return np.asarray(centre) + rng.normal(scale=sigma, size=(n, 3))


def _reference_mode(points, w, b, start, iterations=200):
    """Plain mean shift from one start, written out loop by loop."""
    m = np.array(start, float)
    for _ in range(iterations):
        num = np.zeros(3)
        den = 0.0
        for x, wi in zip(points, w):
            k = wi * np.exp(-np.sum((x - m) ** 2) / b ** 2)
            num += k * x
            den += k
        m = num / den
    return m


def test_mode_is_the_heavier_cluster_and_a_fixed_point():
    rng = np.random.default_rng(0)
    a = _blob(rng, [0.0, 0.0, 2.0], 120)
    b = _blob(rng, [0.4, 0.1, 2.1], 60)
    pts = np.concatenate([a, b])
    w = np.ones((2, len(pts)))
    w[1, :120] = 0.1                             # second weighting favours cluster b
    modes, dens = mean_shift(pts, w, np.array([0.06, 0.06]), iterations=30)
    ref_a = _reference_mode(pts, w[0], 0.06, a.mean(0))
    ref_b = _reference_mode(pts, w[1], 0.06, b.mean(0))
    np.testing.assert_allclose(modes[0], ref_a, atol=2e-3)
    np.testing.assert_allclose(modes[1], ref_b, atol=2e-3)
    assert dens[0] > 0 and dens[1] > 0


def test_empty_weights_give_no_mode():
    pts = np.zeros((5, 3))
    modes, dens = mean_shift(pts, np.zeros((3, 5)), np.full(3, 0.05))
    assert np.isnan(modes).all() and (dens == 0).all()


def test_pooling_matrix_follows_joint_parts():
    m = pooling_matrix()
    for j, labels in enumerate(JOINT_PART_LABELS):
        assert set(np.flatnonzero(m[:, j])) == set(labels)
    assert m[0].sum() == 0                        # "not a body" never votes


def _hand_cloud(rng, z, n):
    """A hand patch of 10x10 cm at depth z seen by n pixels."""
    xy = rng.uniform(-0.05, 0.05, (n, 2))
    return np.column_stack([xy, np.full(n, z)])


def test_depth_squared_weight_makes_confidence_an_area():
    rng = np.random.default_rng(1)
    focal = 285.0
    hand = PART["hand_left"]
    j = JOINT_INDEX["HandLeft"]
    out = []
    for z in (1.5, 3.0):
        # the pixels a 10x10 cm patch covers at depth z (fewer as z grows)
        n = int(round((0.1 * focal / z) ** 2))
        pts = _hand_cloud(rng, z, n)
        probs = np.zeros((n, 32), np.float32)
        probs[:, hand] = 1.0
        out.append(propose(pts, probs, focal, 1, np.zeros(20), np.full(20, 0.2)))
    a, b = out[0].confidence[j], out[1].confidence[j]
    assert a == pytest.approx(0.01, rel=0.1) and b == pytest.approx(0.01, rel=0.1)
    assert np.isnan(out[0].positions[JOINT_INDEX["FootRight"]]).all()


def test_push_in_along_the_ray_and_probability_threshold():
    rng = np.random.default_rng(2)
    pts = _blob(rng, [0.3, 0.2, 2.0], 200, 0.01)
    probs = np.zeros((200, 32), np.float32)
    probs[:, PART["head_left_upper"]] = 0.5
    probs[:, PART["head_right_lower"]] = 0.5
    probs[:100, PART["knee_left"]] = 0.1         # below the threshold: ignored
    push = np.full(20, 0.1)
    p = propose(pts, probs, 285.0, 1, push, min_prob=0.14)
    h = JOINT_INDEX["Head"]
    s, q = p.surface[h], p.positions[h]
    assert q[2] == pytest.approx(s[2] + 0.1)
    np.testing.assert_allclose(q / q[2], s / s[2])          # same ray
    assert np.isnan(p.positions[JOINT_INDEX["KneeLeft"]]).all()


def test_every_seed_finds_both_blobs_and_pair_candidates_split_them():
    rng = np.random.default_rng(3)
    a = _blob(rng, [-0.2, 0.0, 2.0], 80)         # two elbows 40 cm apart, both labelled
    b = _blob(rng, [0.2, 0.0, 2.0], 50)          # "right" by the forest
    pts = np.concatenate([a, b])
    modes, dens = mean_shift(pts, np.ones((1, len(pts))), np.array([0.06]), seeds=4,
                             iterations=20, every_seed=True, seed_share=1.0)
    near_a = np.linalg.norm(modes[0] - a.mean(0), axis=1) < 0.03
    near_b = np.linalg.norm(modes[0] - b.mean(0), axis=1) < 0.03
    assert near_a.any() and near_b.any()         # the seeds did not all start on one blob
    probs = np.zeros((len(pts), 32), np.float32)
    probs[:, PART["elbow_right"]] = 1.0
    p = propose(pts, probs, 285.0, 1, np.zeros(20))
    k = list(PAIRS).index(JOINT_INDEX["ElbowLeft"])
    got = p.pair_modes[k]
    assert np.isfinite(got).all()
    found = sorted(got[:, 0])
    assert found[0] == pytest.approx(-0.2, abs=0.02) and found[1] == pytest.approx(0.2, abs=0.02)
    assert (p.pair_left[k] == 0.0).all()         # the forest gave neither to the left
    assert p.pair_conf[k].min() > 0


def test_candidates_are_every_blobs_mode_pushed_in_with_its_density_share():
    rng = np.random.default_rng(4)
    a = _blob(rng, [-0.2, 0.0, 2.0], 80)
    b = _blob(rng, [0.2, 0.0, 2.0], 50)
    pts = np.concatenate([a, b])
    probs = np.zeros((len(pts), 32), np.float32)
    probs[:, PART["elbow_right"]] = 1.0
    push = np.full(20, 0.05)
    p = propose(pts, probs, 285.0, 1, push)
    e = JOINT_INDEX["ElbowRight"]
    cand, share = p.candidates[e], p.candidate_share[e]
    densest = np.argmax(share)
    assert share[densest] == 1.0
    np.testing.assert_allclose(cand[densest], p.positions[e])
    on_b = np.linalg.norm(cand / cand[:, 2:3] - b.mean(0) / b.mean(0)[2], axis=1) < 0.015
    assert on_b.any()
    k = np.flatnonzero(on_b)[0]
    assert cand[k, 2] == pytest.approx(b[:, 2].mean() + 0.05, abs=0.01)     # pushed along its ray
    # equal blobs, bandwidth 0.06, sigma 0.02: each point's kernel averages
    # (1 + 2 * 0.02^2 / 0.06^2)^-1.5 about its own blob's mode, so the share is 50 / 80
    assert share[k] == pytest.approx(50 / 80, abs=0.08)
    assert np.isnan(p.candidates[JOINT_INDEX["KneeLeft"]]).all()


def _torso(rng, yaw_deg, centre=(0.1, 0.0, 2.5)):
    """Points of a 36 x 50 cm torso front facing the sensor, turned by yaw (to its left)."""
    w = rng.uniform(-0.18, 0.18, 600)
    h = rng.uniform(-0.25, 0.25, 600)
    t = np.radians(yaw_deg)
    left = np.array([-np.cos(t), 0.0, -np.sin(t)])   # the performer's left, camera space
    return np.asarray(centre) + w[:, None] * left + h[:, None] * [0.0, 1.0, 0.0], left


@pytest.mark.parametrize("yaw", [0.0, 45.0, -45.0])
def test_side_axis_from_the_torso_shape(yaw):
    rng = np.random.default_rng(4)
    pts, left = _torso(rng, yaw)
    probs = np.zeros((len(pts), 32), np.float32)
    # labels on the wrong sides do not matter: the axis comes from the shape
    probs[:, PART["torso_right_upper"]] = 1.0
    hip, shoulder = np.array([0.1, -0.25, 2.6]), np.array([0.1, 0.25, 2.6])
    s = side_axis(pts, probs, hip, shoulder)
    assert s @ left > 0.98
    assert np.isnan(side_axis(pts[:5], probs[:5], hip, shoulder)).all()


@pytest.mark.parametrize("yaw", [0.0, 45.0, -45.0])
def test_pelvis_width_across_the_body_at_every_heading(yaw):
    rng = np.random.default_rng(5)
    pts, left = _torso(rng, yaw)
    probs = np.zeros((len(pts), 32), np.float32)
    probs[:300, PART["torso_left_lower"]] = 0.6     # the forest sure of the lower torso
    probs[300:, PART["torso_right_lower"]] = 0.6
    # a blob the forest is sure of as well, but 0.6 m off (a hand on the far side), and
    # pixels it is unsure of: neither widens the pelvis
    blob = pts[:40] + left * 0.6
    unsure = pts[:40] + left * 0.3
    pts = np.concatenate([pts, blob, unsure])
    probs = np.concatenate([probs, probs[:40], probs[:40] * 0.5])
    centre = np.array([0.1, 0.0, 2.5])
    w = pelvis_width(pts, probs, left, centre)
    # 36 cm wide, uniformly covered: its 10-90 % range is 0.8 of it, whichever way it turns
    assert w == pytest.approx(0.8 * 0.36, abs=0.01)
    assert np.isnan(pelvis_width(pts, probs, np.full(3, np.nan), centre))
    assert np.isnan(pelvis_width(pts[:5], probs[:5], left, centre))
    # seen from the side, the forest sees one side of it: its width is not measured
    one_side = probs.copy()
    one_side[:260, PART["torso_left_lower"]] = 0.0
    one_side[:260, PART["torso_right_lower"]] = 0.6
    assert np.isnan(pelvis_width(pts, one_side, left, centre))


def test_quantiles_are_numpys_to_the_bit():
    rng = np.random.default_rng(5)
    for n in (1, 2, 3, 10, 11, 57, 300):
        for _ in range(20):
            v = rng.normal(0.3, 0.1, n)
            qs = (0.1, 0.9, 0.0, 1.0, 0.5, rng.uniform())
            assert quantiles(v, qs) == list(np.quantile(v, qs))

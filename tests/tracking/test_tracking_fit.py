"""The skeleton fit: states, bone lengths, the previous frame as prior, left/right."""

from pathlib import Path

import numpy as np
import pytest

from kiosk_mocap.body.camera import kinect_intrinsics
from kiosk_mocap.body.motion import Motion
from kiosk_mocap.skeleton import JOINT_INDEX, MIRROR, PARENTS, TrackingState
from kiosk_mocap.tracking.fit import SkeletonFit

DATA = Path(__file__).resolve().parents[2] / ".." / "shared" / "data"
T, I, N = TrackingState.TRACKED, TrackingState.INFERRED, TrackingState.NOT_TRACKED


@pytest.fixture(scope="module")
def walk():
    m = Motion.load(DATA / "cmu" / "cmu_08_03.bvh")
    # in camera space: 2.5 m in front of the sensor, facing it, sensor 0.9 m up
    p = m.positions.copy()
    p[..., 1] -= 0.9
    p[..., 2] = 2.5 + p[..., 2] * 0.0 - (p[..., 2] - p[:, :1, 2])     # walk in place
    return p


def _fit():
    return SkeletonFit(kinect_intrinsics(320))


def _bones(p):
    return np.linalg.norm(p[1:] - p[PARENTS[1:]], axis=1)


def test_confident_proposals_are_tracked_and_kept(walk):
    fit = _fit()
    for k in range(15):
        pos, st = fit.update(walk[k], np.full(20, 0.01))
        assert (st == T).all()
        np.testing.assert_allclose(pos, walk[k])
    learned = np.median([_bones(walk[k]) for k in range(15)], axis=0)
    np.testing.assert_allclose(fit.lengths[1:], learned, rtol=1e-9)
    for k in range(15, 40):                    # afterwards they follow slowly
        fit.update(walk[k], np.full(20, 0.01))
    np.testing.assert_allclose(fit.lengths[1:], learned, rtol=0.03)


def test_missing_joint_is_inferred_from_the_previous_frame(walk):
    fit = _fit()
    for k in range(10):
        fit.update(walk[k], np.full(20, 0.01))
    h = JOINT_INDEX["HandLeft"]
    w = JOINT_INDEX["WristLeft"]
    prop = walk[10].copy()
    prop[h] = np.nan
    conf = np.full(20, 0.01)
    conf[h] = 0.0
    pos, st = fit.update(prop, conf)
    assert st[h] == I and (st[np.arange(20) != h] == T).all()
    # the previous offset to the wrist, at the learned length
    off = walk[9][h] - walk[9][w]
    expect = walk[10][w] + off / np.linalg.norm(off) * fit.lengths[h]
    np.testing.assert_allclose(pos[h], expect, atol=1e-9)
    assert np.linalg.norm(pos[h] - walk[10][h]) < 0.1


def test_bad_bone_length_or_jump_is_not_tracked(walk):
    fit = _fit()
    for k in range(20):
        fit.update(walk[k], np.full(20, 0.01))
    lengths = fit.lengths.copy()
    prop = walk[20].copy()
    e = JOINT_INDEX["ElbowRight"]
    prop[e] = prop[e] + [0.0, 0.6, 0.0]        # a confident but wrong elbow
    pos, st = fit.update(prop, np.full(20, 0.01))
    assert st[e] == I
    assert np.linalg.norm(pos[e] - walk[20][e]) < 0.1
    np.testing.assert_allclose(fit.lengths, lengths, rtol=0.05)     # lengths stay stable


def test_side_flip_keeps_the_previous_place(walk):
    fit = _fit()
    k = next(k for k in range(10, 60)
             if np.linalg.norm(walk[k][JOINT_INDEX["AnkleLeft"]] - walk[k][JOINT_INDEX["AnkleRight"]]) > 0.4)
    for i in range(k - 10, k):
        fit.update(walk[i], np.full(20, 0.01))
    prop = walk[k].copy()
    a = JOINT_INDEX["AnkleLeft"]
    prop[a] = walk[k][MIRROR[a]]                 # the left ankle labelled where the right one is
    pos, st = fit.update(prop, np.full(20, 0.01))
    assert st[a] == I
    assert np.linalg.norm(pos[a] - walk[k][a]) < 0.1
    assert st[MIRROR[a]] == T


def test_both_sides_on_one_spot_keeps_the_stronger(walk):
    fit = _fit()
    for k in range(5):
        fit.update(walk[k], np.full(20, 0.01))
    prop = walk[5].copy()
    h, r = JOINT_INDEX["HandLeft"], JOINT_INDEX["HandRight"]
    prop[r] = prop[h] + 0.01
    conf = np.full(20, 0.01)
    conf[r] = 0.005
    pos, st = fit.update(prop, conf)
    assert st[h] == T and st[r] == I
    assert np.linalg.norm(pos[r] - walk[5][r]) < 0.1


def test_outside_the_view_is_not_tracked(walk):
    fit = _fit()
    prop = walk[0].copy()
    prop[:, 0] += 3.0                          # everything far to the sensor's left
    pos, st = fit.update(prop, np.full(20, 0.01))
    assert (st == N).all() and np.isnan(pos).all()


def test_no_proposals_no_history_is_not_tracked():
    fit = _fit()
    pos, st = fit.update(np.full((20, 3), np.nan), np.zeros(20))
    assert (st == N).all()

"""The SDK joint filter against a hand calculation of its formulas, one joint, one axis."""

import math

import numpy as np
import pytest

from kiosk_mocap.skeleton import TrackingState
from kiosk_mocap.tracking.smoothing import PRESETS, JointFilter, SmoothParameters

T, I, N = TrackingState.TRACKED, TrackingState.INFERRED, TrackingState.NOT_TRACKED


def _run(filt, xs, states):
    out = []
    for x, s in zip(xs, states):
        pos = np.zeros((20, 3))
        pos[:, 1] = 1.0                      # a non-zero position for every joint
        pos[0] = [x, 1.0, 2.0]
        st = np.full(20, T, np.uint8)
        st[0] = s
        out.append(filt.update(pos, st)[0].copy())
    return np.array(out)


def test_defaults_are_the_sdk_defaults():
    p = PRESETS["default"]
    assert (p.smoothing, p.correction, p.prediction, p.jitter_radius,
            p.max_deviation_radius) == (0.5, 0.5, 0.5, 0.05, 0.04)
    assert SmoothParameters() == p
    assert {"default", "gesture", "smooth"} <= set(PRESETS)


def test_matches_hand_calculation():
    # x moves 1.00 -> 1.10 -> 1.13 -> 1.30 (y, z constant so only x changes)
    f = JointFilter(SmoothParameters(0.5, 0.5, 0.5, 0.05, 0.04))
    out = _run(f, [1.00, 1.10, 1.13, 1.30], [T, T, T, T])
    # frame 0: filtered 1.00, trend 0, predicted 1.00
    assert out[0][0] == pytest.approx(1.00)
    # frame 1: filtered = (1.10 + 1.00)/2 = 1.05; trend = 0.05*0.5 + 0 = 0.025;
    # predicted = 1.05 + 0.0125 = 1.0625; |1.0625 - 1.10| = 0.0375 <= 0.04: kept
    assert out[1][0] == pytest.approx(1.0625)
    # frame 2: diff = 1.13 - 1.05 = 0.08 > jitter 0.05: raw kept;
    # filtered = 1.13*0.5 + (1.05 + 0.025)*0.5 = 1.1025; trend = 0.0525*0.5 + 0.025*0.5 = 0.03875
    # predicted = 1.1025 + 0.019375 = 1.121875; |.. - 1.13| = 0.008125: kept
    assert out[2][0] == pytest.approx(1.121875)
    # frame 3: diff = 1.30 - 1.1025 = 0.1975 > 0.05; filtered = 0.65 + (1.1025+0.03875)*0.5
    # = 1.220625; trend = 0.118125*0.5 + 0.03875*0.5 = 0.0784375; predicted = 1.25984375
    # |1.25984375 - 1.30| = 0.04015625 > 0.04: predicted = p*(0.04/l) + raw*(1 - 0.04/l),
    # which is the raw position minus 0.04 along the deviation: 1.26
    p = 1.220625 + 0.0784375 * 0.5
    l = 1.30 - p
    assert l > 0.04
    assert out[3][0] == pytest.approx(p * (0.04 / l) + 1.30 * (1 - 0.04 / l))
    assert out[3][0] == pytest.approx(1.26)
    assert out[3][1:] == pytest.approx([1.0, 2.0])


def test_jitter_radius_pulls_small_moves():
    f = JointFilter(SmoothParameters(0.5, 0.5, 0.5, 0.05, 0.04))
    out = _run(f, [1.00, 1.00, 1.02], [T, T, T])
    # frame 2: filtered_prev 1.00, trend 0; diff 0.02 < 0.05: raw' = 1.02*0.4 + 1.00*0.6 = 1.008
    # filtered = 1.008*0.5 + 1.00*0.5 = 1.004; trend = 0.004*0.5 = 0.002; predicted 1.005
    assert out[2][0] == pytest.approx(1.005)


def test_inferred_doubles_both_radii():
    t = JointFilter(SmoothParameters(0.5, 0.5, 0.5, 0.05, 0.04))
    i = JointFilter(SmoothParameters(0.5, 0.5, 0.5, 0.05, 0.04))
    xs = [1.00, 1.00, 1.08]
    a = _run(t, xs, [T, T, T])[2][0]
    b = _run(i, xs, [I, I, I])[2][0]
    # tracked: 0.08 > 0.05: filtered = 1.04, trend 0.02, predicted 1.05, |dev| = 0.03 kept
    assert a == pytest.approx(1.05)
    # inferred: jitter 0.1: raw' = 1.08*0.8 + 1.0*0.2 = 1.064; filtered 1.032; trend 0.016;
    # predicted 1.04; deviation 0.04 <= 0.08 kept
    assert b == pytest.approx(1.04)


def test_not_tracked_resets_history():
    f = JointFilter(SmoothParameters(0.5, 0.5, 0.5, 0.05, 0.04))
    out = _run(f, [1.0, 1.2, 0.0, 2.0, 2.1], [T, T, N, T, T])
    assert out[3][0] == pytest.approx(2.0)              # starts again: raw passes
    # and the second frame after the reset averages with 2.0, not with the old history
    assert out[4][0] == pytest.approx(2.05 + 0.025 * 0.5)


def test_all_joints_at_once_independent():
    rng = np.random.default_rng(0)
    f = JointFilter()
    g = [JointFilter() for _ in range(3)]
    for k in range(6):
        pos = rng.normal(size=(20, 3)) + 2
        st = rng.choice([1, 2], size=20).astype(np.uint8)
        whole = f.update(pos, st)
        # joint 5 alone through its own filter gives the same
        single = g[0].update(np.repeat(pos[5:6], 20, axis=0), np.full(20, st[5], np.uint8))
        assert whole[5] == pytest.approx(single[0])
    assert math.isfinite(whole.sum())

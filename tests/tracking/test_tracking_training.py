"""Learning the proposals' offsets: push-ins and blend shares against a hand calculation."""

import numpy as np

from kiosk_mocap.skeleton import JOINT_COUNT
from kiosk_mocap.tracking.proposals import BOUNDARY
from kiosk_mocap.tracking.training import learn_offsets


def test_push_ins_and_blend_shares_by_hand():
    """Modes a known depth in front of the truth give that push; a boundary joint whose
    truth lies a quarter of the way between its parts' modes (their line 4 cm in front of
    it) gets share 0.25 and push 0.04 when its pooled mode is off to the side."""
    rng = np.random.default_rng(3)
    frames = 9
    truth = rng.uniform([-0.5, -0.5, 2.0], [0.5, 0.5, 3.0], (frames, JOINT_COUNT, 3))
    depth_in_front = 0.05 + 0.01 * np.arange(JOINT_COUNT)
    modes = truth - np.stack([np.zeros(JOINT_COUNT), np.zeros(JOINT_COUNT),
                              depth_in_front], axis=1)
    modes[4, 0] = np.nan                                   # a frame without HipCenter's parts
    sideways = np.where(np.arange(frames) % 2, 0.08, -0.08)
    ends = np.zeros((frames, len(BOUNDARY), 2, 3))
    for b, j in enumerate(BOUNDARY):
        modes[:, j, 0] += sideways
        ends[:, b, 0] = truth[:, j] + [-0.05, -0.05, -0.04]
        ends[:, b, 1] = truth[:, j] + [0.15, 0.15, -0.04]
    blend, push = learn_offsets(truth, modes, ends)
    boundary = np.isin(np.arange(JOINT_COUNT), list(BOUNDARY))
    np.testing.assert_allclose(blend[boundary], 0.25)
    assert np.isnan(blend[~boundary]).all()
    np.testing.assert_allclose(push[boundary], 0.04)
    np.testing.assert_allclose(push[~boundary], depth_in_front[~boundary])

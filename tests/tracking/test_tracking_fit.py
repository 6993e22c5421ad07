"""The skeleton fit: states, bone lengths, the previous frame as prior, left/right."""

import numpy as np
import pytest

from kiosk_mocap.body.camera import kinect_intrinsics
from kiosk_mocap.body.motion import Motion
from kiosk_mocap.skeleton import JOINT_INDEX, MIRROR, PARENTS, TrackingState
from kiosk_mocap.tracking.fit import DERIVED, HIP_DROP, HIP_SPREAD, SkeletonFit
from realdata import DATA, full_set

T, I, N = TrackingState.TRACKED, TrackingState.INFERRED, TrackingState.NOT_TRACKED
SEEN = np.arange(20)                             # joints that may be reported Tracked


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


def _fit_after(walk, frames, up=(0.0, 1.0, 0.0)):
    """A fit that has seen the first frames of the walk, whole, above a floor of normal up."""
    fit = _fit()
    for k in range(frames):
        fit.update(walk[k], np.full(20, 0.01), up=np.array(up))
    return fit


def _bones(p):
    return np.linalg.norm(p[1:] - p[PARENTS[1:]], axis=1)


def test_confident_proposals_are_tracked_and_kept(walk):
    fit = _fit()
    placed = np.setdiff1d(np.arange(20), DERIVED)
    for k in range(15):
        pos, st = fit.update(walk[k], np.full(20, 0.01))
        # reported Tracked once two frames before predict the place
        assert (st == (T if k >= 2 else I)).all()
        np.testing.assert_allclose(pos[placed], walk[k][placed])
        # the hips go where they lie in the pelvis (HIP_DROP, HIP_SPREAD), a few cm off
        # this performer's, whose hips are wider than the training motions' and lie 5 cm
        # in front of HipCenter (the placement keeps HipCenter's depth across the trunk)
        assert np.linalg.norm(pos[DERIVED] - walk[k][DERIVED], axis=1).max() < 0.07
    # one length per bone and its mirror, the median of both sides' measurements; the
    # walk's own bones (not those from the hips, which are placed)
    own = [j for j in range(1, 20) if j not in DERIVED and PARENTS[j] not in DERIVED]
    bones = np.array([_bones(walk[k]) for k in range(15)])
    both = [np.median(np.concatenate([bones[:, j - 1], bones[:, MIRROR[j] - 1]])) for j in own]
    np.testing.assert_array_equal(fit.lengths, fit.lengths[MIRROR])
    np.testing.assert_allclose(fit.lengths[own], both, rtol=0.02)
    learned = fit.lengths.copy()
    for k in range(15, 40):                    # afterwards they follow slowly
        fit.update(walk[k], np.full(20, 0.01))
    np.testing.assert_allclose(fit.lengths[1:], learned[1:], rtol=0.04)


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
    length = fit.lengths[h]
    pos, st = fit.update(prop, conf)
    assert st[h] == I and (st[SEEN[SEEN != h]] == T).all()
    # the previous offset to the wrist, at the learned length
    off = walk[9][h] - walk[9][w]
    expect = walk[10][w] + off / np.linalg.norm(off) * length
    np.testing.assert_allclose(pos[h], expect, atol=1e-9)
    assert np.linalg.norm(pos[h] - walk[10][h]) < 0.1


def test_a_joint_unseen_for_long_stays_where_it_was_from_its_parent(walk):
    """A hand none of whose pixels are seen (behind the body) for longer than the previous
    frame's prior lasts is still given, Inferred, at its last offset from the wrist; a joint
    never seen is not."""
    fit = _fit()
    for k in range(10):
        fit.update(walk[k], np.full(20, 0.01))
    h, w = JOINT_INDEX["HandLeft"], JOINT_INDEX["WristLeft"]
    last = walk[9][h] - walk[9][w]
    conf = np.full(20, 0.01)
    conf[h] = 0.0
    for k in range(10, 10 + 3 * fit.config.max_stale):
        prop = walk[k].copy()
        prop[h] = np.nan
        pos, st = fit.update(prop, conf)
        assert st[h] == I
    # (the learned length it was stretched to follows the right hand's measurements)
    np.testing.assert_allclose(pos[h], walk[k][w] + last, atol=1e-3)
    # the guess is no prior: seen again, the hand goes where its parts are
    pos, st = fit.update(walk[k + 1], np.full(20, 0.01))
    np.testing.assert_allclose(pos[h], walk[k + 1][h])
    fresh = _fit()
    prop = walk[0].copy()
    prop[h] = np.nan
    pos, st = fresh.update(prop, conf)
    assert st[h] == N and np.isnan(pos[h]).all()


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


def test_the_pelvis_is_placed_below_the_spine(walk):
    """An arm across the pelvis pulls the HipCenter proposal down; once the bone is learned
    HipCenter goes at its length below Spine, on the line from ShoulderCenter, and the hips
    at HIP_DROP of the trunk below it along that line and HIP_SPREAD of it either side
    across it, along the shoulders' line (not where their own proposals were)."""
    hc, sp, sc = (JOINT_INDEX[n] for n in ("HipCenter", "Spine", "ShoulderCenter"))
    fit = _fit()
    for k in range(20):
        fit.update(walk[k], np.full(20, 0.01))
    lower, upper = fit.lengths[sp], fit.lengths[sc]
    prop = walk[20].copy()
    prop[hc] += [0.0, -0.12, 0.0]
    prop[DERIVED] += [0.0, 0.06, 0.0]
    pos, _ = fit.update(prop, np.full(20, 0.01))
    up = (walk[20][sc] - walk[20][sp]) / np.linalg.norm(walk[20][sc] - walk[20][sp])
    np.testing.assert_allclose(pos[hc], walk[20][sp] - lower * up, atol=1e-9)
    assert np.linalg.norm(pos[hc] - walk[20][hc]) < 0.03
    shoulders = walk[20][JOINT_INDEX["ShoulderLeft"]] - walk[20][JOINT_INDEX["ShoulderRight"]]
    side = shoulders - (shoulders @ up) * up
    side /= np.linalg.norm(side)
    for h, sign in zip(DERIVED, (1.0, -1.0)):
        np.testing.assert_allclose(pos[h] - pos[hc], (lower + upper) * (
            -HIP_DROP * up + sign * HIP_SPREAD * side), atol=1e-9)
        assert np.linalg.norm(pos[h] - walk[20][h]) < 0.07
    # with Spine not where it was (not a good proposal) the pelvis keeps its own proposals
    prop = walk[21].copy()
    prop[hc] += [0.0, -0.12, 0.0]
    prop[sp] += [0.0, 0.5, 0.0]
    pos, _ = fit.update(prop, np.full(20, 0.01))
    np.testing.assert_allclose(pos[hc], prop[hc])


@pytest.mark.parametrize("top_cut_m", [0.12, 0.3])
def test_a_head_or_torso_cut_off_at_the_top_keeps_its_height(walk, top_cut_m):
    """Where the view cuts the head (0.12 m of the top row) or the torso (0.3 m) off, the
    forest puts the torso joints low; they are raised to 3 cm below their median height in
    the last whole frames, along the floor's normal, and only there: not where the top row
    crosses a raised hand (0.05 m), nor for a person 0.5 m lower (crouching)."""
    sp, sc = JOINT_INDEX["Spine"], JOINT_INDEX["ShoulderCenter"]
    up = np.array([0.0, 1.0, 0.0])
    prop = walk[40].copy()
    prop[[sp, sc]] += [0.0, -0.12, 0.0]
    pos, _ = _fit_after(walk, 40).update(prop, np.full(20, 0.01), up=up, top_cut_m=top_cut_m)
    hand, _ = _fit_after(walk, 40).update(prop, np.full(20, 0.01), up=up, top_cut_m=0.05)
    for j in (sp, sc):
        lowest = np.median(walk[10:40, j, 1]) - 0.03          # the last 30 whole frames
        assert prop[j, 1] < lowest
        np.testing.assert_allclose(pos[j], [prop[j, 0], lowest, prop[j, 2]], atol=1e-9)
        np.testing.assert_allclose(hand[j], prop[j])
    crouch = walk[40] - [0.0, 0.5, 0.0]
    pos, _ = _fit_after(walk, 40).update(crouch, np.full(20, 0.01), up=up, top_cut_m=top_cut_m)
    whole, _ = _fit_after(walk, 40).update(crouch, np.full(20, 0.01), up=up)
    np.testing.assert_allclose(pos, whole)


@pytest.mark.parametrize("top_cut_m, upright", [(0.3, True), (0.12, False)])
def test_a_torso_cut_off_at_the_top_is_taken_as_upright(walk, top_cut_m, upright):
    """Where the view cuts the torso off, HipCenter goes below Spine along the floor's
    normal, not along the line from ShoulderCenter (which may be above the view); where it
    cuts only the head off, that line is still the trunk."""
    hc, sp, sc = (JOINT_INDEX[n] for n in ("HipCenter", "Spine", "ShoulderCenter"))
    up = np.array([0.0, 0.96, 0.28])                 # a sensor tilted 16 degrees
    fit = _fit_after(walk, 40, up)
    pos, _ = fit.update(walk[40], np.full(20, 0.01), up=up, top_cut_m=top_cut_m)
    np.testing.assert_allclose(pos[sp], walk[40][sp])           # high enough already
    trunk = walk[40][sc] - walk[40][sp]
    trunk = up if upright else trunk / np.linalg.norm(trunk)
    np.testing.assert_allclose(pos[hc], walk[40][sp] - fit.lengths[sp] * trunk, atol=1e-9)


def test_hip_drop_and_spread_are_the_training_motions_own():
    """HIP_DROP and HIP_SPREAD against the training motions' true joints: the hips' depth
    below HipCenter along the line from ShoulderCenter through Spine, and how far each lies
    from it across the trunk along the shoulders' line, per length of those two bones,
    medians over the frames with the trunk within 20 degrees of upright."""
    drops, spreads = [], []
    for path in sorted(full_set("cmu").glob("cmu_01_*.bvh")):
        p = Motion.load(path).positions
        hc, sp, sc = (p[:, JOINT_INDEX[n]] for n in ("HipCenter", "Spine", "ShoulderCenter"))
        up = (sc - sp) / np.linalg.norm(sc - sp, axis=1, keepdims=True)
        trunk = np.linalg.norm(sp - hc, axis=1) + np.linalg.norm(sc - sp, axis=1)
        upright = np.degrees(np.arccos((sc - hc)[:, 1] / np.linalg.norm(sc - hc, axis=1))) < 20
        side = p[:, JOINT_INDEX["ShoulderLeft"]] - p[:, JOINT_INDEX["ShoulderRight"]]
        side -= np.einsum("fi,fi->f", side, up)[:, None] * up
        side /= np.linalg.norm(side, axis=1, keepdims=True)
        for h, sign in zip(DERIVED, (1.0, -1.0)):
            d = p[:, h] - hc
            drops.append((-np.einsum("fi,fi->f", d, up) / trunk)[upright])
            spreads.append((sign * np.einsum("fi,fi->f", d, side) / trunk)[upright])
    assert abs(np.median(np.concatenate(drops)) - HIP_DROP) < 0.01
    assert abs(np.median(np.concatenate(spreads)) - HIP_SPREAD) < 0.01


def _candidates(j, modes, shares):
    """Second choices for joint j only: (20, 4, 3) modes and (20, 4) shares, nan elsewhere."""
    cand = np.full((20, 4, 3), np.nan)
    share = np.full((20, 4), np.nan)
    cand[j, :len(modes)] = modes
    share[j, :len(shares)] = shares
    return cand, share


def _wrong_elbow(walk):
    """A fit that has learned the walk's first 20 frames, and frame 20 with a confident
    elbow 0.6 m above the true one."""
    fit = _fit()
    for k in range(20):
        fit.update(walk[k], np.full(20, 0.01))
    prop = walk[20].copy()
    e = JOINT_INDEX["ElbowRight"]
    prop[e] = prop[e] + [0.0, 0.6, 0.0]
    return fit, prop, e


def test_another_mode_that_fits_is_taken(walk):
    fit, prop, e = _wrong_elbow(walk)
    right = walk[20][e] + [0.01, -0.01, 0.0]
    elsewhere = walk[20][e] + [0.0, 0.0, 0.5]          # the right bone length, far from the last
    cand, share = _candidates(e, [prop[e], elsewhere, right], [1.0, 0.8, 0.3])
    pos, st = fit.update(prop, np.full(20, 0.01), cand, share)
    assert st[e] == I
    np.testing.assert_array_equal(pos[e], right)


@pytest.mark.parametrize("case", ["too weak", "too far from the last frame",
                                  "bone too long"])
def test_a_mode_that_does_not_fit_is_not_taken(walk, case):
    fit, prop, e = _wrong_elbow(walk)
    mode, share = walk[20][e], 0.3
    if case == "too weak":
        share = 0.05
    elif case == "too far from the last frame":
        # the arm pointing the other way from the shoulder: the learned length, 0.5 m away
        mode = 2 * walk[20][PARENTS[e]] - walk[20][e]
        assert np.linalg.norm(mode - walk[19][e]) > 0.4
    else:
        mode = walk[20][PARENTS[e]] + (walk[20][e] - walk[20][PARENTS[e]]) * 1.8
    if case != "bone too long":
        assert np.linalg.norm(mode - walk[20][PARENTS[e]]) < 1.35 * fit.lengths[e] + 0.06
    cand, share = _candidates(e, [prop[e], mode], [1.0, share])
    length = fit.lengths[e]
    pos, st = fit.update(prop, np.full(20, 0.01), cand, share)
    # the prior instead: the previous frame's offset to the shoulder
    off = walk[19][e] - walk[19][PARENTS[e]]
    expect = walk[20][PARENTS[e]] + off / np.linalg.norm(off) * length
    assert st[e] == I
    np.testing.assert_allclose(pos[e], expect, atol=1e-9)


def test_a_limb_may_take_the_other_sides_mode(walk):
    # resolve_sides may hand a limb the other side's parts: the left elbow's own modes are
    # all wrong, its mirror's parts have a mode where it is
    fit = _fit()
    for k in range(20):
        fit.update(walk[k], np.full(20, 0.01))
    e = JOINT_INDEX["ElbowLeft"]
    prop = walk[20].copy()
    prop[e] = prop[e] + [0.0, 0.6, 0.0]
    cand = np.full((20, 4, 3), np.nan)
    share = np.full((20, 4), np.nan)
    cand[e, 0], share[e, 0] = prop[e], 1.0
    cand[MIRROR[e], :2] = walk[20][MIRROR[e]], walk[20][e]
    share[MIRROR[e], :2] = 1.0, 0.4
    pos, st = fit.update(prop, np.full(20, 0.01), cand, share)
    np.testing.assert_array_equal(pos[e], walk[20][e])
    assert st[MIRROR[e]] == T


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


def test_reported_tracked_needs_support_and_a_predictable_place(walk):
    fit = _fit()
    for k in range(16):
        fit.update(walk[k], np.full(20, 0.01))
    hd, k_, hc = JOINT_INDEX["Head"], JOINT_INDEX["KneeRight"], JOINT_INDEX["HipCenter"]
    prop = walk[16].copy()
    prop[hd] += [0.11, 0.0, 0.0]      # 11 cm off where it was heading: the neck still fits
    conf = np.full(20, 0.01)
    conf[k_] = 0.0015                 # thin support: enough for the fit, not to report
    conf[hc] = 0.0015                 # ... but HipCenter goes with a sure Spine and chest
    pos, st = fit.update(prop, conf)
    assert st[hd] == I and st[k_] == I and st[hc] == T
    np.testing.assert_allclose(pos[[hd, k_]], prop[[hd, k_]])   # the same positions
    others = np.setdiff1d(SEEN, [hd, k_])
    assert (st[others] == T).all()
    # the fit itself still counted them seen: the next good frame reports the knee again
    pos, st = fit.update(walk[17], np.full(20, 0.01))
    assert st[k_] == T
    # HipCenter with thin support and the chest unsure is reported Inferred, and the hips,
    # placed from it, with it
    conf = np.full(20, 0.01)
    conf[[hc, JOINT_INDEX["ShoulderCenter"]]] = 0.0015
    pos, st = fit.update(walk[18], conf)
    assert st[hc] == I and (st[DERIVED] == I).all() and st[JOINT_INDEX["Spine"]] == T



def test_a_fit_given_the_frames_skipped_predicts_as_far_ahead(walk):
    """A busy service tracks every frame it can: the periods between its frames come 1, 3, 2...
    A person walking sideways at 2 m/s moves 6.7 cm a period: told the periods, the fit's
    prediction lands where they are (all Tracked); taken as consecutive, a frame three periods
    on is 13 cm past where the last step points, beyond the 10 cm window (reported Inferred)."""
    gaps = [1, 1, 1, 3, 1, 2, 3, 1, 1, 3]
    at = np.cumsum([0] + gaps)
    # one pose, sliding from 0.8 m left of the view's centre to 0.6 m right of it
    x = -0.8 + 2.0 / 30 * at
    moving = walk[:1] + np.stack([x, 0 * x, 0 * x], axis=1)[:, None, :]
    told, untold = _fit(), _fit()
    for k, x in enumerate(moving):
        frames = float(gaps[k - 1]) if k else 1.0
        _, st_told = told.update(x, np.full(20, 0.01), frames=frames)
        _, st_untold = untold.update(x, np.full(20, 0.01))
        if k >= 2:
            assert (st_told[SEEN] == T).all(), k
        if k >= 2 and frames == 3 and gaps[k - 2] == 1:
            assert (st_untold[SEEN] == I).all(), k
    # and the window grows with the periods: 11 cm off the prediction after three periods is
    # Tracked, as 3 cm after one would be; after one period it is not (the test above)
    hd = JOINT_INDEX["Head"]
    last = moving[-1] + np.array([3 * 2.0 / 30, 0.0, 0.0])
    prop = last.copy()
    prop[hd] += [0.0, 0.11, 0.0]
    _, st = told.update(prop, np.full(20, 0.01), frames=3.0)
    assert st[hd] == T and (st[SEEN] == T).all()

def _pairs():
    from kiosk_mocap.tracking.proposals import PAIR_RIGHT, PAIRS
    return PAIRS, PAIR_RIGHT


def test_sides_are_put_right_by_where_the_limbs_lie(walk):
    from kiosk_mocap.tracking.sides import resolve_sides
    pairs, right = _pairs()
    truth = walk[30]
    left_dir = np.array([-1.0, 0.0, 0.0])        # facing the sensor: their left is at -X
    prop = truth.copy()
    prop[pairs], prop[right] = truth[right], truth[pairs]       # every limb swapped
    conf = np.linspace(0.01, 0.02, 20)
    none = np.full((len(pairs), 2, 3), np.nan)
    half = np.full((len(pairs), 2), 0.5)
    pos, c = resolve_sides(prop, conf, none, np.zeros((len(pairs), 2)), half, left_dir,
                           pairs, right)
    d = truth[pairs] - truth[right]
    across = d @ left_dir
    legs = np.isin(pairs, [JOINT_INDEX[n] for n in ("KneeLeft", "AnkleLeft", "FootLeft")])
    # the margin: 5 cm, for the legs 0.4 x their separation in y and z (off the x axis) more
    margin = 0.05 + np.where(legs, 0.4 * np.hypot(d[:, 1], d[:, 2]), 0.0)
    clear = across > margin + 1e-9               # apart across the body by more than the margin
    clear &= np.linalg.norm(truth[pairs] - truth[right], axis=1) > 0.12
    assert clear.sum() >= 3
    np.testing.assert_allclose(pos[pairs[clear]], truth[pairs[clear]])
    np.testing.assert_allclose(pos[right[clear]], truth[right[clear]])
    np.testing.assert_allclose(c[pairs[clear]], conf[right[clear]])   # the support goes along
    np.testing.assert_allclose(pos[pairs[~clear]], prop[pairs[~clear]])   # within it: kept
    # no side axis: nothing changes
    pos2, _ = resolve_sides(prop, conf, none, np.zeros((len(pairs), 2)), half,
                            np.full(3, np.nan), pairs, right)
    np.testing.assert_array_equal(pos2, prop)


@pytest.mark.parametrize("inverted_m, swapped", [(0.10, False), (0.20, False), (0.25, True)])
def test_feet_a_stride_apart_need_more_to_change_sides(inverted_m, swapped):
    """The left foot 40 cm nearer the sensor than the right and `inverted_m` to its right:
    swapped only beyond 0.05 + 0.4 x 0.4 = 0.21 m (the side axis may be 22 degrees off)."""
    from kiosk_mocap.tracking.sides import resolve_sides
    pairs, right = _pairs()
    left_dir = np.array([-1.0, 0.0, 0.0])
    prop = np.zeros((20, 3))
    prop[:, 2] = 2.5
    fl, fr = JOINT_INDEX["FootLeft"], JOINT_INDEX["FootRight"]
    prop[fl] = [inverted_m, -0.9, 2.3]           # their left is -x: this foot lies to the right
    prop[fr] = [0.0, -0.9, 2.7]
    conf = np.full(20, 0.01)
    none = np.full((len(pairs), 2, 3), np.nan)
    pos, _ = resolve_sides(prop, conf, none, np.zeros((len(pairs), 2)),
                           np.full((len(pairs), 2), 0.5), left_dir, pairs, right)
    want = (prop[fr], prop[fl]) if swapped else (prop[fl], prop[fr])
    np.testing.assert_array_equal(pos[fl], want[0])
    np.testing.assert_array_equal(pos[fr], want[1])
    # an arm pair the same way round is swapped at once (5 cm margin)
    hl, hr = JOINT_INDEX["HandLeft"], JOINT_INDEX["HandRight"]
    prop[hl], prop[hr] = [inverted_m, 0.0, 2.3], [0.0, 0.0, 2.7]
    pos, _ = resolve_sides(prop, conf, none, np.zeros((len(pairs), 2)),
                           np.full((len(pairs), 2), 0.5), left_dir, pairs, right)
    np.testing.assert_array_equal(pos[hl], prop[hr])


def test_both_sides_on_one_limb_take_the_side_blind_modes(walk):
    from kiosk_mocap.tracking.sides import resolve_sides
    pairs, right = _pairs()
    truth = walk[30]
    k = list(pairs).index(JOINT_INDEX["ShoulderLeft"])
    l, r = pairs[k], right[k]
    prop = truth.copy()
    prop[l] = prop[r] = truth[r]                 # both shoulders' labels on the right one
    modes = np.full((len(pairs), 2, 3), np.nan)
    modes[k] = [truth[r], truth[l]]              # the pooled modes found both shoulders
    pconf = np.zeros((len(pairs), 2))
    pconf[k] = [0.004, 0.003]
    share = np.full((len(pairs), 2), 0.5)
    pos, c = resolve_sides(prop, np.full(20, 0.01), modes, pconf, share,
                           np.array([-1.0, 0.0, 0.0]), pairs, right)
    np.testing.assert_allclose(pos[[l, r]], truth[[l, r]])
    np.testing.assert_allclose(c[[l, r]], [0.003, 0.004])


def test_hips_on_the_wrong_sides_are_placed_in_the_pelvis(walk):
    """The forest's left and right of the pelvis swapped (as on real depth, about half the
    time): the hips still go to their own sides of HipCenter, along the shoulders' line."""
    fit = _fit_after(walk, 20)
    prop = walk[20].copy()
    prop[DERIVED] = prop[DERIVED[::-1]]
    pos, st = fit.update(prop, np.full(20, 0.01))
    for h in DERIVED:
        assert np.linalg.norm(pos[h] - walk[20][h]) < 0.07
    assert (st[DERIVED] == T).all()


def test_a_knee_on_the_thigh_neither_teaches_its_length_nor_stays_there(walk):
    """A right knee the forest places on the middle of the thigh in every frame: its thigh
    and shin, out of a body's proportion, are not learned from, and the one length of both
    thighs is the left one's; then a mode of its parts that fits that length is taken."""
    kr, hr = JOINT_INDEX["KneeRight"], JOINT_INDEX["HipRight"]
    kl = JOINT_INDEX["KneeLeft"]
    fit = _fit()
    for k in range(20):
        prop = walk[k].copy()
        prop[kr] = 0.5 * (walk[k][hr] + walk[k][kr])
        fit.update(prop, np.full(20, 0.01))
    assert fit.lengths[kr] == fit.lengths[kl]
    thigh = np.median(np.linalg.norm(walk[:20, kl] - walk[:20, JOINT_INDEX["HipLeft"]], axis=1))
    assert abs(fit.lengths[kr] - thigh) < 0.05
    prop = walk[20].copy()
    prop[kr] = 0.5 * (walk[20][hr] + walk[20][kr])
    cand, share = _candidates(kr, [prop[kr], walk[20][kr] + 0.01], [1.0, 0.3])
    pos, st = fit.update(prop, np.full(20, 0.01), cand, share)
    np.testing.assert_allclose(pos[kr], walk[20][kr] + 0.01)
    assert st[kr] == I

"""Left and right of the limbs put right by where they lie across the torso, before the fit
(`fit.SkeletonFit`): the forest's commonest mistake is a limb given the other side's labels."""

from __future__ import annotations

import numpy as np

from ..skeleton import JOINT_NAMES

# The torso's side axis is off by up to about 22 degrees (at a 45-degree heading it turns about
# half as much as the body), so two feet a stride apart, one in front of the other, can seem
# to have changed sides across it: a leg pair must lie this much further across per metre of
# their separation off the axis (tan 22 degrees) before it is swapped.
LEG_SWAP_SLOPE = 0.4
_LEGS = np.array([JOINT_NAMES.index(n) for n in ("KneeLeft", "AnkleLeft", "FootLeft",
                                                  "KneeRight", "AnkleRight", "FootRight")])


def resolve_sides(positions: np.ndarray, confidence: np.ndarray, pair_modes: np.ndarray,
                  pair_conf: np.ndarray, pair_left: np.ndarray, side: np.ndarray,
                  pairs: np.ndarray, pairs_right: np.ndarray, margin_m: float = 0.05,
                  same_spot_m: float = 0.12, leg_slope: float = LEG_SWAP_SLOPE
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Left and right of the limb pairs put right by where they lie across the torso.

    The forest's commonest mistake is a limb given the other side's labels: both sides'
    proposals then land on one limb, or swap places. `side` (unit, towards the performer's
    left; from the torso's shape, not from the labels) says which of two places is the left
    one. For each pair (left joint `pairs[p]`, right joint `pairs_right[p]`):
    - both proposals found and apart: swapped when the left one lies more than `margin_m`
      to the right of the right one (within the margin, e.g. a leg in front of the other
      seen from the side, the forest's sides are kept), for the legs `leg_slope` times
      their separation off the side axis more (`LEG_SWAP_SLOPE`);
    - otherwise (both on one spot, or one missing) the two side-blind modes of the pair
      (`pair_modes`) are given out the same way, and where they lie too close across the
      torso to tell, by the forest's own left share around each.
    Returns new (positions, confidence); unchanged where `side` is unknown."""
    pos = np.array(positions, dtype=np.float64)
    conf = np.array(confidence, dtype=np.float64)
    if side is None or not np.isfinite(side).all() or pair_modes is None:
        return pos, conf
    lp, rp = pos[pairs], pos[pairs_right]
    ok = np.isfinite(lp).all(1) & np.isfinite(rp).all(1)
    apart = ok & (np.linalg.norm(lp - rp, axis=1) > same_spot_m)
    across = (lp - rp) @ side
    off_axis = np.linalg.norm((lp - rp) - across[:, None] * side, axis=1)
    margin = margin_m + np.where(np.isin(pairs, _LEGS), leg_slope * off_axis, 0.0)
    swap = apart & (across < -margin)
    a, b = pair_modes[:, 0], pair_modes[:, 1]
    two = np.isfinite(a).all(1) & np.isfinite(b).all(1) & ~apart
    ab = (a - b) @ side
    a_left = np.where(np.abs(ab) > margin_m, ab > 0, pair_left[:, 0] >= pair_left[:, 1])
    new_l = np.where(swap[:, None], rp, lp)
    new_r = np.where(swap[:, None], lp, rp)
    cl, cr = conf[pairs], conf[pairs_right]
    new_cl = np.where(swap, cr, cl)
    new_cr = np.where(swap, cl, cr)
    new_l = np.where(two[:, None], np.where(a_left[:, None], a, b), new_l)
    new_r = np.where(two[:, None], np.where(a_left[:, None], b, a), new_r)
    new_cl = np.where(two, np.where(a_left, pair_conf[:, 0], pair_conf[:, 1]), new_cl)
    new_cr = np.where(two, np.where(a_left, pair_conf[:, 1], pair_conf[:, 0]), new_cr)
    pos[pairs], pos[pairs_right] = new_l, new_r
    conf[pairs], conf[pairs_right] = new_cl, new_cr
    return pos, conf

"""The last frames' skeleton as a prior on the limb pixels' parts.

The forest labels every pixel on its own, and what it confuses most is which limb a pixel is
on: the left shin or the right, the hand or the forearm next to it. The skeleton fitted a
frame ago (33 ms at 30 Hz) knows where each limb was, and the one before it which way it was
going: the prior is the last skeleton moved on by half its last step (`predict`). Every limb
part lies along a bone (`LIMB_PARTS`, `BONE_START`, `BONE_END`: an upper arm between
shoulder and elbow; a joint's own part, the elbow, at the joint), so each of a pixel's
limb-part probabilities is multiplied by exp(-d^2 / 2 sigma^2) + floor, d the pixel's
distance from that part's bone in the prior skeleton, and the pixel's limb parts are scaled
back to their total: how much of a pixel is limb at all stays the forest's, only which limb
part is shared out anew. Torso and head parts are left alone. The floor keeps the forest
able to overrule the prior where the skeleton has moved on or was wrong: a part the forest
is more than (1 + floor) / floor = 21 times surer of wins even against a bone right on the
pixel.

On the development sets (docs/tracking.md) sigma 0.1 m and floor 0.05 were best of
0.07-0.2 m and 0.01-0.3 on both the held-out cmu_01 walks and the MSRC-12 takes; half a
step ahead gained on both, at their own speed and played three times as fast; a whole step
lost on MSRC-12 (it follows the fit's jitter).
"""

from __future__ import annotations

import numpy as np

from ..body.parts import PART
from ..skeleton import JOINT_INDEX

SIGMA_M = 0.1
FLOOR = 0.05
LEAD = 0.5

# part name (with {side}) -> the bone it lies along, by joint names (with {Side})
_BONES = {
    "shoulder_{side}": ("Shoulder{Side}", "Shoulder{Side}"),
    "arm_{side}_upper": ("Shoulder{Side}", "Elbow{Side}"),
    "elbow_{side}": ("Elbow{Side}", "Elbow{Side}"),
    "arm_{side}_lower": ("Elbow{Side}", "Wrist{Side}"),
    "wrist_{side}": ("Wrist{Side}", "Wrist{Side}"),
    "hand_{side}": ("Wrist{Side}", "Hand{Side}"),
    "leg_{side}_upper": ("Hip{Side}", "Knee{Side}"),
    "knee_{side}": ("Knee{Side}", "Knee{Side}"),
    "leg_{side}_lower": ("Knee{Side}", "Ankle{Side}"),
    "ankle_{side}": ("Ankle{Side}", "Ankle{Side}"),
    "foot_{side}": ("Ankle{Side}", "Foot{Side}"),
}
_ROWS = [(PART[p.format(side=s)], JOINT_INDEX[a.format(Side=s.title())],
          JOINT_INDEX[b.format(Side=s.title())])
         for s in ("left", "right") for p, (a, b) in _BONES.items()]
# (22,) each limb part's label and the joints at the two ends of its bone
LIMB_PARTS, BONE_START, BONE_END = (np.array(c, dtype=np.int64) for c in zip(*_ROWS))


def predict(previous: np.ndarray | None, earlier: np.ndarray | None, lead: float = LEAD
            ) -> np.ndarray | None:
    """The skeleton (20, 3) expected now from the last two: previous + lead * (previous -
    earlier) where both frames have the joint, previous elsewhere (nan where it has none)."""
    if previous is None or earlier is None:
        return previous
    step = previous - earlier
    return np.where(np.isfinite(step), previous + lead * step, previous)


def squared_bone_distances(points: np.ndarray, start: np.ndarray, end: np.ndarray
                           ) -> np.ndarray:
    """(N, B) float32: the squared distance of each point (N, 3) from each segment start
    (B, 3) -> end: |p - a|^2 - t (2 (p - a).ab - t |ab|^2), t the projection clipped to the
    segment, from two (N, 3) x (3, B) products. In float32 about the segments' centre (half
    the memory traffic, twice as fast; errors of a few micrometres)."""
    p, a, axis = _about_centre(points, start, end)
    length2 = np.maximum(np.einsum("bk,bk->b", axis, axis), np.float32(1e-12))
    along = p @ axis.T - np.einsum("bk,bk->b", a, axis)                  # (p - a).ab
    to_start = (np.einsum("nk,nk->n", p, p)[:, None] - 2.0 * (p @ a.T)
                + np.einsum("bk,bk->b", a, a))                            # |p - a|^2
    t = np.clip(along / length2, 0.0, 1.0)
    return np.maximum(to_start - t * (2.0 * along - t * length2), 0.0)


def _about_centre(points: np.ndarray, start: np.ndarray, end: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The points and the segments' starts about the segments' centre, and the segments
    start -> end, float32."""
    centre = start.mean(axis=0)
    return ((points - centre).astype(np.float32), (start - centre).astype(np.float32),
            (end - start).astype(np.float32))


def skeleton_prior(points: np.ndarray, probs: np.ndarray, skeleton: np.ndarray | None,
                   sigma_m: float = SIGMA_M, floor: float = FLOOR, reference: bool = False
                   ) -> np.ndarray:
    """probs (N, classes) with each pixel's limb parts re-weighted by the skeleton (20, 3)
    (nan joints: their parts keep the forest's share); points (N, 3) in the same camera
    space. Returns a new array; without a skeleton, probs itself. Compiled
    (`fused.bone_exponents`, `fused.reweigh_limbs`: the same numbers) unless `reference`
    or probabilities other than float32."""
    if skeleton is None:
        return probs
    seen = np.isfinite(skeleton[BONE_START]).all(axis=1) & \
        np.isfinite(skeleton[BONE_END]).all(axis=1)
    if not seen.any():
        return probs
    parts = LIMB_PARTS[seen]
    start, end = skeleton[BONE_START[seen]], skeleton[BONE_END[seen]]
    from .fused import PAIRWISE_MOST, bone_exponents, reweigh_limbs
    if not reference and probs.dtype == np.float32 and len(parts) <= PAIRWISE_MOST:
        p, a, axis = _about_centre(points, start, end)
        # the matrix products and the exp as numpy computes them, the rest in two passes
        x = bone_exponents(p, a, axis, p @ axis.T, p @ a.T, np.float32(-0.5 / sigma_m ** 2))
        return reweigh_limbs(np.ascontiguousarray(probs), np.exp(x, out=x), parts,
                             np.float32(floor), np.finfo(np.float32).tiny)
    d2 = squared_bone_distances(points, start, end)
    gain = np.exp(d2 * np.float32(-0.5 / sigma_m ** 2)) + np.float32(floor)
    gain = gain.astype(probs.dtype)
    limb = probs[:, parts]
    weighted = limb * gain
    # gain >= floor > 0, so a weighted total of 0 means a pixel with no limb at all
    scale = limb.sum(axis=1) / np.maximum(weighted.sum(axis=1), np.finfo(probs.dtype).tiny)
    out = probs.copy()
    out[:, parts] = weighted * scale[:, None]
    return out

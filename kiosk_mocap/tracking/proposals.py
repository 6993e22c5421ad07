"""Joint proposals from per-pixel body-part probabilities: weighted mean shift (Shotton et
al. 2011, section 4).

Every joint pools the probabilities of the parts around it (`body.parts.JOINT_PARTS`; the
joints with no part of their own, HipCenter, Spine, ShoulderCenter and the hips, come from
the parts around them). A pixel i weighs w_ij = P(parts of j | i) * z_i^2 for joint j: z^2 / f^2 is
the surface a pixel covers at depth z, so the weights add up to the part's visible area and
do not depend on the distance. Pixels with a pooled probability below `min_prob` are left out.
Mean shift with a Gaussian kernel (bandwidth per joint) runs from several seeds per joint at
once, all joints together; the mode with the highest density wins. A surface point lies in
front of the joint inside the body, so the mode is pushed away from the sensor along its ray
by a depth offset `push_m` learned in training. The confidence of a proposal is the visible
area (m^2) of its parts within two bandwidths of the mode. Boundary joints (`BOUNDARY`: the
hips, Head, hands, feet and Spine) may instead lie on the line between two groups of parts'
modes, at a share learned in training.

Every seed's mode of a joint also comes out (`Proposals.candidates`): where the densest mode
does not fit the skeleton, the fit may take one of the others. For the fit's left/right
decision two more things come out: for every limb pair (`PAIRS`) the two strongest distinct
modes of both sides' parts pooled ("side-blind"), and the direction to the performer's left
from the torso's shape (`side_axis`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..body.parts import JOINT_PART_LABELS, PART, PART_COUNT
from ..skeleton import JOINT_COUNT, JOINT_NAMES

# Gaussian kernel bandwidths (m): the torso joints pool large parts.
DEFAULT_BANDWIDTH = np.array([0.10 if n in ("HipCenter", "Spine", "ShoulderCenter") else
                              0.08 if n == "Head" else 0.06 for n in JOINT_NAMES])


def _constant(build):
    """`build` worked out once per number of classes, read-only (every frame needs it)."""
    @lru_cache(maxsize=None)
    def cached(classes: int = PART_COUNT + 1):
        out = build(classes)
        for a in out if isinstance(out, tuple) else (out,):
            a.flags.writeable = False
        return out
    cached.__doc__ = build.__doc__
    return cached


@_constant
def pooling_matrix(classes: int = PART_COUNT + 1) -> np.ndarray:
    """(classes, 20): column j sums the probabilities of joint j's parts."""
    m = np.zeros((classes, JOINT_COUNT), np.float32)
    for j, labels in enumerate(JOINT_PART_LABELS):
        m[list(labels), j] = 1.0
    return m


@dataclass
class Proposals:
    positions: np.ndarray       # (20, 3) camera space, pushed in; nan where none
    confidence: np.ndarray      # (20,) m^2 of supporting surface, 0 where none
    surface: np.ndarray         # (20, 3) the modes before the push
    boundary_ends: np.ndarray | None = None   # (B, 2, 3) modes of the BOUNDARY joints' parts
    # side-blind candidates for the limb pairs (`PAIRS`): the two strongest distinct modes of
    # the left and right parts pooled together, pushed in; their supporting area; and the
    # share of that support the forest gave to the left side's parts
    pair_modes: np.ndarray | None = None      # (P, 2, 3), nan where none
    pair_conf: np.ndarray | None = None       # (P, 2)
    pair_left: np.ndarray | None = None       # (P, 2) in 0..1
    side: np.ndarray | None = None            # (3,) unit, towards the performer's left; nan
    # every mean-shift seed's mode of each joint's parts, pushed in (nan where none), and
    # its density as a share of the joint's densest mode: the fit's second choices
    candidates: np.ndarray | None = None      # (20, K, 3)
    candidate_share: np.ndarray | None = None  # (20, K) in 0..1
    # how wide the pelvis is across the body (m), nan where hardly seen (`pelvis_width`)
    pelvis_width: float = float("nan")


def push_in(modes: np.ndarray, push_m: np.ndarray) -> np.ndarray:
    """Surface points (J, ..., 3) moved away from the sensor along their rays by push_m (J,)
    of depth each."""
    push = np.reshape(push_m, (len(push_m),) + (1,) * (modes.ndim - 1))
    return modes * ((modes[..., 2:3] + push) / modes[..., 2:3])


def mean_shift(points: np.ndarray, weights: np.ndarray, bandwidth: np.ndarray,
               seeds: int = 4, iterations: int = 8, every_seed: bool = False,
               seed_share: np.ndarray | float = 0.0, reference: bool = False):
    """Weighted mean shift for J point weightings at once.

    points (N, 3), weights (J, N) >= 0, bandwidth (J,). Returns the modes (J, 3) (nan where a
    row of weights is all zero) and their densities (J,) = sum_i w_ji exp(-|x_i - m|^2 / b^2);
    with every_seed, the modes (J, K, 3) and densities (J, K) reached from every seed instead.
    Seeds: the heaviest point of each row, then greedily the point farthest from the seeds so
    far among the row's 48 heaviest points (or, with seed_share (J,) > 0, 48 points spread
    over that share of its points from the heaviest down), so that the seeds start on
    different blobs (two arms, two legs) rather than all on the heaviest one; points of the
    same weight rank in index order.

    The compiled kernel (`compiled.mean_shift_rows`) does it point by point; with
    `reference`, numpy does (`_mean_shift_rows`): each row works only on its points of
    non-zero weight, gathered into a padded table; rows are batched by how many points they
    have (a hand's few dozen are not padded to the torso's hundreds), so the cost follows
    the pixels each joint pools, not J times all of them. The two agree to float rounding.
    """
    points = np.asarray(points, dtype=np.float64)
    w = np.asarray(weights, dtype=np.float64)
    bandwidth = np.asarray(bandwidth, np.float64)
    j_count = w.shape[0]
    k = max(1, seeds)
    share = np.broadcast_to(np.asarray(seed_share, np.float64), (j_count,))
    if reference:
        counts = (w > 0).sum(axis=1)
        # batches of rows whose point counts are within a factor of 4 of each other
        level = np.where(counts > 0, np.ceil(np.log2(np.maximum(counts, 1)) / 2), -1)
        modes = np.full((j_count, k, 3), np.nan)
        dens = np.zeros((j_count, k))
        for lv in np.unique(level[level >= 0]):
            rows = np.flatnonzero(level == lv)
            modes[rows], dens[rows] = _mean_shift_rows(points, w[rows], bandwidth[rows],
                                                       int(counts[rows].max()), k,
                                                       iterations, share[rows])
    else:
        from .compiled import mean_shift_rows
        # contiguous arrays: one compiled specialisation serves every call
        modes, dens = mean_shift_rows(np.ascontiguousarray(points), np.ascontiguousarray(w),
                                      np.ascontiguousarray(bandwidth), k, iterations,
                                      np.array(share), SEED_CANDIDATES)   # writable
    if every_seed:
        return modes, dens
    best = np.argmax(dens, axis=1)
    out_m = modes[np.arange(j_count), best]
    out_d = dens[np.arange(j_count), best]
    return out_m, out_d


SEED_CANDIDATES = 48


def support(points: np.ndarray, weights: np.ndarray, modes: np.ndarray, radius: np.ndarray,
            reference: bool = False) -> np.ndarray:
    """(J, K) the weight (J, N) of the points (N, 3) within radius (J,) of each mode
    (J, K, 3), 0 for a mode with a nan: a mode's supporting area. Compiled
    (`compiled.support`), or with `reference` in numpy; the same points count, the sums
    agree to float rounding."""
    if not reference:
        from .compiled import support as compiled_support
        return compiled_support(np.ascontiguousarray(points, np.float64),
                                np.ascontiguousarray(weights, np.float64),
                                np.ascontiguousarray(modes, np.float64),
                                np.ascontiguousarray(radius, np.float64))
    ok = np.isfinite(modes).all(-1)
    out = np.zeros(modes.shape[:2])
    if ok.any():
        d2 = ((modes[..., None, :] - points[None, None]) ** 2).sum(-1)       # (J, K, N)
        near = np.where(ok[..., None], d2, np.inf) <= radius[:, None, None] ** 2
        out = (near * weights[:, None, :]).sum(-1)
    return out


def seed_ranks(counts: np.ndarray, top: int, seed_share: np.ndarray) -> np.ndarray:
    """(J, top) the ranks (0 = heaviest) of each row's seed candidates: the `top` heaviest,
    or for rows with a seed_share spread over that share of the row's points from the
    heaviest down (where two limbs pool, the 48 heaviest may all lie on the one the forest
    was surest of)."""
    span = np.maximum(np.minimum(counts, top), np.round(counts * seed_share)).astype(np.int64)
    return (np.linspace(0.0, 1.0, top)[None, :] * (span[:, None] - 1)).round().astype(np.int64)


def _mean_shift_rows(points: np.ndarray, w: np.ndarray, bandwidth: np.ndarray, m_max: int,
                     k: int, iterations: int, seed_share: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray]:
    """`mean_shift` of rows that all have some weight and at most m_max points: (J, K, 3),
    (J, K)."""
    j_count = w.shape[0]
    counts = (w > 0).sum(axis=1)
    if m_max < w.shape[1]:
        # every point of weight is among the m_max heaviest; sorted by index before the
        # stable sort so that equal weights rank in index order
        order = np.sort(np.argpartition(-w, m_max - 1, axis=1)[:, :m_max], axis=1)
        order = np.take_along_axis(order, np.argsort(-np.take_along_axis(w, order, axis=1),
                                                     axis=1, kind="stable"), axis=1)
    else:
        order = np.argsort(-w, axis=1, kind="stable")              # heaviest first
    pw = np.take_along_axis(w, order, axis=1)                  # (J, M), zeros pad
    pp = points[order]                                         # (J, M, 3)
    top = min(m_max, SEED_CANDIDATES)
    spread = seed_ranks(counts, top, seed_share)
    cand = np.take_along_axis(pp, spread[:, :, None], axis=1)  # (J, T, 3)
    pick = np.zeros((j_count, k), np.int64)
    far = np.full(cand.shape[:2], np.inf)
    for s in range(1, k):
        last = np.take_along_axis(cand, pick[:, s - 1, None, None], axis=1)   # (J, 1, 3)
        far = np.minimum(far, ((cand - last) ** 2).sum(-1))
        pick[:, s] = np.argmax(far, axis=1)
    m = np.take_along_axis(cand, pick[:, :, None], axis=1)     # (J, K, 3)
    inv_b2 = 1.0 / bandwidth[:, None, None] ** 2
    p2 = (pp * pp).sum(-1)[:, None, :]                         # (J, 1, M)
    ppt = pp.transpose(0, 2, 1)                                # (J, 3, M)
    for it in range(iterations + 1):
        # |m - x|^2 = |m|^2 + |x|^2 - 2 m.x, by batched matrix products
        d2 = (m * m).sum(-1)[:, :, None] + p2 - 2.0 * np.matmul(m, ppt)
        kw = pw[:, None, :] * np.exp(-np.maximum(d2, 0.0) * inv_b2)
        s = kw.sum(-1)
        if it == iterations:
            break
        nm = np.matmul(kw, pp) / np.maximum(s, 1e-300)[..., None]
        m = np.where((s > 0)[..., None], nm, m)
    return m, s


# Joints at the boundary of two groups of parts (the hips, where the thigh meets the lower
# torso; the head joint, where the head meets the neck; the wrists, hands, ankles and feet,
# between a limb part and its end; Spine, between the lower torso (HipCenter's parts) and
# the upper torso with the neck (ShoulderCenter's)): the mode of their pooled parts lies
# anywhere near the boundary (for the four big torso parts the mode moves with the pose and
# with what the forest got right), so they may be placed on the line from the mode of the
# first group to the mode of the second, a learned share `blend` along it (nan: not
# learned, use the pooled mode; training keeps a share only where it beats the pooled
# mode). HipCenter and ShoulderCenter placed this way were measured worse on development
# motions than their pooled modes, so they are not boundary joints.
def _labels(*names: str) -> tuple[int, ...]:
    return tuple(PART[n] for n in names)


BOUNDARY: dict[int, tuple[tuple[int, ...], tuple[int, ...]]] = {
    JOINT_NAMES.index("HipLeft"): (_labels("torso_left_lower"), _labels("leg_left_upper")),
    JOINT_NAMES.index("HipRight"): (_labels("torso_right_lower"), _labels("leg_right_upper")),
    JOINT_NAMES.index("Head"): (_labels("neck"), _labels("head_left_upper", "head_right_upper",
                                                        "head_left_lower", "head_right_lower")),
    JOINT_NAMES.index("HandLeft"): (_labels("wrist_left"), _labels("hand_left")),
    JOINT_NAMES.index("HandRight"): (_labels("wrist_right"), _labels("hand_right")),
    JOINT_NAMES.index("FootLeft"): (_labels("ankle_left"), _labels("foot_left")),
    JOINT_NAMES.index("FootRight"): (_labels("ankle_right"), _labels("foot_right")),
    JOINT_NAMES.index("Spine"): (_labels("torso_left_lower", "torso_right_lower"),
                                 _labels("torso_left_upper", "torso_right_upper", "neck")),
}
_BOUNDARY_JOINTS = np.array(list(BOUNDARY), dtype=np.int64)


# The limb joints whose left and right the forest confuses most (it tells an elbow from a
# knee far better than a left elbow from a right one): each is also proposed side-blind,
# from both sides' parts pooled, and the fit decides which mode is which side.
PAIRS = np.array([JOINT_NAMES.index(n) for n in (
    "ShoulderLeft", "ElbowLeft", "WristLeft", "HandLeft",
    "KneeLeft", "AnkleLeft", "FootLeft")], dtype=np.int64)
PAIR_RIGHT = np.array([JOINT_NAMES.index(JOINT_NAMES[j].replace("Left", "Right"))
                       for j in PAIRS], dtype=np.int64)
PAIR_SEPARATION_M = 0.12     # two modes nearer than this are one limb


@_constant
def _pair_matrices(classes: int) -> tuple[np.ndarray, np.ndarray]:
    """(classes, P) each: the left parts and the right parts of every pair."""
    left = np.zeros((classes, len(PAIRS)), np.float32)
    right = np.zeros((classes, len(PAIRS)), np.float32)
    for p, (a, b) in enumerate(zip(PAIRS, PAIR_RIGHT)):
        left[list(JOINT_PART_LABELS[a]), p] = 1.0
        right[list(JOINT_PART_LABELS[b]), p] = 1.0
    return left, right


def pair_weights(probs: np.ndarray, area: np.ndarray, min_prob: float
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean-shift weights (P, N) of every pair's left and right parts pooled, and the
    left and the right parts' own shares of them (P, N) each."""
    lm, rm = _pair_matrices(probs.shape[1])
    pl, pr = probs @ lm, probs @ rm                            # (N, P)
    use = (pl + pr) >= min_prob
    wl = np.where(use, pl * area[:, None], 0.0).T
    wr = np.where(use, pr * area[:, None], 0.0).T
    return wl + wr, wl, wr


def pair_candidates(points: np.ndarray, seed_modes: np.ndarray, seed_dens: np.ndarray,
                    wl: np.ndarray, wr: np.ndarray, bandwidth: np.ndarray,
                    push_m: np.ndarray, reference: bool = False
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Side-blind candidates of every pair (see `Proposals.pair_modes`) from the modes
    (P, K, 3) and densities (P, K) mean shift reached from every seed on the pooled
    weights: the densest mode and the densest of those farther than PAIR_SEPARATION_M
    from it. bandwidth (P,); reference: `support` in numpy."""
    m, dens = seed_modes, seed_dens
    p_count = len(PAIRS)
    idx = np.arange(p_count)
    first = np.argmax(dens, axis=1)
    a = m[idx, first]                                          # (P, 3)
    off = m - a[:, None, :]
    apart = np.sqrt((off * off).sum(axis=2)) > PAIR_SEPARATION_M    # as np.linalg.norm
    second = np.argmax(np.where(apart, dens, -1.0), axis=1)
    has2 = apart[idx, second] & (dens[idx, second] > 0)
    b = np.where(has2[:, None], m[idx, second], np.nan)
    modes = np.stack([a, b], axis=1)                           # (P, 2, 3)
    sl = support(points, wl, modes, 2 * bandwidth, reference)
    sr = support(points, wr, modes, 2 * bandwidth, reference)
    conf = sl + sr
    left = np.where(conf > 0, sl / np.maximum(conf, 1e-12), 0.5)
    push = 0.5 * (push_m[PAIRS] + push_m[PAIR_RIGHT])
    pushed = push_in(modes, push)
    return pushed, conf, left


_TORSO_PARTS = _labels("torso_left_upper", "torso_right_upper", "torso_left_lower",
                       "torso_right_lower")


def side_axis(points: np.ndarray, probs: np.ndarray, hip_center: np.ndarray,
              shoulder_center: np.ndarray, min_points: int = 10) -> np.ndarray:
    """(3,) unit vector towards the performer's left, from the torso's own shape: the widest
    direction of the torso pixels across the spine (the line of the shoulders and hips),
    whichever way round puts the chest towards the sensor (as the Kinect SDK, the tracker
    assumes the person faces it). It does not use the forest's left/right labels, so a
    limb the forest gave the wrong side can be put right by where it lies. nan when the
    torso is hardly seen."""
    up = shoulder_center - hip_center
    n = np.linalg.norm(up)
    torso = probs[:, list(_TORSO_PARTS)].sum(axis=1) > 0.5
    if not np.isfinite(n) or n < 1e-6 or torso.sum() < min_points:
        return np.full(3, np.nan)
    up = up / n
    c = points[torso] - points[torso].mean(axis=0)
    c -= np.outer(c @ up, up)                                  # across the spine only
    _, vec = np.linalg.eigh(c.T @ c)
    side = vec[:, -1]
    # chest (side x up) towards the sensor at the origin
    chest = np.array([side[1] * up[2] - side[2] * up[1], side[2] * up[0] - side[0] * up[2],
                      side[0] * up[1] - side[1] * up[0]])        # np.cross(side, up)
    return side if chest @ -hip_center >= 0 else -side


_LOWER_TORSO_PARTS = _labels("torso_left_lower", "torso_right_lower")


def pelvis_width(points: np.ndarray, probs: np.ndarray, side: np.ndarray, centre: np.ndarray,
                 radius_m: float = 0.5, min_points: int = 10, min_side_share: float = 0.3
                 ) -> float:
    """How wide the pelvis is across the body (m): the 10-90 % range along `side` of the
    pixels the forest is sure are the lower torso's, within `radius_m` of `centre` (its
    mode). The torso's joints lie as deep behind its visible surface as it is thick, and a
    body is as thick as it is wide, in proportion: the width scales their push-in to the
    person (`Tracker.push_m`). Seen from the side, the pelvis shows its depth, not its
    width, and the side axis (the widest direction) does not tell: nan unless both sides'
    lower torso hold `min_side_share` of those pixels' probability or more (on the
    development walks, kept for 77-100 % of the frames within 30 degrees of facing the
    sensor or 40 of facing away, for under 5 % of those turned 60-100 degrees). nan too
    when the lower torso is hardly seen."""
    if not (np.isfinite(side).all() and np.isfinite(centre).all()):
        return float("nan")
    sides = probs[:, list(_LOWER_TORSO_PARTS)]
    lower = (sides.sum(axis=1) > 0.5) & (((points - centre) ** 2).sum(axis=1) < radius_m ** 2)
    if lower.sum() < min_points:
        return float("nan")
    each = sides[lower].sum(axis=0)
    if each.min() < min_side_share * each.sum():
        return float("nan")
    lo, hi = quantiles(points[lower] @ side, (0.1, 0.9))
    return float(hi - lo)


def quantiles(values: np.ndarray, qs: tuple[float, ...]) -> list[float]:
    """`np.quantile(values, qs)` (its linear method, finite values) in its arithmetic, the
    same numbers, from one sort: np.quantile costs ~100 times the sort of a few hundred."""
    v = np.sort(values)
    n = len(v)
    out = []
    for q in qs:
        at = (n - 1) * q
        below = min(math.floor(at), n - 1)
        a, b = float(v[below]), float(v[min(below + 1, n - 1)])
        t = at - below
        # numpy's lerp: from the nearer end
        out.append(b - (b - a) * (1 - t) if t >= 0.5 else a + (b - a) * t)
    return out


@_constant
def _boundary_matrix(classes: int) -> np.ndarray:
    """(classes, 2B): columns 2b and 2b+1 sum the two groups of boundary joint b."""
    m = np.zeros((classes, 2 * len(BOUNDARY)), np.float32)
    for b, (first, second) in enumerate(BOUNDARY.values()):
        m[list(first), 2 * b] = 1.0
        m[list(second), 2 * b + 1] = 1.0
    return m


def no_blend() -> np.ndarray:
    return np.full(JOINT_COUNT, np.nan)


def propose(points: np.ndarray, probs: np.ndarray, focal: float, pixel_step: float,
            push_m: np.ndarray, bandwidth: np.ndarray = DEFAULT_BANDWIDTH,
            blend: np.ndarray | None = None, min_prob: float = 0.14, seeds: int = 4,
            reference: bool = False) -> Proposals:
    """Joint proposals from pixels `points` (N, 3) (camera space, metres) with part
    probabilities `probs` (N, classes). pixel_step: the side of the pixel subsample (each
    point stands for pixel_step^2 pixels), so the confidence is an area. blend (20,): for the
    BOUNDARY joints the share along the line between their two parts' modes (nan: use the
    mode of the pooled parts). seeds: mean-shift seeds per joint (`mean_shift`);
    reference: the numpy weights, mean shift and bookkeeping after it (`after_shift`)
    instead of the compiled ones."""
    pooled = probs @ pooling_matrix(probs.shape[1])            # (N, 20)
    pooled = np.concatenate([pooled, probs @ _boundary_matrix(probs.shape[1])], axis=1)
    z = points[:, 2]
    area = (z / focal * pixel_step) ** 2                       # m^2 each point stands for
    rows = pooled.shape[1]
    if reference:
        use = pooled >= min_prob
        w = np.where(use, pooled * area[:, None], 0.0).T       # (20 + 2B, N): P * z^2 (scaled)
        pw, wl, wr = pair_weights(probs, area, min_prob)
        every = np.concatenate([w, pw])
    else:
        # the same weights in one pass, each row contiguous (`compiled.part_weights`)
        from .compiled import part_weights
        lm, rm = _pair_matrices(probs.shape[1])
        every, wl, wr = part_weights(pooled, probs @ lm, probs @ rm, area,
                                     pooled.dtype.type(min_prob))   # compared as numpy does
    bw = np.concatenate([bandwidth, np.repeat(bandwidth[_BOUNDARY_JOINTS], 2)])
    pair_bw = 0.5 * (bandwidth[PAIRS] + bandwidth[PAIR_RIGHT])
    # one mean shift for the joints, the boundary parts and the pairs
    share = np.concatenate([np.zeros(rows), np.ones(len(PAIRS))])   # pairs: seeds on both
    seed_modes, seed_dens = mean_shift(points, every, np.concatenate([bw, pair_bw]),
                                       seeds=seeds, every_seed=True, seed_share=share,
                                       reference=reference)
    after = after_shift if reference else _compiled_after_shift
    pushed, near, modes, ends, pm, pc, pl, cand, share = after(
        points, every, wl, wr, seed_modes, seed_dens, bandwidth, pair_bw, push_m, blend)
    side = side_axis(points, probs, pushed[JOINT_NAMES.index("HipCenter")],
                     pushed[JOINT_NAMES.index("ShoulderCenter")])
    width = pelvis_width(points, probs, side, modes[JOINT_NAMES.index("HipCenter")])
    return Proposals(pushed, near, modes, ends, pm, pc, pl, side, cand, share, width)


def after_shift(points: np.ndarray, every: np.ndarray, wl: np.ndarray, wr: np.ndarray,
                seed_modes: np.ndarray, seed_dens: np.ndarray, bandwidth: np.ndarray,
                pair_bw: np.ndarray, push_m: np.ndarray, blend: np.ndarray | None) -> tuple:
    """What `propose` makes of the mean shift's modes (20 + 2B + P, K, 3) and densities
    from every seed, in numpy: the pushed positions, their support, the modes before the
    push (the boundary joints on their line), the boundary ends, the pairs' candidates
    (`pair_candidates`), every seed's mode pushed in and its share of the densest.
    `fused.after_shift` computes the same numbers in one compiled pass."""
    rows = every.shape[0] - len(PAIRS)
    best = np.argmax(seed_dens[:rows], axis=1)
    all_modes = seed_modes[np.arange(rows), best]
    modes = all_modes[:JOINT_COUNT].copy()
    ends = all_modes[JOINT_COUNT:].reshape(-1, 2, 3)           # (B, 2, 3)
    # confidence: supporting area within two bandwidths
    near = support(points, every[:JOINT_COUNT], modes[:, None], 2 * bandwidth, True)[:, 0]
    if blend is not None:
        a = blend[_BOUNDARY_JOINTS]
        line = ends[:, 0] + np.nan_to_num(a)[:, None] * (ends[:, 1] - ends[:, 0])
        good = np.isfinite(line).all(axis=1) & np.isfinite(a)
        modes[_BOUNDARY_JOINTS[good]] = line[good]
    pushed = push_in(modes, push_m)
    pm, pc, pl = pair_candidates(points, seed_modes[rows:], seed_dens[rows:], wl, wr, pair_bw,
                                 push_m, True)
    cand = push_in(seed_modes[:JOINT_COUNT], push_m)
    dens = seed_dens[:JOINT_COUNT]
    share = dens / np.maximum(dens.max(axis=1, keepdims=True), 1e-300)
    return pushed, near, modes, ends, pm, pc, pl, cand, share


def _compiled_after_shift(points, every, wl, wr, seed_modes, seed_dens, bandwidth, pair_bw,
                          push_m, blend) -> tuple:
    from .fused import after_shift as compiled
    return compiled(points, every, wl, wr, seed_modes, seed_dens, bandwidth, pair_bw,
                    push_m, no_blend() if blend is None else np.asarray(blend, np.float64),
                    _BOUNDARY_JOINTS, PAIRS, PAIR_RIGHT, PAIR_SEPARATION_M, JOINT_COUNT)

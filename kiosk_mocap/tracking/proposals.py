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
area (m^2) of its parts within two bandwidths of the mode.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..body.parts import JOINT_PART_LABELS, PART, PART_COUNT
from ..skeleton import JOINT_COUNT, JOINT_NAMES

# Gaussian kernel bandwidths (m): the torso joints pool large parts.
DEFAULT_BANDWIDTH = np.array([0.10 if n in ("HipCenter", "Spine", "ShoulderCenter") else
                              0.08 if n == "Head" else 0.06 for n in JOINT_NAMES])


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


def mean_shift(points: np.ndarray, weights: np.ndarray, bandwidth: np.ndarray,
               seeds: int = 4, iterations: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """Weighted mean shift for J point weightings at once.

    points (N, 3), weights (J, N) >= 0, bandwidth (J,). Returns the modes (J, 3) (nan where a
    row of weights is all zero) and their densities (J,) = sum_i w_ji exp(-|x_i - m|^2 / b^2).
    Seeds: spread over each row's most heavily weighted points. Each row works only on its
    points of non-zero weight (gathered into a padded (J, M) table), so the cost follows the
    pixels each joint pools, not J times all of them.
    """
    points = np.asarray(points, dtype=np.float64)
    w = np.asarray(weights, dtype=np.float64)
    j_count, n = w.shape
    modes = np.full((j_count, 3), np.nan)
    dens = np.zeros(j_count)
    counts = (w > 0).sum(axis=1)
    if n == 0 or counts.max() == 0:
        return modes, dens
    m_max = int(counts.max())
    order = np.argsort(-w, axis=1, kind="stable")[:, :m_max]   # heaviest first
    pw = np.take_along_axis(w, order, axis=1)                  # (J, M), zeros pad
    pp = points[order]                                         # (J, M, 3)
    k = min(seeds, m_max)
    spread = np.minimum(4 * k, np.maximum(counts, 1))          # seeds among the top 4k
    pick = (np.linspace(0, 1, k)[None, :] * (spread[:, None] - 1)).round().astype(int)
    m = np.take_along_axis(pp, pick[:, :, None], axis=1)       # (J, K, 3)
    inv_b2 = 1.0 / np.asarray(bandwidth, np.float64)[:, None, None] ** 2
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
    best = np.argmax(s, axis=1)
    ok = counts > 0
    modes[ok] = m[np.arange(j_count), best][ok]
    dens[ok] = s[np.arange(j_count), best][ok]
    return modes, dens


# Joints at the boundary of two groups of parts (the hips, where the thigh meets the lower
# torso; the head joint, where the head meets the neck; the wrists, hands, ankles and feet,
# between a limb part and its end): the mode of their pooled parts lies anywhere near the
# boundary, so they may be placed on the line from the mode of the first group to the mode
# of the second, a learned share `blend` along it (nan: not learned, use the pooled mode).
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
}
_BOUNDARY_JOINTS = np.array(list(BOUNDARY), dtype=np.int64)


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
            blend: np.ndarray | None = None, min_prob: float = 0.14) -> Proposals:
    """Joint proposals from pixels `points` (N, 3) (camera space, metres) with part
    probabilities `probs` (N, classes). pixel_step: the side of the pixel subsample (each
    point stands for pixel_step^2 pixels), so the confidence is an area. blend (20,): for the
    BOUNDARY joints the share along the line between their two parts' modes (nan: use the
    mode of the pooled parts)."""
    pooled = probs @ pooling_matrix(probs.shape[1])            # (N, 20)
    pooled = np.concatenate([pooled, probs @ _boundary_matrix(probs.shape[1])], axis=1)
    z = points[:, 2]
    area = (z / focal * pixel_step) ** 2                       # m^2 each point stands for
    use = pooled >= min_prob
    w = np.where(use, pooled * area[:, None], 0.0).T           # (20 + 2B, N): P * z^2 (scaled)
    bw = np.concatenate([bandwidth, np.repeat(bandwidth[_BOUNDARY_JOINTS], 2)])
    all_modes, _ = mean_shift(points, w, bw)
    modes = all_modes[:JOINT_COUNT].copy()
    ends = all_modes[JOINT_COUNT:].reshape(-1, 2, 3)           # (B, 2, 3)
    w = w[:JOINT_COUNT]
    # confidence: supporting area within two bandwidths
    near = np.zeros(JOINT_COUNT)
    ok = np.isfinite(modes).all(axis=1)
    if ok.any():
        d2 = ((modes[ok, None, :] - points[None, :, :]) ** 2).sum(-1)
        near[ok] = (w[ok] * (d2 <= (2 * bandwidth[ok, None]) ** 2)).sum(-1)
    if blend is not None:
        a = blend[_BOUNDARY_JOINTS]
        line = ends[:, 0] + np.nan_to_num(a)[:, None] * (ends[:, 1] - ends[:, 0])
        good = np.isfinite(line).all(axis=1) & np.isfinite(a)
        modes[_BOUNDARY_JOINTS[good]] = line[good]
    pushed = modes * ((modes[:, 2:3] + push_m[:, None]) / modes[:, 2:3])
    return Proposals(pushed, near, modes, ends)

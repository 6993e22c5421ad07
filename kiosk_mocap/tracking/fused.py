"""The tracker's per-frame numpy glue fused into a few compiled passes (numba, as
`compiled.py`): the person's depth image and points, the forest's part weighting, the
skeleton prior's bone distances and re-weighting, the proposals' bookkeeping after the mean
shift, and the joint filter. Each does the arithmetic of the numpy code it stands in for
(`features.person_depth` and `pixel_points`, `TrackerModel._weighted`,
`prior.skeleton_prior`, `proposals.after_shift`, `smoothing.JointFilter`), which stays as
the reference (`Tracker(reference=True)`), in the same order: the same numbers bit for bit
(the modes' support summed as `compiled.support` sums it, as the compiled tracker did
before). Matrix products (whose order of sums the BLAS picks by the matrices' sizes) and
numpy's exp stay numpy's, called between the passes.

numpy sums a contiguous row of 8 or more numbers pairwise (eight running sums, then a
tree of them, `_row_sum`), fewer in order, and the rows of a column-major array in order;
the passes sum as it does. The glue's cost was numpy's per call, microseconds each for
arrays of a few hundred numbers, a few dozen calls a frame, and the copies between them.
"""

from __future__ import annotations

import math

import numpy as np

from .compiled import _jit, support


@_jit
def person_depth(depth_mm, mask, background):
    """(H, W) float32 metres of the mask's pixels with a reading, `background` elsewhere,
    as `features.person_depth`."""
    h, w = depth_mm.shape
    out = np.empty((h, w), np.float32)
    mm = np.float32(0.001)
    for r in range(h):
        for c in range(w):
            d = np.float32(depth_mm[r, c]) * mm
            out[r, c] = d if mask[r, c] and d > 0 else background
    return out


@_jit
def pixel_points(depth_mm, rows, cols, cx, cy, fx, fy):
    """(N, 3) camera-space metres of pixels (rows, cols), as `features.pixel_points`."""
    n = rows.shape[0]
    out = np.empty((n, 3))
    for i in range(n):
        z = np.float64(depth_mm[rows[i], cols[i]]) / 1000.0
        out[i, 0] = -(cols[i] - cx) * z / fx
        out[i, 1] = -(rows[i] - cy) * z / fy
        out[i, 2] = z
    return out


@_jit
def _row_sum(row, n):
    """numpy's sum of row[:n] (float32): in order below 8 numbers; up to 128 by its
    pairwise scheme, eight running sums combined as a tree."""
    if n < 8:
        s = np.float32(0.0)
        for k in range(n):
            s = s + row[k] if k > 0 else row[0]
        return s
    r0, r1, r2, r3 = row[0], row[1], row[2], row[3]
    r4, r5, r6, r7 = row[4], row[5], row[6], row[7]
    k = 8
    while k + 8 <= n:
        r0 += row[k]
        r1 += row[k + 1]
        r2 += row[k + 2]
        r3 += row[k + 3]
        r4 += row[k + 4]
        r5 += row[k + 5]
        r6 += row[k + 6]
        r7 += row[k + 7]
        k += 8
    s = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while k < n:
        s += row[k]
        k += 1
    return s


@_jit
def weigh_parts(probs, weight):
    """`TrackerModel._weighted` in place: each row (N, C) times weight (C,) float32, then
    over its sum (at least 1e-12). C at most 128 (`PAIRWISE_MOST`)."""
    n, classes = probs.shape
    tiny = np.float32(1e-12)
    for i in range(n):
        row = probs[i]
        for k in range(classes):
            row[k] = row[k] * weight[k]
        s = max(_row_sum(row, classes), tiny)
        for k in range(classes):
            row[k] = row[k] / s
    return probs


PAIRWISE_MOST = 128


@_jit
def bone_exponents(p, a, axis, along_ab, p_dot_a, exponent):
    """`prior.squared_bone_distances` from its two matrix products (N, B), p @ axis.T and
    p @ a.T (float32, about the segments' centre), times `exponent`: the argument of the
    prior's exp, (N, B) float32."""
    n, b_count = along_ab.shape
    out = np.empty((n, b_count), np.float32)
    length2 = np.empty(b_count, np.float32)
    a_axis = np.empty(b_count, np.float32)
    a_a = np.empty(b_count, np.float32)
    tiny = np.float32(1e-12)
    two = np.float32(2.0)
    zero, one = np.float32(0.0), np.float32(1.0)
    for b in range(b_count):
        length2[b] = max((axis[b, 0] * axis[b, 0] + axis[b, 1] * axis[b, 1])
                         + axis[b, 2] * axis[b, 2], tiny)
        a_axis[b] = (a[b, 0] * axis[b, 0] + a[b, 1] * axis[b, 1]) + a[b, 2] * axis[b, 2]
        a_a[b] = (a[b, 0] * a[b, 0] + a[b, 1] * a[b, 1]) + a[b, 2] * a[b, 2]
    for i in range(n):
        p_p = (p[i, 0] * p[i, 0] + p[i, 1] * p[i, 1]) + p[i, 2] * p[i, 2]
        for b in range(b_count):
            along = along_ab[i, b] - a_axis[b]
            to_start = (p_p - two * p_dot_a[i, b]) + a_a[b]
            t = min(max(along / length2[b], zero), one)
            out[i, b] = max(to_start - t * (two * along - t * length2[b]), zero) * exponent
    return out


@_jit
def reweigh_limbs(probs, gain, parts, floor, tiny):
    """`prior.skeleton_prior`'s re-weighting: probs (N, classes) float32 with the limb
    columns `parts` (B,) times gain (N, B) (exp of `bone_exponents`) + floor, scaled back
    to the limb parts' total (over at least `tiny`); a new array."""
    n, b_count = gain.shape
    out = probs.copy()
    limb = np.empty(b_count, np.float32)
    weighted = np.empty(b_count, np.float32)
    for i in range(n):
        for b in range(b_count):
            limb[b] = probs[i, parts[b]]
            weighted[b] = limb[b] * (gain[i, b] + floor)
        # numpy's gather of the limb columns comes out column-major, and its row sums
        # then add the columns in order; the product is row-major, summed pairwise
        total = limb[0]
        for b in range(1, b_count):
            total += limb[b]
        scale = total / max(_row_sum(weighted, b_count), tiny)
        for b in range(b_count):
            out[i, parts[b]] = weighted[b] * scale
    return out


@_jit
def _pushed(x, y, z, push):
    """A surface point moved away from the sensor along its ray by `push` of depth, as
    `proposals.push_in`."""
    f = (z + push) / z
    return x * f, y * f, z * f


@_jit
def _distance(a, i, b, j):
    """|a[i] - b[j]| of rows of (K, 3) arrays, summed as numpy sums a row of three."""
    dx, dy, dz = a[i, 0] - b[j, 0], a[i, 1] - b[j, 1], a[i, 2] - b[j, 2]
    return math.sqrt((dx * dx + dy * dy) + dz * dz)


@_jit
def after_shift(points, every, wl, wr, seed_modes, seed_dens, bandwidth, pair_bw, push_m,
                blend, boundary_joints, pairs, pair_right, separation, joints):
    """What `proposals.propose` makes of the mean shift's modes (J + 2B + P, K, 3) and
    densities, as it does in numpy (`proposals.after_shift`): each joint's densest mode
    and its support within two bandwidths, the BOUNDARY joints placed along their parts'
    line, pushed in; the boundary ends; the pairs' side-blind candidates
    (`proposals.pair_candidates`); every seed's mode pushed in and its share of the
    densest. blend (J,) nan: not learned. Scalar loops throughout: numba compiles them in
    a fraction of the time its array expressions take."""
    k_count = seed_modes.shape[1]
    rows = every.shape[0] - pairs.shape[0]
    b_count = boundary_joints.shape[0]
    p_count = pairs.shape[0]
    # the densest mode of every row of the joints and the boundary parts (first of equals)
    modes = np.empty((joints, 1, 3))
    ends = np.empty((b_count, 2, 3))
    for j in range(rows):
        best = 0
        for s in range(1, k_count):
            if seed_dens[j, s] > seed_dens[j, best]:
                best = s
        for k in range(3):
            if j < joints:
                modes[j, 0, k] = seed_modes[j, best, k]
            else:
                ends[(j - joints) // 2, (j - joints) % 2, k] = seed_modes[j, best, k]
    radius = np.empty(joints)
    for j in range(joints):
        radius[j] = 2 * bandwidth[j]
    near = support(points, every, modes, radius)[:, 0]
    for b in range(b_count):
        share = blend[boundary_joints[b]]
        if not math.isfinite(share):
            continue
        line = np.empty(3)
        for k in range(3):
            line[k] = ends[b, 0, k] + share * (ends[b, 1, k] - ends[b, 0, k])
        if math.isfinite(line[0]) and math.isfinite(line[1]) and math.isfinite(line[2]):
            for k in range(3):
                modes[boundary_joints[b], 0, k] = line[k]
    pushed = np.empty((joints, 3))
    for j in range(joints):
        pushed[j, 0], pushed[j, 1], pushed[j, 2] = _pushed(modes[j, 0, 0], modes[j, 0, 1],
                                                           modes[j, 0, 2], push_m[j])
    # the pairs: the densest mode and the densest of those farther than `separation`
    pair_modes = np.full((p_count, 2, 3), np.nan)
    for p in range(p_count):
        m, dens = seed_modes[rows + p], seed_dens[rows + p]
        first = 0
        for s in range(1, k_count):
            if dens[s] > dens[first]:
                first = s
        second, top = 0, -1.0
        for s in range(k_count):
            value = dens[s] if _distance(m, s, m, first) > separation else -1.0
            if value > top:
                second, top = s, value
        for k in range(3):
            pair_modes[p, 0, k] = m[first, k]
            if _distance(m, second, m, first) > separation and dens[second] > 0:
                pair_modes[p, 1, k] = m[second, k]
    pair_radius = np.empty(p_count)
    for p in range(p_count):
        pair_radius[p] = 2 * pair_bw[p]
    sl = support(points, wl, pair_modes, pair_radius)
    sr = support(points, wr, pair_modes, pair_radius)
    pair_conf = np.empty((p_count, 2))
    pair_left = np.empty((p_count, 2))
    for p in range(p_count):
        push = 0.5 * (push_m[pairs[p]] + push_m[pair_right[p]])
        for e in range(2):
            c = sl[p, e] + sr[p, e]
            pair_conf[p, e] = c
            pair_left[p, e] = sl[p, e] / max(c, 1e-12) if c > 0 else 0.5
            pair_modes[p, e, 0], pair_modes[p, e, 1], pair_modes[p, e, 2] = _pushed(
                pair_modes[p, e, 0], pair_modes[p, e, 1], pair_modes[p, e, 2], push)
    cand = np.empty((joints, k_count, 3))
    share = np.empty((joints, k_count))
    for j in range(joints):
        top = seed_dens[j, 0]
        for s in range(1, k_count):
            top = max(top, seed_dens[j, s])
        top = max(top, 1e-300)
        for s in range(k_count):
            cand[j, s, 0], cand[j, s, 1], cand[j, s, 2] = _pushed(
                seed_modes[j, s, 0], seed_modes[j, s, 1], seed_modes[j, s, 2], push_m[j])
            share[j, s] = seed_dens[j, s] / top
    return (pushed, near, modes.reshape(joints, 3), ends, pair_modes, pair_conf, pair_left,
            cand, share)


@_jit
def joint_filter(raw, valid, inferred, last_raw, filtered, trend, count, smoothing, correction,
                 prediction, jitter_radius, max_deviation):
    """One frame of `smoothing.JointFilter.update` over the joints (J, 3): its history
    (last_raw, filtered, trend, count) updated in place, the output returned; valid and
    inferred (J,) as it works them out."""
    out = np.empty_like(raw)
    for j in range(raw.shape[0]):
        if not valid[j]:
            count[j] = 0
            for k in range(3):
                out[j, k] = raw[j, k]
            continue
        jitter = 2 * jitter_radius if inferred[j] else jitter_radius
        max_dev = 2 * max_deviation if inferred[j] else max_deviation
        length = _distance(raw, j, filtered, j)
        pull = length / jitter if length <= jitter else 1.0
        new_f = np.empty(3)
        new_t = np.empty(3)
        for k in range(3):
            if count[j] == 0:
                new_f[k] = raw[j, k]
            elif count[j] == 1:
                new_f[k] = (raw[j, k] + last_raw[j, k]) * 0.5
            else:
                jittered = raw[j, k] * pull + filtered[j, k] * (1.0 - pull)
                new_f[k] = jittered * (1.0 - smoothing) + \
                    (filtered[j, k] + trend[j, k]) * smoothing
            new_t[k] = 0.0 if count[j] == 0 else \
                (new_f[k] - filtered[j, k]) * correction + trend[j, k] * (1.0 - correction)
            out[j, k] = new_f[k] + new_t[k] * prediction
        dl = _distance(out, j, raw, j)
        if dl > max_dev:
            scale = max_dev / dl
            for k in range(3):
                out[j, k] = out[j, k] * scale + raw[j, k] * (1.0 - scale)
        for k in range(3):
            last_raw[j, k] = raw[j, k]
            filtered[j, k] = new_f[k]
            trend[j, k] = new_t[k]
        count[j] += 1
    return out


def warm_up() -> None:
    """Compile the passes (or load them from numba's cache) on tiny inputs of the types a
    frame gives them, so that no frame waits for it (`compiled.warm_up`)."""
    person_depth(np.zeros((1, 1), np.uint16), np.ones((1, 1), bool), np.float32(10.0))
    i1 = np.zeros(1, np.int64)
    pixel_points(np.zeros((1, 1), np.uint16), i1, i1, 0.5, 0.5, 1.0, 1.0)
    f32 = np.ones((1, 3), np.float32)
    weigh_parts(f32.copy(), np.ones(3, np.float32))
    x = bone_exponents(f32, f32, f32, f32[:, :1].copy(), f32[:, :1].copy(), np.float32(-1))
    reweigh_limbs(f32, x, np.zeros(1, np.int64), np.float32(0.05), np.float32(1e-38))
    one = np.ones(1)
    flags = np.ones(1, bool)
    joint_filter(np.ones((1, 3)), flags, flags, np.ones((1, 3)), np.ones((1, 3)),
                 np.ones((1, 3)), np.zeros(1, np.int64), 0.5, 0.5, 0.5, 0.05, 0.04)
    after_shift(np.ones((1, 3)), np.ones((4, 1)), np.ones((1, 1)), np.ones((1, 1)),
                np.ones((4, 1, 3)), np.ones((4, 1)), one, one, one, one, i1, i1, i1, 0.1, 1)

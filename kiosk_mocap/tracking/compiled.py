"""The tracker's hot loops compiled with numba: the forest walk and the weighted mean shift
(with the support of its modes). Each does the arithmetic of its numpy reference
(`forest.Forest.predict_reference`, `proposals.mean_shift(reference=True)`) pixel by pixel
and point by point, without the reference's per-level gathers and padded tables: the
forest's probabilities come out identical (the same float32 arithmetic in the same
order), the mean shift's modes within float rounding (the reference's matrix products sum
in another order, the compiled sums run a few points at a time on vector registers with an
exp of its own, `exp_nonpositive`).

numba caches the compiled code (`cache=True`) beside this file; where that folder is not
writable (a system install under systemd's ProtectSystem=strict) in the state folder
(`paths.default_state`), unless NUMBA_CACHE_DIR says where; with no writable place at all
it compiles in every process (`_cache_dir`). Compiling costs some seconds of CPU once per
machine and Python version; `warm_up` does it (or loads the cache) before the first frame
needs it.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numba
import numpy as np
from llvmlite import ir
from numba.core import cgutils
from numba.extending import intrinsic


def _writable(folder: Path) -> bool:
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError:
        return False
    return os.access(folder, os.W_OK | os.X_OK)


def _cache_dir() -> Path | None | bool:
    """Where numba keeps the compiled code: None for its own choice (NUMBA_CACHE_DIR, or
    this package's __pycache__ when writable), a folder, or False for nowhere."""
    if numba.config.CACHE_DIR or _writable(Path(__file__).resolve().parent / "__pycache__"):
        return None
    from ..paths import default_state
    state = default_state() / "numba-cache"
    return state if _writable(state) else False


_cache = _cache_dir()
if _cache:
    numba.config.CACHE_DIR = str(_cache)
_jit = numba.njit(cache=_cache is not False, nogil=True, boundscheck=False, fastmath=False)
# sums that may be reordered, so that a loop of them runs on vector registers: only where
# the order changes the result by rounding alone
_jit_sums = numba.njit(cache=_cache is not False, nogil=True, boundscheck=False,
                       fastmath={"reassoc", "contract"})


@intrinsic
def _prefetch_row(typingctx, array, row):
    """Ask the CPU to fetch the start of row `row` of a 2-D array into cache without
    waiting for it (LLVM's prefetch: read, high locality, data)."""
    def codegen(context, builder, signature, args):
        aryty = signature.args[0]
        ary = context.make_array(aryty)(context, builder, args[0])
        intp = numba.types.intp
        index = context.cast(builder, args[1], signature.args[1], intp)
        ptr = cgutils.get_item_pointer(context, builder, aryty, ary,
                                       [index, context.get_constant(intp, 0)],
                                       wraparound=False)
        i8p, i32 = ir.IntType(8).as_pointer(), ir.IntType(32)
        fn = cgutils.get_or_insert_function(
            builder.module, ir.FunctionType(ir.VoidType(), [i8p, i32, i32, i32]),
            "llvm.prefetch.p0")
        builder.call(fn, [builder.bitcast(ptr, i8p), ir.Constant(i32, 0),
                          ir.Constant(i32, 3), ir.Constant(i32, 1)])
        return context.get_dummy_value()
    return numba.types.void(array, row), codegen


@intrinsic
def _as_float64(typingctx, bits):
    """The float64 whose bits are the int64 `bits`."""
    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.DoubleType())
    return numba.types.float64(numba.types.int64), codegen


_LN2_HI = 6.93147180369123816490e-01        # ln 2 in two parts (Cody and Waite): k * _LN2_HI
_LN2_LO = 1.90821492927058770002e-10        # is exact for the k that occur
_INV_LN2 = 1.44269504088896338700e+00
_TAYLOR = tuple(1.0 / math.factorial(k) for k in range(13, -1, -1))   # 1/13! .. 1/0!


@_jit
def exp_nonpositive(x):
    """e^x for x <= 0, within one unit in the last place of `math.exp` above -700 and 0
    below (where e^x < 1e-304): plain arithmetic, which a loop can run on vector registers,
    where `math.exp` is a call per number. x = k ln 2 + r, |r| <= ln 2 / 2; e^r by its
    Taylor series to r^13 (the rest under 1e-17 of it); 2^k made from its bits."""
    k = np.rint(x * _INV_LN2)
    r = (x - k * _LN2_HI) - k * _LN2_LO
    p = 0.0
    for c in _TAYLOR:
        p = p * r + c
    scale = _as_float64((np.int64(max(k, -1020.0)) + 1023) << 52)
    return p * scale if x > -700.0 else 0.0


@_jit
def framed_image(image, background):
    """The image (H, W) float32 with a border of `background` one pixel wide, as one row
    of (H + 2) * (W + 2): what `forest_probabilities` probes."""
    h, w = image.shape
    stride = w + 2
    framed = np.empty((h + 2) * stride, np.float32)
    for c in range(stride):
        framed[c] = background
        framed[(h + 1) * stride + c] = background
    for r in range(h):
        at = (r + 1) * stride
        framed[at] = background
        for c in range(w):
            framed[at + 1 + c] = image[r, c]
        framed[at + w + 1] = background
    return framed


@_jit
def forest_probabilities(framed, height, rows, cols, focal, table, float_table, pool, roots,
                         leaf_probs, feature_bits):
    """(N, classes) float32: the mean over the trees of the leaf distribution each pixel
    reaches. framed: the image (`framed_image`, `height` rows inside its border), as
    `features.person_depth`; table: `Forest.walk_table`, float_table the same memory as
    float32; pool (F, 4) float32 offsets; each pixel's scale is focal / its depth, in
    float32 as `features.pixel_scale`.

    The walk goes one level of one tree at a time for all the pixels still in it, and asks
    for each pixel's next node as soon as it knows it: by the time the level comes back to
    that pixel its node has arrived from memory (a pixel's next node depends on its last,
    so walking one pixel to its leaf would wait for every fetch in turn). The leaf rows are
    asked for in the same way and added up once the tree is done. A probe lands in the
    image's border when it is off the image: a coordinate off either end wraps, unsigned,
    above the far border and is clamped onto it, one comparison a coordinate. The child is
    chosen by arithmetic, not a branch (which would guess wrong half the time)."""
    n = rows.shape[0]
    classes = leaf_probs.shape[1]
    out = np.zeros((n, classes), np.float32)
    stride = framed.shape[0] // (height + 2)
    words = table.reshape(-1)                      # 2 int32 a node
    thresholds = float_table.reshape(-1)
    offsets = pool.reshape(-1)                     # 4 float32 a feature
    leaf_mask = np.uint32((1 << feature_bits) - 1)
    shift = np.uint32(feature_bits)
    edge_row, edge_col = np.uint32(height + 1), np.uint32(stride - 1)
    ustride = np.uint32(stride)
    u1, u2, u3 = np.uint64(1), np.uint64(2), np.uint64(3)
    # the pixels' framed coordinates and scales, and the walk's state, in 32 bits
    row1 = np.empty(n, np.int32)
    col1 = np.empty(n, np.int32)
    scale = np.empty(n, np.float32)
    for i in range(n):
        row1[i], col1[i] = rows[i] + 1, cols[i] + 1
        scale[i] = np.float32(focal) / framed[np.uint64(row1[i]) * ustride + col1[i]]
    node = np.empty(n, np.uint32)
    alive = np.empty(n, np.uint32)
    leaf = np.empty(n, np.uint32)
    second_half = leaf_probs[:, classes // 2:]     # a leaf row spans two cache lines
    for t in range(roots.shape[0]):
        root = np.uint32(roots[t])
        for i in range(n):
            node[i] = root
            alive[i] = np.uint32(i)
        count = n
        while count > 0:
            kept = 0
            for a in range(count):
                i = alive[a]
                at = np.uint64(node[i]) * u2
                word = np.uint32(words[at + u1])
                f = word & leaf_mask
                if f == leaf_mask:
                    leaf[i] = np.uint32(words[at])
                    _prefetch_row(leaf_probs, leaf[i])
                    _prefetch_row(second_half, leaf[i])
                    continue
                r, c, s = row1[i], col1[i], scale[i]
                # f = d(x + u / d(x)) - d(x + v / d(x)), as `features.probe_features`
                o = np.uint64(f) * np.uint64(4)
                pr = min(np.uint32(r + np.int32(np.rint(offsets[o + u1] * s))), edge_row)
                pc = min(np.uint32(c + np.int32(np.rint(offsets[o] * s))), edge_col)
                u = framed[pr * ustride + pc]
                pr = min(np.uint32(r + np.int32(np.rint(offsets[o + u3] * s))), edge_row)
                pc = min(np.uint32(c + np.int32(np.rint(offsets[o + u2] * s))), edge_col)
                v = framed[pr * ustride + pc]
                # left (the next node) where the feature is <= the threshold, else right
                # (at its offset from the root: from this node, the walk runs slower)
                left = node[i] + np.uint32(1)
                go_right = np.uint32(0) - np.uint32(u - v > thresholds[at])
                child = left ^ ((left ^ (root + (word >> shift))) & go_right)
                _prefetch_row(table, child)
                node[i] = child
                alive[kept] = i
                kept += 1
            count = kept
        for i in range(n):
            p = leaf[i]
            for k in range(classes):
                out[i, k] += leaf_probs[p, k]
    trees = np.float32(roots.shape[0])
    for i in range(n):
        for k in range(classes):
            out[i, k] /= trees
    return out


@_jit
def preorder_table(feature, threshold_bits, left, right, leaf, roots, feature_bits):
    """`Forest.walk_table` and its roots: the nodes renumbered so that every split's left
    child comes right after it (depth first, left before right), as scikit-learn numbers
    them; each node one row of two int32: the threshold's bits and the feature with the
    right child's offset from its tree's root above it, or at a leaf its row of
    `leaf_probs` and the feature bits all set. The third value: -1, or an offset that does
    not fit (a tree too large)."""
    n = feature.shape[0]
    leaf_mask = (1 << feature_bits) - 1
    most = (1 << (32 - feature_bits)) - 1
    table = np.empty((n, 2), np.int32)
    new_roots = np.empty(roots.shape[0], np.int32)
    stack = np.empty(n + 1, np.int64)
    parent = np.full(n, -1, np.int64)          # the new number of a right child's parent
    at = 0
    for t in range(roots.shape[0]):
        new_roots[t] = at
        stack[0] = roots[t]
        top = 1
        while top > 0:
            top -= 1
            nd = stack[top]
            if parent[nd] >= 0:                # a right child: its parent learns where
                gap = at - new_roots[t]
                if gap > most:
                    return table, new_roots, gap
                table[parent[nd], 1] |= np.int32(gap << feature_bits)
            if feature[nd] < 0:
                table[at, 0] = leaf[nd]
                table[at, 1] = np.int32(leaf_mask)
            else:
                table[at, 0] = threshold_bits[nd]
                table[at, 1] = np.int32(feature[nd])
                parent[right[nd]] = at
                stack[top] = right[nd]
                stack[top + 1] = left[nd]
                top += 2
            at += 1
    return table[:at], new_roots, -1


@_jit
def seed_candidates(counts, seed_share, most):
    """(J, most) the ranks (0 = heaviest point) of each row's seed candidates, -1 past the
    row's own number, as `proposals.seed_ranks` gives them for the reference's batches: rows
    are batched by point count within a factor of 4 (ceil(log2(count) / 2) alike), and a
    row has as many candidates as the largest count of its batch, at most `most`."""
    j_count = counts.shape[0]
    level = np.full(j_count, -1, np.int64)
    for j in range(j_count):
        if counts[j] > 0:
            level[j] = np.int64(math.ceil(math.log2(counts[j]) / 2))
    ranks = np.full((j_count, most), -1, np.int64)
    for j in range(j_count):
        if level[j] < 0:
            continue
        batch_max = 0
        for o in range(j_count):
            if level[o] == level[j]:
                batch_max = max(batch_max, counts[o])
        top = min(batch_max, most)
        # np.round(np.linspace(0, 1, top) * (span - 1)), in numpy's arithmetic
        span = max(min(counts[j], top), np.int64(np.rint(counts[j] * seed_share[j])))
        step = 1.0 / (top - 1) if top > 1 else 0.0
        for c in range(top):
            at = 1.0 if c == top - 1 else c * step
            ranks[j, c] = np.int64(np.rint(at * (span - 1)))
    return ranks


@_jit_sums
def _shift(px, py, pz, p2, pw, mx, my, mz, inv_b2, iterations):
    """One seed's mean shift over the points (px, py, pz) with |x|^2 p2 and weights pw, from
    (mx, my, mz): the mode and its density. The sums over the points run a few points
    at a time (reordered, `_jit_sums`), the kernel by `exp_nonpositive`: the modes move
    by float rounding from those of `math.exp` and sums in order."""
    total = 0.0
    for it in range(iterations + 1):
        # |m - x|^2 = |m|^2 + |x|^2 - 2 m.x, as the reference's matrix products
        m2 = mx * mx + my * my + mz * mz
        total = 0.0
        sx = sy = sz = 0.0
        for i in range(px.shape[0]):
            d2 = m2 + p2[i] - 2.0 * (mx * px[i] + my * py[i] + mz * pz[i])
            kw = pw[i] * exp_nonpositive(-max(d2, 0.0) * inv_b2)
            total += kw
            sx += kw * px[i]
            sy += kw * py[i]
            sz += kw * pz[i]
        if it == iterations:
            break
        if total > 0:
            d = max(total, 1e-300)
            mx, my, mz = sx / d, sy / d, sz / d
    return mx, my, mz, total


@_jit
def _heaviest_first(keys, order, scratch):
    """Sort `order` (indices into keys) so that keys fall, equal keys in the order they
    came: numpy's stable argsort of -keys, by bottom-up merges (plain loops, which
    numba compiles in a fraction of the time its own sorts take)."""
    n = order.shape[0]
    width = 1
    into_scratch = True               # the merges go order -> scratch -> order ...
    while width < n:
        src, dst = (order, scratch) if into_scratch else (scratch, order)
        for lo in range(0, n, 2 * width):
            mid, hi = min(lo + width, n), min(lo + 2 * width, n)
            a, b = lo, mid
            for k in range(lo, hi):
                if b >= hi or (a < mid and keys[src[a]] >= keys[src[b]]):
                    dst[k] = src[a]
                    a += 1
                else:
                    dst[k] = src[b]
                    b += 1
        into_scratch = not into_scratch
        width *= 2
    if not into_scratch:              # the last merge went into scratch
        for k in range(n):
            order[k] = scratch[k]


@_jit
def mean_shift_rows(points, weights, bandwidth, seeds, iterations, seed_share, most):
    """Every row's modes (J, K, 3) and densities (J, K) from K seeds, as
    `proposals._mean_shift_rows` and its batches (`proposals.mean_shift` says how the seeds
    are chosen; `seed_candidates` which). Rows of no weight come out nan with density 0."""
    j_count, n = weights.shape
    modes = np.empty((j_count, seeds, 3))
    dens = np.zeros((j_count, seeds))
    counts = np.zeros(j_count, np.int64)
    for j in range(j_count):
        for s in range(seeds):
            modes[j, s, 0] = modes[j, s, 1] = modes[j, s, 2] = np.nan
        for i in range(n):
            if weights[j, i] > 0:
                counts[j] += 1
    spread = seed_candidates(counts, seed_share, most)
    order = np.empty(n, np.int64)
    scratch = np.empty(n, np.int64)
    pw, p2 = np.empty(n), np.empty(n)
    px, py, pz = np.empty(n), np.empty(n), np.empty(n)
    cand = np.empty((most, 3))
    far = np.empty(most)
    m = np.empty((seeds, 3))
    for j in range(j_count):
        m_count = 0
        for i in range(n):
            if weights[j, i] > 0:
                order[m_count] = i
                m_count += 1
        if m_count == 0:
            continue
        # heaviest first, ties in index order
        _heaviest_first(weights[j], order[:m_count], scratch[:m_count])
        for i in range(m_count):
            o = order[i]
            pw[i] = weights[j, o]
            px[i], py[i], pz[i] = points[o, 0], points[o, 1], points[o, 2]
            p2[i] = px[i] * px[i] + py[i] * py[i] + pz[i] * pz[i]
        # seeds: the heaviest candidate, then greedily the farthest from those so far
        top = 0
        while top < most and spread[j, top] >= 0:
            k = spread[j, top]
            cand[top, 0], cand[top, 1], cand[top, 2] = px[k], py[k], pz[k]
            far[top] = np.inf
            top += 1
        m[0, 0], m[0, 1], m[0, 2] = cand[0, 0], cand[0, 1], cand[0, 2]
        for s in range(1, seeds):
            best = 0
            for c in range(top):
                d = (cand[c, 0] - m[s - 1, 0]) ** 2 + (cand[c, 1] - m[s - 1, 1]) ** 2 + \
                    (cand[c, 2] - m[s - 1, 2]) ** 2
                if d < far[c]:
                    far[c] = d
                if far[c] > far[best]:
                    best = c
            m[s, 0], m[s, 1], m[s, 2] = cand[best, 0], cand[best, 1], cand[best, 2]
        inv_b2 = 1.0 / bandwidth[j] ** 2
        for s in range(seeds):
            modes[j, s, 0], modes[j, s, 1], modes[j, s, 2], dens[j, s] = _shift(
                px[:m_count], py[:m_count], pz[:m_count], p2[:m_count], pw[:m_count],
                m[s, 0], m[s, 1], m[s, 2], inv_b2, iterations)
    return modes, dens


@_jit
def part_weights(pooled, left, right, area, min_prob):
    """The mean shift's weights as `proposals.propose` makes them in numpy: (J + P, N) the
    pooled probabilities (N, J) times each point's area where they reach min_prob (0
    elsewhere), then for each pair the left (N, P) and right parts' together; and the
    pairs' left and right weights (P, N) apart. float32 sums and comparisons as numpy's
    (min_prob of the probabilities' type), products in float64."""
    n, j_count = pooled.shape
    p_count = left.shape[1]
    every = np.empty((j_count + p_count, n))
    wl = np.empty((p_count, n))
    wr = np.empty((p_count, n))
    for i in range(n):
        a = area[i]
        for k in range(j_count):
            v = pooled[i, k]
            every[k, i] = np.float64(v) * a if v >= min_prob else 0.0
        for k in range(p_count):
            lv, rv = left[i, k], right[i, k]
            if lv + rv >= min_prob:
                wl[k, i], wr[k, i] = np.float64(lv) * a, np.float64(rv) * a
            else:
                wl[k, i], wr[k, i] = 0.0, 0.0
            every[j_count + k, i] = wl[k, i] + wr[k, i]
    return every, wl, wr


@_jit
def support(points, weights, modes, radius):
    """(J, K): for each mode (J, K, 3) the sum of its row of weights (J, N) over the points
    (N, 3) within radius (J,) of it, as `proposals.support`; 0 for a mode with a nan."""
    j_count, k_count = modes.shape[0], modes.shape[1]
    out = np.zeros((j_count, k_count))
    for j in range(j_count):
        r2 = radius[j] ** 2
        for k in range(k_count):
            mx, my, mz = modes[j, k, 0], modes[j, k, 1], modes[j, k, 2]
            if not (math.isfinite(mx) and math.isfinite(my) and math.isfinite(mz)):
                continue
            total = 0.0
            for i in range(points.shape[0]):
                if weights[j, i] != 0.0 and (mx - points[i, 0]) ** 2 + \
                        (my - points[i, 1]) ** 2 + (mz - points[i, 2]) ** 2 <= r2:
                    total += weights[j, i]
            out[j, k] = total
    return out


def warm_up() -> None:
    """Compile the kernels (or load them from numba's cache) on a tiny input, so the first
    real frame does not pay it."""
    one = np.zeros(1, np.int64)
    table = np.array([[0, 1]], np.int32)                   # one tree, one leaf
    framed = framed_image(np.ones((1, 1), np.float32), np.float32(10.0))
    forest_probabilities(framed, 1, one, one, 1.0, table, table.view(np.float32),
                         np.zeros((1, 4), np.float32), np.zeros(1, np.int32),
                         np.ones((1, 2), np.float32), 1)
    mean_shift_rows(np.zeros((1, 3)), np.ones((1, 1)), np.ones(1), 2, 1, np.zeros(1), 48)
    support(np.zeros((1, 3)), np.ones((1, 1)), np.zeros((1, 1, 3)), np.ones(1))
    part = np.zeros((1, 1), np.float32)
    part_weights(part, part, part, np.ones(1), np.float32(0.5))
    from .fused import warm_up as fused_warm_up
    fused_warm_up()

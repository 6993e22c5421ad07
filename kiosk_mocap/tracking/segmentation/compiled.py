"""The segmentation's per-pixel passes compiled with numba (`tracking.compiled` says where
the compiled code is cached): the depth-jump cuts (`regions.cuts`), the rows each region
spans (`regions.RegionStats`) and the players' sums (`tracks.Tracks._observe`), each one
pass over its pixels where numpy makes several, with the numpy arithmetic in the numpy
order: the same results to the bit. The numpy code stays beside each, the reference
(`Segmenter(reference=True)`), which the tests compare these with."""

from __future__ import annotations

import numpy as np

from ..compiled import _jit


@_jit
def jumps(depth_mm, jump_mm, jump_div, no_reading):
    """`regions.cuts` of a uint16 image: (depth int16, threshold int16, cut bool), in
    int16 arithmetic as numpy's (a reading above 32767 mm wraps as astype does)."""
    h, w = depth_mm.shape
    depth = np.empty((h, w), np.int16)
    threshold = np.empty((h, w), np.int16)
    for r in range(h):
        for c in range(w):
            d = np.int16(depth_mm[r, c]) if depth_mm[r, c] > 0 else no_reading
            depth[r, c] = d
            if jump_div == 32:
                threshold[r, c] = np.int16((d >> 5) + jump_mm)
            else:
                threshold[r, c] = np.int16(d // jump_div + jump_mm)
    cut = np.zeros((h, w), np.bool_)
    for r in range(h):
        for c in range(w):
            if c + 1 < w:
                across = np.int16(depth[r, c + 1] - depth[r, c])
                limit = min(threshold[r, c + 1], threshold[r, c])
                if across > limit:
                    cut[r, c + 1] = True
                if across < np.int16(-limit):
                    cut[r, c] = True
            if r + 1 < h:
                down = np.int16(depth[r + 1, c] - depth[r, c])
                limit = min(threshold[r + 1, c], threshold[r, c])
                if down > limit:
                    cut[r + 1, c] = True
                if down < np.int16(-limit):
                    cut[r, c] = True
    return depth, threshold, cut


@_jit
def row_extents(region, rows, bins, image_rows):
    """(top, bottom) per region 0..bins-1 of pixels (region, rows): their first and last
    row, image_rows and -1 for a region of no pixels."""
    top = np.full(bins, image_rows, np.int64)
    bottom = np.full(bins, -1, np.int64)
    for i in range(region.shape[0]):
        k = region[i]
        if rows[i] < top[k]:
            top[k] = rows[i]
        if rows[i] > bottom[k]:
            bottom[k] = rows[i]
    return top, bottom


@_jit
def player_sums(players, depth_mm, r0, r1, c0, c1, slots):
    """Per player index 0..slots-1, over the pixels of `players` (H, W) in rows r0..r1-1 and
    columns c0..c1-1 that hold one, in image order: (pixels, sum of depth, sum of depth^2,
    sum of columns, sum of rows, rows holding them (slots, H), columns (slots, W)), the
    sums float64 in image order as numpy's bincount adds them."""
    h, w = players.shape
    count = np.zeros(slots, np.int64)
    depth_sum = np.zeros(slots)
    square_sum = np.zeros(slots)
    column_sum = np.zeros(slots)
    row_sum = np.zeros(slots)
    in_row = np.zeros((slots, h), np.bool_)
    in_col = np.zeros((slots, w), np.bool_)
    for r in range(r0, r1):
        for c in range(c0, c1):
            p = players[r, c]
            if p == 0:
                continue
            z = np.float64(depth_mm[r, c])
            count[p] += 1
            depth_sum[p] += z
            square_sum[p] += z * z
            column_sum[p] += np.float64(c)
            row_sum[p] += np.float64(r)
            in_row[p, r] = True
            in_col[p, c] = True
    return count, depth_sum, square_sum, column_sum, row_sum, in_row, in_col


def warm_up() -> None:
    """Compile the passes (or load them from numba's cache) on a tiny input, so that the
    first frame does not pay it."""
    depth = np.ones((2, 2), np.uint16)
    jumps(depth, 50, 32, np.int16(20000))
    one = np.zeros(1, np.int64)
    row_extents(one, one, 1, 2)
    player_sums(np.ones((2, 2), np.uint8), depth, 0, 2, 0, 2, 7)

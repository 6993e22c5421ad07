"""The segmentation's per-pixel passes compiled with numba (`tracking.compiled` says where
the compiled code is cached): a frame's candidates and their box (`candidates`), their
regions cut at depth jumps, labelled as scipy labels and the cut pixels joined back
(`regions_of`: `jumps`, `label4`, `_joined`), the regions' statistics with what each pixel
carries from the last frame (`people_pixels`, `region_pixels`), the outlines' contact with
the background and whom a piece touches (`background_contact`, `touching`), the player
image (`write_players`), the players' sums (`player_sums`), the background's slow update
and band (`follow_thresholds`) and the growing into the background (`extent`,
`free_regions`, `border_pairs`, `reattach`). Each is one pass over its pixels where numpy
makes several, with numpy's arithmetic in numpy's order (sums of integers, exact in
float64 in any order, as integers): the same results to the bit. The numpy code stays
beside each, the reference (`Segmenter(reference=True)`), which the tests compare these
with; `warm_up` compiles them all for the types the segmenter passes."""

from __future__ import annotations

import numpy as np

from ..compiled import _jit


@_jit
def jumps(depth_mm, jump_mm, jump_div, no_reading):
    """`regions.cuts` of a uint16 image: (depth int16, threshold int16, cut bool), in
    int16 arithmetic as numpy's (a reading above 32767 mm wraps as astype does). Row by
    row, with no branch in the inner loops, so that they run on vector registers."""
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
        for c in range(w - 1):
            across = np.int16(depth[r, c + 1] - depth[r, c])
            limit = min(threshold[r, c + 1], threshold[r, c])
            cut[r, c + 1] |= across > limit
            cut[r, c] |= across < np.int16(-limit)
        if r + 1 < h:
            for c in range(w):
                down = np.int16(depth[r + 1, c] - depth[r, c])
                limit = min(threshold[r + 1, c], threshold[r, c])
                cut[r + 1, c] |= down > limit
                cut[r, c] |= down < np.int16(-limit)
    return depth, threshold, cut


@_jit
def player_sums(players, depth_mm, r0, r1, c0, c1, slots):
    """Per player index 0..slots-1, over the pixels of `players` (H, W) in rows r0..r1-1 and
    columns c0..c1-1 that hold one: (slots, 9) int64 of (pixels, sum of depth, of depth^2,
    of columns, of rows, first and last row, first and last column; -1 for no pixel). Sums
    of integers: float64 (numpy's bincount) adds them exactly under 2^53, in any order."""
    sums = np.zeros((slots, 9), np.int64)
    sums[:, 5:] = -1
    row_count = np.zeros(slots, np.int64)
    for r in range(r0, r1):
        row_count[:] = 0
        for c in range(c0, c1):
            p = players[r, c]
            if p == 0:
                continue
            z = np.int64(depth_mm[r, c])
            row_count[p] += 1
            sums[p, 1] += z
            sums[p, 2] += z * z
            sums[p, 3] += c
            if sums[p, 7] < 0 or c < sums[p, 7]:
                sums[p, 7] = c
            sums[p, 8] = max(sums[p, 8], c)
        for p in range(1, slots):
            if row_count[p]:
                sums[p, 0] += row_count[p]
                sums[p, 4] += row_count[p] * r
                if sums[p, 5] < 0:
                    sums[p, 5] = r
                sums[p, 6] = r
    return sums


@_jit
def candidates(depth_mm, lower, upper, floor_limit, revealed_at, frame, mark_revealed):
    """The candidates of a frame (`Segmenter.update`) in one pass where numpy makes seven
    over the image: (candidates (H, W) bool: a reading outside [lower, upper] and not
    beyond floor_limit; their box r0, r1, c0, c1, r1 = 0 for none). With mark_revealed, the
    readings farther than `upper` inside the box are marked revealed at `frame` (in place,
    `revealed_at`). No branch in the inner loop: it runs on vector registers."""
    h, w = depth_mm.shape
    out = np.empty((h, w), np.bool_)
    in_column = np.zeros(w, np.bool_)
    r0, r1 = h, 0
    for r in range(h):
        in_row = False
        for c in range(w):
            d = depth_mm[r, c]
            take = (d > 0) & ((d < lower[r, c]) | (d > upper[r, c])) & (d <= floor_limit[r, c])
            out[r, c] = take
            in_column[c] |= take
            in_row |= take
        if in_row:
            r0 = min(r0, r)
            r1 = r + 1
    if r1 == 0:
        return out, 0, 0, 0, 0
    c0, c1 = w, 0
    for c in range(w):
        if in_column[c]:
            c0 = min(c0, c)
            c1 = c + 1
    if mark_revealed:
        for r in range(r0, r1):
            for c in range(c0, c1):
                if depth_mm[r, c] > upper[r, c]:
                    revealed_at[r, c] = frame
    return out, r0, r1, c0, c1


@_jit
def label4(mask):
    """`scipy.ndimage.label` of a 2-D bool image, 4-connected: (labels (H, W) int32, count),
    numbered as scipy numbers them, in the order of each region's first pixel (row by row).
    By runs: each row's runs of pixels take the label of the runs above that they overlap
    (union-find, every root the lowest provisional label of its set, so that the roots come
    in that order) or a new one; then the runs are written with their final labels."""
    h, w = mask.shape
    most = h * ((w + 1) // 2) + 1
    run_row = np.empty(most, np.int32)
    run_start = np.empty(most, np.int32)
    run_end = np.empty(most, np.int32)
    run_label = np.empty(most, np.int32)
    parent = np.empty(most + 1, np.int32)
    runs = 0
    n = 0
    above = 0                                  # the first run of the row above
    for r in range(h):
        first = runs
        j = above
        c = 0
        while c < w:
            if not mask[r, c]:
                c += 1
                continue
            start = c
            while c < w and mask[r, c]:
                c += 1
            while j < first and run_end[j] <= start:
                j += 1
            label = 0
            k = j
            while k < first and run_start[k] < c:
                a = run_label[k]
                while parent[a] != a:
                    parent[a] = parent[parent[a]]
                    a = parent[a]
                if label == 0:
                    label = a
                elif a != label:
                    if a < label:
                        a, label = label, a
                    parent[a] = label
                k += 1
            if label == 0:
                n += 1
                parent[n] = n
                label = n
            run_row[runs] = r
            run_start[runs] = start
            run_end[runs] = c
            run_label[runs] = label
            runs += 1
        above = first
    final = np.zeros(n + 1, np.int32)
    count = 0
    for k in range(1, n + 1):            # a parent is always a lower label: resolved already
        if parent[k] == k:
            count += 1
            final[k] = count
        else:
            final[k] = final[parent[k]]
    labels = np.zeros((h, w), np.int32)
    for i in range(runs):
        label = final[run_label[i]]
        for c in range(run_start[i], run_end[i]):
            labels[run_row[i], c] = label
    return labels, count


@_jit
def _joined(owner, r, c, depth, threshold, joinable):
    """The owner of the first 4-neighbour of pixel (r, c) (right, left, below, above) whose
    depth it continues (|depth difference| <= its threshold) and whose owner is
    `joinable`; 0 for none (`regions.reattach_cut`)."""
    h, w = owner.shape
    z = np.int32(depth[r, c])
    limit = np.int32(threshold[r, c])
    if c + 1 < w and joinable[owner[r, c + 1]] and abs(np.int32(depth[r, c + 1]) - z) <= limit:
        return owner[r, c + 1]
    if c > 0 and joinable[owner[r, c - 1]] and abs(np.int32(depth[r, c - 1]) - z) <= limit:
        return owner[r, c - 1]
    if r + 1 < h and joinable[owner[r + 1, c]] and abs(np.int32(depth[r + 1, c]) - z) <= limit:
        return owner[r + 1, c]
    if r > 0 and joinable[owner[r - 1, c]] and abs(np.int32(depth[r - 1, c]) - z) <= limit:
        return owner[r - 1, c]
    return 0


@_jit
def reattach(owner, loose, depth, threshold, joinable, out):
    """`regions.reattach_cut` over an image, into `out` (H, W): each `loose` pixel gets the
    owner `_joined` finds for it in `owner` (read as it was: a loose neighbour joins
    nothing)."""
    h, w = owner.shape
    for r in range(h):
        for c in range(w):
            if loose[r, c]:
                out[r, c] = _joined(owner, r, c, depth, threshold, joinable)


@_jit
def regions_of(depth_mm, mask, r0, r1, c0, c1, jump_mm, jump_div, no_reading):
    """The pixels of `mask` in the box rows r0..r1-1, columns c0..c1-1 of the image, cut at
    depth jumps (`jumps`), labelled 4-connected (`label4`) and the cut ones joined to the
    region they continue (`_joined`), as `people` and `first_sight` do it in numpy:
    (labels (r1 - r0, c1 - c0) int32, count, depth, threshold) of the box."""
    depth, threshold, cut = jumps(np.ascontiguousarray(depth_mm[r0:r1, c0:c1]), jump_mm,
                                  jump_div, no_reading)
    h, w = r1 - r0, c1 - c0
    whole = np.empty((h, w), np.bool_)
    loose = np.empty(h * w, np.int64)          # the cut pixels of the mask: few
    n = 0
    for r in range(h):
        for c in range(w):
            inside, at_jump = mask[r + r0, c + c0], cut[r, c]
            whole[r, c] = inside & (not at_jump)
            if inside & at_jump:
                loose[n] = r * w + c
                n += 1
    labels, count = label4(whole)
    if count and n:
        joinable = np.ones(count + 1, np.bool_)
        joinable[0] = False
        joined = np.empty(n, np.int32)        # read from the labels as they were, then written
        for i in range(n):
            joined[i] = _joined(labels, loose[i] // w, loose[i] % w, depth, threshold, joinable)
        for i in range(n):
            labels[loose[i] // w, loose[i] % w] = joined[i]
    return labels, count, depth, threshold


@_jit
def free_regions(depth_mm, players, floor_limit, r0, r1, c0, c1, jump_mm, jump_div,
                 no_reading):
    """`grow`'s regions of no one in the window rows r0..r1-1, columns c0..c1-1 of the
    image: the readings of no player not beyond floor_limit, cut at depth jumps (`jumps`)
    and labelled 4-connected (`label4`): (depth, threshold, cut, free, labels, count) of
    the window."""
    depth, threshold, cut = jumps(np.ascontiguousarray(depth_mm[r0:r1, c0:c1]), jump_mm,
                                  jump_div, no_reading)
    h, w = r1 - r0, c1 - c0
    free = np.empty((h, w), np.bool_)
    whole = np.empty((h, w), np.bool_)
    for r in range(h):
        for c in range(w):
            d = depth_mm[r + r0, c + c0]
            no_one = (d > 0) & (players[r + r0, c + c0] == 0) & (d <= floor_limit[r + r0, c + c0])
            free[r, c] = no_one
            whole[r, c] = no_one & (not cut[r, c])
    labels, count = label4(whole)
    return depth, threshold, cut, free, labels, count


# `grow._NEAR_OFFSETS`: neighbours one and two pixels away in the four directions
_NEAR = ((0, 1), (0, -1), (1, 0), (-1, 0), (0, 2), (0, -2), (2, 0), (-2, 0))


@_jit
def border_pairs(labels, count, depth, threshold, players, revealed_at, r0, c0, since,
                 reach, jump_mm, no_reading, slots):
    """`grow.Grow._border_pairs` of the window at r0, c0 of the image: its `labels`, `depth`
    and `threshold` (h, w); `players` and `revealed_at` the whole image's (a pixel revealed
    at `since` or later is recent); outside the window no region, no player, no reading,
    the threshold jump_mm. Over the pixels of a region with a pixel of none within two
    (the only ones with a neighbour of another region or a player), neighbour by neighbour
    in `_NEAR` order: (contact (count + 1, slots), beside (count + 1, slots), revealed
    (count + 1,), float64 counts as numpy's bincounts add them; links (k, 3) int64 in the
    numpy order)."""
    h, w = labels.shape
    border = np.empty(h * w, np.int64)
    n = 0
    for r in range(h):
        for c in range(w):
            if labels[r, c] == 0:
                continue
            for dv, du in _NEAR:
                rr, cc = r + dv, c + du
                if rr < 0 or rr >= h or cc < 0 or cc >= w or labels[rr, cc] == 0:
                    border[n] = r * w + c
                    n += 1
                    break
    contact = np.zeros((count + 1, slots), np.int64)
    beside = np.zeros((count + 1, slots), np.int64)
    revealed = np.zeros(count + 1, np.int64)
    links = np.empty((len(_NEAR) * n, 3), np.int64)
    k = 0
    for dv, du in _NEAR:
        step = abs(dv) + abs(du) == 1
        for b in range(n):
            r, c = border[b] // w, border[b] % w
            region = labels[r, c]
            rr, cc = r + dv, c + du
            if 0 <= rr < h and 0 <= cc < w:
                other = labels[rr, cc]
                player = players[r0 + rr, c0 + cc]
                neighbour_depth = np.int32(depth[rr, cc])
                neighbour_threshold = threshold[rr, cc]
                recent = revealed_at[r0 + rr, c0 + cc] >= since
            else:
                other, player, recent = 0, 0, False
                neighbour_depth = np.int32(no_reading)
                neighbour_threshold = jump_mm
            gap = abs(np.int32(depth[r, c]) - neighbour_depth)
            continuous = gap <= min(threshold[r, c], neighbour_threshold)
            near = gap <= reach
            if step:
                if player > 0 and continuous:
                    contact[region, player] += 1
                if recent and other != region:
                    revealed[region] += 1
            if player > 0 and near:
                beside[region, player] += 1
            if other > 0 and other != region and near:
                links[k, 0] = region
                links[k, 1] = other
                links[k, 2] = step and continuous
                k += 1
    return (contact.astype(np.float64), beside.astype(np.float64),
            revealed.astype(np.float64), links[:k].copy())


@_jit
def extent(players, previous, chosen):
    """The box (r0, r1, c0, c1; r1 = 0 for none) of the pixels where `players` or
    `previous` (H, W) hold a player that `chosen` (256,) is true for."""
    h, w = players.shape
    r0, r1, c0, c1 = h, 0, w, 0
    for r in range(h):
        for c in range(w):
            if chosen[players[r, c]] | chosen[previous[r, c]]:
                r0 = min(r0, r)
                r1 = r + 1
                c0 = min(c0, c)
                c1 = max(c1, c + 1)
    return r0, r1, c0, c1

# how many arrays `region_pixels` returns; `people_pixels` returns more after them
REGION_ARRAYS = 10


@_jit
def region_pixels(labels, depth_mm, row0, col0, bins, image_rows):
    """`regions.RegionStats` of a labelled box (its first row and column in the image row0,
    col0) in one pass: per pixel of a region, row by row, (label, depth float64, image row,
    image column, int32: the fewer bytes written, the sooner done); per label 0..bins-1
    (count, mean depth, mean column, top row, bottom row (image_rows and -1 for none), sum
    of depth^2); depth_mm is the whole image. The sums are of integers under 2^53, which
    float64 adds exactly in any order (numpy's bincount): here as integers, a run of one
    label in registers."""
    none_u8 = np.zeros((1, 1), np.uint8)
    none_u16 = np.zeros((1, 1), np.uint16)
    return _region_pixels(labels, depth_mm, row0, col0, bins, image_rows, False, none_u8,
                          none_u16, np.zeros((1, 1), np.float32), none_u16, 0.0, 1)[:10]


@_jit
def people_pixels(labels, depth_mm, row0, col0, bins, image_rows, previous, previous_depth,
                  background, upper, gate_mm, slots):
    """`region_pixels`, and in the same pass what `people` reads off the last frame and the
    background per pixel: (... the `REGION_ARRAYS` of `region_pixels`, the player each pixel carries
    from the last frame (`previous`, 0 where its depth moved by more than gate_mm from
    `previous_depth`), int32; per region the pixels carrying each player (bins, slots); per
    region the pixels read farther than `upper` or where the background is unknown,
    float64: a count, as numpy's bincount of ones adds it exactly)."""
    return _region_pixels(labels, depth_mm, row0, col0, bins, image_rows, True, previous,
                          previous_depth, background, upper, gate_mm, slots)


@_jit
def _region_pixels(labels, depth_mm, row0, col0, bins, image_rows, people, previous,
                   previous_depth, background, upper, gate_mm, slots):
    h, w = labels.shape
    m = 0
    for r in range(h):
        for c in range(w):
            m += labels[r, c] != 0
    region = np.empty(m, np.int32)
    depth = np.empty(m, np.float64)
    rows = np.empty(m, np.int32)
    columns = np.empty(m, np.int32)
    count = np.zeros(bins, np.int64)
    depth_sum = np.zeros(bins, np.int64)
    column_sum = np.zeros(bins, np.int64)
    square_sum = np.zeros(bins, np.int64)
    top = np.full(bins, image_rows, np.int64)
    bottom = np.full(bins, -1, np.int64)
    carry = np.zeros(m if people else 0, np.int32)
    overlap = np.zeros((bins if people else 0, slots), np.int64)
    behind = np.zeros(bins, np.int64)
    i = 0
    for r in range(h):
        row = r + row0
        run, n, z_sum, z2_sum, c_sum, behind_sum = 0, 0, 0, 0, 0, 0
        for c in range(w + 1):
            k = labels[r, c] if c < w else 0
            if k != run and (k != 0 or c == w):
                if run:
                    count[run] += n
                    depth_sum[run] += z_sum
                    square_sum[run] += z2_sum
                    column_sum[run] += c_sum
                    behind[run] += behind_sum
                    top[run] = min(top[run], row)
                    bottom[run] = max(bottom[run], row)
                run, n, z_sum, z2_sum, c_sum, behind_sum = k, 0, 0, 0, 0, 0
            if k == 0:
                continue
            column = c + col0
            reading = depth_mm[row, column]
            z = np.int64(reading)
            region[i] = k
            depth[i] = z
            rows[i] = row
            columns[i] = column
            n += 1
            z_sum += z
            z2_sum += z * z
            c_sum += column
            if people:
                held = not abs(np.float64(z) - np.float64(previous_depth[row, column])) > gate_mm
                p = np.int32(previous[row, column]) if held else np.int32(0)
                carry[i] = p
                overlap[k, p] += 1
                behind_sum += (background[row, column] == 0) | (reading > upper[row, column])
            i += 1
    mean_mm = np.empty(bins)
    mean_u = np.empty(bins)
    for k in range(bins):
        n = max(count[k], 1)
        mean_mm[k] = np.float64(depth_sum[k]) / n
        mean_u[k] = np.float64(column_sum[k]) / n
    return (region, depth, rows, columns, count, mean_mm, mean_u, top, bottom,
            square_sum.astype(np.float64), carry, overlap, behind.astype(np.float64))


@_jit
def background_contact(labels, r0, c0, region, rows, columns, chosen, depth_mm, background,
                       jump_mm, jump_div, bins):
    """`people.People._background_contact`'s counts: per region 0..bins-1 that is `chosen`,
    the 4-neighbours of its pixels in the image that are of no region (`labels`, the box at
    r0, c0) and of those the ones that continue the background (a reading within the jump
    threshold of the pixel's and of the background's): (contact, outline) float64, counts
    as numpy's bincounts add them."""
    height, width = depth_mm.shape
    h, w = labels.shape
    outline = np.zeros(bins, np.int64)
    contact = np.zeros(bins, np.int64)
    for i in range(region.shape[0]):
        k = region[i]
        if not chosen[k]:
            continue
        r, c = rows[i], columns[i]
        z = np.int32(depth_mm[r, c])
        limit = z // jump_div + jump_mm
        for dr, dc in ((0, 1), (0, -1), (1, 0), (-1, 0)):
            rr, cc = r + dr, c + dc
            if rr < 0 or rr >= height or cc < 0 or cc >= width:
                continue
            if 0 <= rr - r0 < h and 0 <= cc - c0 < w and labels[rr - r0, cc - c0] > 0:
                continue
            outline[k] += 1
            reading = np.int32(depth_mm[rr, cc])
            if reading > 0 and abs(reading - z) <= limit and \
                    abs(np.float64(reading) - np.float64(background[rr, cc])) <= limit:
                contact[k] += 1
    return contact.astype(np.float64), outline.astype(np.float64)


@_jit
def _camera_point(i, rows, columns, depth, fx, fy, cx, cy):
    """Region pixel i in camera space (m), as `people.People._touching_player` puts it."""
    z = depth[i] / 1000.0
    return (-(columns[i] - cx) * z / fx, -(rows[i] - cy) * z / fy, z)


@_jit
def touching(chosen, region, rows, columns, depth, owner, attach_m, fx, fy, cx, cy):
    """`people.People._touching_player` of the regions `chosen` (bins,): the owner of the
    nearest owned pixel (a sample of at most about 800 in the box attach_m around the
    regions' own sample of about 64) within attach_m in 3D of them, 0 if none. The samples
    are numpy's slices, the distances its arithmetic in its order (the mean depth a sum of
    integers, exact in any order)."""
    m = region.shape[0]
    mine = np.empty(m, np.int64)
    n = 0
    for i in range(m):
        if chosen[region[i]]:
            mine[n] = i
            n += 1
    mine = mine[:n]
    if n > 64:
        mine = mine[::n // 64]
    u0, u1, v0, v1 = columns[mine[0]], columns[mine[0]], rows[mine[0]], rows[mine[0]]
    depth_sum = 0.0
    for i in mine:
        u0, u1 = min(u0, columns[i]), max(u1, columns[i])
        v0, v1 = min(v0, rows[i]), max(v1, rows[i])
        depth_sum += depth[i]
    z = depth_sum / mine.shape[0] / 1000.0
    mu = attach_m * fx / z
    mv = attach_m * fy / z
    near = np.empty(m, np.int64)
    n = 0
    for i in range(m):
        if columns[i] > u0 - mu and columns[i] < u1 + mu and rows[i] > v0 - mv and \
                rows[i] < v1 + mv and owner[region[i]] > 0:
            near[n] = i
            n += 1
    if n == 0:
        return 0
    near = near[:n]
    if n > 800:
        near = near[::n // 800]
    best, best_dist = 0, np.inf
    for j in near:
        bx, by, bz = _camera_point(j, rows, columns, depth, fx, fy, cx, cy)
        dist = np.inf
        for i in mine:
            ax, ay, az = _camera_point(i, rows, columns, depth, fx, fy, cx, cy)
            dist = min(dist, np.sqrt((ax - bx) ** 2 + (ay - by) ** 2 + (az - bz) ** 2))
        if dist < best_dist:
            best, best_dist = j, dist
    return owner[region[best]] if best_dist < attach_m else 0


@_jit
def write_players(players, rows, columns, region, owner):
    """players[row, column] = owner[region] for each region pixel whose region has one."""
    for i in range(region.shape[0]):
        p = owner[region[i]]
        if p > 0:
            players[rows[i], columns[i]] = p


@_jit
def follow_thresholds(background, depth_mm, players, rate, tol_mm, tol_per_m2, lower, upper,
                      follow):
    """`background.follow` (with `follow`) then `background.thresholds`, in place and in one
    pass, in float32 as numpy's arithmetic of those arrays runs."""
    h, w = background.shape
    rate32, tol32, per32 = np.float32(rate), np.float32(tol_mm), np.float32(tol_per_m2)
    milli = np.float32(1e-3)
    for r in range(h):
        for c in range(w):
            b = background[r, c]
            if follow and players[r, c] == 0 and depth_mm[r, c] > 0:
                reading = np.float32(depth_mm[r, c])
                if b > 0:
                    b = b + (reading - b) * rate32
                if b == 0:
                    b = reading
                background[r, c] = b
            if b > 0:
                s = b * milli
                tolerance = tol32 + per32 * (s * s)
                lower[r, c] = np.uint16(max(b - tolerance, np.float32(0.0)))
                upper[r, c] = np.uint16(min(b + tolerance, np.float32(65535.0)))
            else:
                lower[r, c] = 65535
                upper[r, c] = 65535


def warm_up() -> None:
    """Compile the passes (or load them from numba's cache) on a tiny input, with the types
    the segmenter passes them, so that the first frame does not pay it."""
    depth = np.ones((2, 2), np.uint16)
    jumps(depth, 50, 32, np.int16(20000))
    player_sums(np.ones((2, 2), np.uint8), depth, 0, 2, 0, 2, 7)
    mask = np.ones((2, 2), np.bool_)
    candidates(depth, depth, depth, depth, np.zeros((2, 2), np.int32), 0, True)
    labels, count, cut_depth, threshold = regions_of(depth, mask, 0, 2, 0, 2, 50, 32,
                                                     np.int16(20000))
    region_pixels(labels, depth, 0, 0, count + 1, 2)
    players = np.zeros((2, 2), np.uint8)
    people_pixels(labels, depth, 0, 0, count + 1, 2, players, depth,
                  np.ones((2, 2), np.float32), depth, 200.0, 7)
    one = np.ones(2, np.int32)
    write_players(players, one, one, one, np.ones(2, np.int64))
    background_contact(labels, 0, 0, one, one, one, np.ones(count + 1, np.bool_), depth,
                       np.ones((2, 2), np.float32), 50, 32, count + 1)
    touching(np.ones(count + 1, np.bool_), one, one, one, np.ones(2), np.ones(count + 1, np.int64),
             0.25, 285.0, 285.0, 160.0, 120.0)
    follow_thresholds(np.ones((2, 2), np.float32), depth, players, 0.1, 30.0, 9.0, depth.copy(),
                      depth.copy(), True)
    free_regions(depth, players, depth, 0, 2, 0, 2, 50, 32, np.int16(20000))
    extent(players, players, np.ones(256, np.bool_))
    border_pairs(labels, count, cut_depth, threshold, players, np.zeros((2, 2), np.int32), 0, 0,
                 -90, 500, np.int16(50), np.int16(20000), 7)
    grown = np.zeros((2, 2), np.int64)
    reattach(grown, mask, cut_depth, threshold, np.ones(256, np.bool_), grown.copy())
    label4(mask)

"""People already in view when the segmenter starts: no empty room needed.

The background is learned from the first frames, so whoever stands in view then would be
learned into it (and only what they later move off their spot would differ). On the first
frame, before anything is learned, the regions that stand out in front of everything around
them are therefore kept out of the background: a person-sized region (its pixels cut at depth
jumps, the floor cut off by its plane) whose outline borders no reading, the floor or
something farther away, not a surface it continues. Their background stays unknown, so every
reading there is a candidate and `people` finds them like anyone who walked in; once they move
off, what they uncover continues the scene around it and is learned into it.

This is what depth with the background already removed looks like (a person surrounded by no
reading), and what a person standing in a room looks like (walls behind them, the floor under
their feet). A wall or a ceiling is too large to be a person; furniture that stands out like
a person may be taken for one until it is seen never to move (`tracks`).
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from ...sensor.depth import DepthIntrinsics
from .config import SegmenterConfig
from .regions import NO_READING, RegionStats, cuts, reattach_cut

# The four neighbours: row step, column step.
_FOUR = ((0, 1), (0, -1), (1, 0), (-1, 0))


def standing_out(depth_mm: np.ndarray, floor_limit: np.ndarray, intrinsics: DepthIntrinsics,
                 config: SegmenterConfig, reference: bool = False) -> np.ndarray:
    """(H, W) int32: the person-sized groups of regions that stand out in front of their
    surroundings (see the module's docstring), labelled 1, 2, ...; 0 elsewhere. reference:
    the regions in numpy, not compiled (`Segmenter`)."""
    c = config
    h, w = depth_mm.shape
    readable = (depth_mm > 0) & (depth_mm <= floor_limit)
    whole = (slice(0, h), slice(0, w))
    if reference:
        depth, threshold, cut = cuts(depth_mm, c, reference)
        labels, count = ndimage.label(readable & ~cut)
        if count == 0:
            return np.zeros((h, w), dtype=np.int32)
        label_flat = labels.ravel()
        loose = np.flatnonzero((readable & cut).ravel())
        if loose.size:
            label_flat[loose] = reattach_cut(loose, label_flat, np.arange(count + 1) > 0,
                                             depth.ravel(), threshold.ravel(), (h, w))
        index = np.flatnonzero(label_flat)
        regions = RegionStats(label_flat[index], index, depth_mm.ravel()[index], count, whole,
                              w, h, intrinsics)
    else:
        from .compiled import regions_of
        depth_mm = np.ascontiguousarray(depth_mm, dtype=np.uint16)
        labels, count, depth, threshold = regions_of(depth_mm, readable, 0, h, 0, w, c.jump_mm,
                                                     c.jump_div, NO_READING)
        if count == 0:
            return np.zeros((h, w), dtype=np.int32)
        regions = RegionStats.of_labels(labels, depth_mm, count, whole, h, intrinsics)
    free, attached = _outline(labels, depth, threshold, readable, count)
    fits = (regions.surface_m2 <= c.grow_max_m2) & (regions.height_m <= c.grow_max_height_m) & \
        (free >= c.first_sight_free * np.maximum(free + attached, 1)) & (free + attached > 0)
    fits[0] = False
    return _person_sized(fits, labels, regions, intrinsics, c)


def _outline(labels: np.ndarray, depth: np.ndarray, threshold: np.ndarray, readable: np.ndarray,
             count: int) -> tuple[np.ndarray, np.ndarray]:
    """Per region, its outline's 4-neighbours (inside the image) that are free (no reading,
    the floor, or farther than the jump threshold) and that are attached (a reading it
    neither stands in front of nor lies behind). Neighbours nearer by more than the jump
    (something in front of the region) count as neither."""
    h, w = labels.shape
    free = np.zeros(count + 1)
    attached = np.zeros(count + 1)
    padded_labels = np.pad(labels, 1)
    padded_depth = np.pad(depth, 1, constant_values=NO_READING).astype(np.int32)
    padded_readable = np.pad(readable, 1)
    own = padded_labels[1:h + 1, 1:w + 1]
    own_depth = padded_depth[1:h + 1, 1:w + 1]
    inside = labels > 0
    for dv, du in _FOUR:
        other = padded_labels[1 + dv:h + 1 + dv, 1 + du:w + 1 + du]
        other_depth = padded_depth[1 + dv:h + 1 + dv, 1 + du:w + 1 + du]
        other_readable = padded_readable[1 + dv:h + 1 + dv, 1 + du:w + 1 + du]
        in_image = np.ones((h, w), dtype=bool)
        if dv:
            in_image[0 if dv < 0 else -1, :] = False
        if du:
            in_image[:, 0 if du < 0 else -1] = False
        edge = inside & in_image & (other != own)
        gap = other_depth - own_depth
        is_free = edge & (~other_readable | (gap > threshold))
        is_attached = edge & other_readable & (np.abs(gap) <= threshold)
        free += np.bincount(own[is_free], minlength=count + 1)
        attached += np.bincount(own[is_attached], minlength=count + 1)
    return free, attached


def _person_sized(fits: np.ndarray, labels: np.ndarray, regions: RegionStats,
                  intrinsics: DepthIntrinsics, config: SegmenterConfig) -> np.ndarray:
    """The standing-out regions in groups (within two pixels of each other in the image and
    first_sight_group_mm in depth: an arm in front of the chest; or pieces standing within
    group_m of each other) of at least min_area_m2 and min_height_m, or reaching the top or
    bottom row (a person cut off by the view); (H, W) int32 labelled by group (its lowest
    region's label), 0 elsewhere."""
    h, w = labels.shape
    island = np.where(fits[labels], labels, 0)
    parent = np.arange(regions.bins)

    def root(k):
        while parent[k] != k:
            parent[k] = parent[parent[k]]
            k = parent[k]
        return k

    near = config.first_sight_group_mm
    for dv, du in ((0, 1), (0, 2), (1, 0), (2, 0), (1, 1), (1, -1)):
        a = island[max(-dv, 0):h - max(dv, 0), max(-du, 0):w - max(du, 0)]
        b = island[max(dv, 0):h - max(-dv, 0) or None, max(du, 0):w - max(-du, 0) or None]
        pair = (a > 0) & (b > 0) & (a != b)
        for x, y in set(zip(a[pair].tolist(), b[pair].tolist())):
            if abs(regions.mean_mm[x] - regions.mean_mm[y]) < near:
                parent[root(max(x, y))] = root(min(x, y))
    # pieces apart in the image (a hand hanging clear of the body) by where they stand, as
    # `people` groups them: centroids within group_m on the floor plane, rows overlapping
    pieces = np.flatnonzero(fits & (regions.surface_m2 >= config.min_piece_m2))
    x_m = -(regions.mean_u - intrinsics.cx) * regions.mean_m / intrinsics.fx
    for i, a in enumerate(pieces):
        for b in pieces[i + 1:]:
            if np.hypot(x_m[a] - x_m[b], regions.mean_m[a] - regions.mean_m[b]) < \
                    config.group_m and regions.top[a] <= regions.bottom[b] + 2 and \
                    regions.top[b] <= regions.bottom[a] + 2:
                parent[root(max(a, b))] = root(min(a, b))
    group = np.array([root(k) for k in range(regions.bins)])
    group[~fits] = 0
    bins = regions.bins
    surface = np.bincount(group, weights=regions.surface_m2, minlength=bins)
    top = np.full(bins, h, dtype=np.int64)
    bottom = np.full(bins, -1, dtype=np.int64)
    np.minimum.at(top, group, regions.top)
    np.maximum.at(bottom, group, regions.bottom)
    count = np.bincount(group, weights=regions.count, minlength=bins)
    mean_m = np.bincount(group, weights=regions.count * regions.mean_m, minlength=bins) / \
        np.maximum(count, 1)
    height = (bottom - top + 1) * mean_m / intrinsics.fy
    keep = (surface >= config.min_area_m2) & ((height >= config.min_height_m) | (top <= 0) |
                                              (bottom >= h - 1))
    keep[0] = False
    return np.where(keep[group[labels]], group[labels], 0).astype(np.int32)


class Islands:
    """The regions that stood out on the first frame, held in the background until they move.

    Furniture stands out like a person and never moves; a person always does, sooner or
    later (an arm, a step). So an island stays in the background (at its first reading)
    until `moved` sees at least `first_sight_moved_m2` of its inside (two pixels in from its
    outline, where a reading does not flicker between it and what is behind it) uncovered:
    read farther than its band, or, where the background was removed (no floor, and most of
    the first frame had no reading), read as nothing. Then it is released: its background becomes
    unknown, so whoever it is becomes a candidate, whole, and is found like anyone who walked
    in. Nearer readings do not count (someone walking in front of a box), nor, in a room, no
    reading (the shadow they cast on it): a person who moves uncovers what is behind them.
    Where the background was removed the segmenter does not wait: what is left is someone.

    A box touched by the person at first sight goes with them when released; once apart,
    a piece that shows nothing new since the first frame is learned into the background
    (`Segmenter._unmoved`)."""

    def __init__(self, groups: np.ndarray, depth_mm: np.ndarray, intrinsics: DepthIntrinsics,
                 config: SegmenterConfig, floor_seen: bool):
        self.config = config
        self.pixels = {int(g): np.flatnonzero(groups.ravel() == g)
                       for g in np.unique(groups) if g}
        inside = ndimage.binary_erosion(groups > 0, iterations=2) & \
            (ndimage.grey_erosion(groups, size=5) == groups)
        self.inside = np.flatnonzero(inside.ravel())
        self.group = groups.ravel()[self.inside].astype(np.int64)
        first = depth_mm.ravel()[self.inside].astype(np.float64)
        tolerance = config.tol_mm + config.tol_per_m2 * (first * 1e-3) ** 2
        self.lower, self.upper = first - tolerance, first + tolerance
        self.surface = (first * 1e-3) ** 2 / (intrinsics.fx * intrinsics.fy)
        self.bins = int(groups.max()) + 1
        self.first_mm = np.where(groups > 0, depth_mm, 0).astype(np.uint16)
        # the background was removed: no floor, and most of the frame no reading (a room
        # beyond the sensor's range also reads nothing, but its floor is seen)
        self.nothing_uncovers = not floor_seen and bool((depth_mm == 0).mean() > 0.5)

    def __bool__(self) -> bool:
        return bool(self.pixels)

    def moved(self, depth_mm: np.ndarray) -> np.ndarray:
        """Flat indices of the pixels of the islands that moved this frame (they are
        forgotten: released once)."""
        reading = depth_mm.ravel()[self.inside]
        changed = reading > self.upper
        if self.nothing_uncovers:
            changed |= reading == 0
        surface = np.bincount(self.group[changed], weights=self.surface[changed],
                              minlength=self.bins)
        moved = [g for g in self.pixels if surface[g] >= self.config.first_sight_moved_m2]
        if not moved:
            return np.zeros(0, dtype=np.intp)
        keep = ~np.isin(self.group, moved)
        self.inside, self.group = self.inside[keep], self.group[keep]
        self.lower, self.upper, self.surface = self.lower[keep], self.upper[keep], \
            self.surface[keep]
        return np.concatenate([self.pixels.pop(g) for g in moved])

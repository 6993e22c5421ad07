"""Depth continuity and regions: where neighbouring depths jump, pixels cut at a jump joined
back to what they continue, and the statistics of labelled regions, computed once.

Candidates are split wherever neighbouring depths jump by more than `jump_mm` + z / `jump_div`:
the pixel on the far side of the jump is cut, the rest labelled 4-connected, and each cut pixel
then joins a neighbouring region whose depth it continues (`reattach_cut`).
"""

from __future__ import annotations

from functools import cached_property

import numpy as np

from ...sensor.depth import DepthIntrinsics
from .config import SegmenterConfig

NO_READING = np.int16(20000)   # stands for "no reading" in the continuity test: always far
# The four neighbours: column step, row step.
_FOUR = ((1, 0), (-1, 0), (0, 1), (0, -1))


def cuts(depth_mm: np.ndarray, config: SegmenterConfig, reference: bool = False
         ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(depth as int16 with no reading = far, the continuity threshold per pixel (int16 mm),
    the pixels on the far side of a jump to a 4-neighbour), all the shape of `depth_mm`.
    In one compiled pass (`compiled.jumps`), or with `reference` in numpy."""
    c = config
    if not reference:
        from .compiled import jumps
        return jumps(np.ascontiguousarray(depth_mm, dtype=np.uint16), c.jump_mm, c.jump_div,
                     NO_READING)
    h, w = depth_mm.shape
    depth = np.where(depth_mm > 0, depth_mm.astype(np.int16), NO_READING)
    threshold = (depth >> 5) + np.int16(c.jump_mm) if c.jump_div == 32 else \
        (depth // c.jump_div + c.jump_mm).astype(np.int16)
    cut = np.zeros((h, w), dtype=bool)
    across = depth[:, 1:] - depth[:, :-1]
    limit = np.minimum(threshold[:, 1:], threshold[:, :-1])
    cut[:, 1:] |= across > limit
    cut[:, :-1] |= across < -limit
    down = depth[1:, :] - depth[:-1, :]
    limit = np.minimum(threshold[1:, :], threshold[:-1, :])
    cut[1:, :] |= down > limit
    cut[:-1, :] |= down < -limit
    return depth, threshold, cut


def reattach_cut(loose: np.ndarray, owner: np.ndarray, joinable: np.ndarray, depth: np.ndarray,
                 threshold: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """For each cut pixel (flat indices `loose` into an image of `shape`), the owner of the
    first 4-neighbour (right, left, below, above) whose depth it continues and whose owner may
    be joined (`joinable[owner]`); 0 for none.

    `owner` is flat over the image (a region label or a player index per pixel), `depth` and
    `threshold` the flat int16 arrays of `cuts`.
    """
    h, w = shape
    column, row = loose % w, loose // w
    assigned = np.zeros(loose.size, dtype=np.int64)
    inside_by_step = (column < w - 1, column > 0, row < h - 1, row > 0)
    for (du, dv), inside in zip(_FOUR, inside_by_step):
        neighbour = np.where(inside, loose + du + dv * w, loose)
        take = (assigned == 0) & inside & joinable[owner[neighbour]] & \
            (np.abs(depth[neighbour].astype(np.int32) - depth[loose]) <= threshold[loose])
        assigned[take] = owner[neighbour[take]]
    return assigned


def surface_m2(labels: np.ndarray, depth_mm: np.ndarray, bins: int,
               intrinsics: DepthIntrinsics) -> np.ndarray:
    """Per label 0..bins-1, the surface its pixels cover (m^2): (z / fx) (z / fy) each."""
    return np.bincount(labels, weights=depth_mm * depth_mm, minlength=bins) * 1e-6 / (
        intrinsics.fx * intrinsics.fy)


class RegionStats:
    """Statistics of labelled regions 1..count (index 0 is unused), from their pixels.

    `region` (m,) is each pixel's label, `index` (m,) its flat index in a box of the image
    (`box` a pair of slices, `width` its columns), `depth_mm` (m,) its reading. Rows and
    columns are the image's. Statistics other than count, mean depth and rows are computed
    when first asked for; `of_labels` computes all of them in one compiled pass.
    """

    def __init__(self, region: np.ndarray, index: np.ndarray, depth_mm: np.ndarray,
                 count: int, box: tuple[slice, slice], width: int, image_rows: int,
                 intrinsics: DepthIntrinsics):
        self.region = region
        self.index = index
        self.depth = depth_mm.astype(np.float64)      # mm, per pixel
        self.bins = count + 1
        self.box = box
        self.width = width
        self.intrinsics = intrinsics
        self.count = np.bincount(region, minlength=self.bins)
        self.mean_mm = np.bincount(region, weights=self.depth, minlength=self.bins) / \
            np.maximum(self.count, 1)
        self.rows = index // width + box[0].start       # per pixel
        self.top = np.full(self.bins, image_rows, dtype=np.int64)
        self.bottom = np.full(self.bins, -1, dtype=np.int64)
        np.minimum.at(self.top, region, self.rows)
        np.maximum.at(self.bottom, region, self.rows)

    @classmethod
    def of_labels(cls, labels: np.ndarray, depth_mm: np.ndarray, count: int,
                  box: tuple[slice, slice], image_rows: int, intrinsics: DepthIntrinsics,
                  pixels: tuple | None = None) -> RegionStats:
        """The statistics of the labelled box `labels` (int32, 0 = none) of the image
        `depth_mm` (uint16, whole), all of them in one compiled pass
        (`compiled.region_pixels`): the same values as the constructor's (the per-pixel
        labels, rows and columns as int32). `pixels`: that pass's results, when they were
        computed already (`compiled.people_pixels`)."""
        from .compiled import REGION_ARRAYS, region_pixels
        if pixels is None:
            pixels = region_pixels(labels, depth_mm, box[0].start, box[1].start, count + 1,
                                   image_rows)
        self = cls.__new__(cls)
        (self.region, self.depth, self.rows, columns, self.count, self.mean_mm, mean_u,
         self.top, self.bottom, square_sum) = pixels[:REGION_ARRAYS]
        self.bins = count + 1
        self.box = box
        self.width = labels.shape[1]
        self.labels = labels                  # the box's, for passes that need neighbours
        self.intrinsics = intrinsics
        # the cached properties, from the same sums as theirs
        self.__dict__.update(columns=columns, mean_u=mean_u,
                             surface_m2=square_sum * 1e-6 / (intrinsics.fx * intrinsics.fy))
        return self

    @cached_property
    def index(self) -> np.ndarray:
        """Per pixel, its flat index in the box (`of_labels` leaves it to be asked for)."""
        return (self.rows - self.box[0].start) * self.width + self.columns - self.box[1].start

    @cached_property
    def columns(self) -> np.ndarray:
        """Per pixel, its column in the image."""
        return self.index % self.width + self.box[1].start

    @cached_property
    def mean_u(self) -> np.ndarray:
        """Per region, the mean column."""
        return np.bincount(self.region, weights=self.columns, minlength=self.bins) / \
            np.maximum(self.count, 1)

    @cached_property
    def mean_m(self) -> np.ndarray:
        return self.mean_mm / 1000.0

    @cached_property
    def flat_area_m2(self) -> np.ndarray:
        """Per region, the surface of its pixels were they all at its mean depth."""
        z = self.mean_m
        return self.count * (z / self.intrinsics.fx) * (z / self.intrinsics.fy)

    @cached_property
    def surface_m2(self) -> np.ndarray:
        """Per region, the surface its pixels cover, each at its own depth."""
        return surface_m2(self.region, self.depth, self.bins, self.intrinsics)

    @cached_property
    def height_m(self) -> np.ndarray:
        """Per region, the height of its rows at its mean depth."""
        return (self.bottom - self.top + 1) * self.mean_mm * 1e-3 / self.intrinsics.fy

    def image_index(self, pixels: np.ndarray, image_width: int) -> np.ndarray:
        """Flat indices in the whole image of these of the region pixels (positions into
        `index`)."""
        return image_flat(self.index[pixels], self.box, self.width, image_width)


def image_flat(index: np.ndarray, box: tuple[slice, slice], width: int, image_width: int
               ) -> np.ndarray:
    """Flat indices within a box (`width` columns wide) -> flat indices in the whole image."""
    return (index // width + box[0].start) * image_width + (index % width + box[1].start)
